"""Exact mode: every count vector for small n, each with a multi-start roll polish.

For n <= 6 the (M + 1)^n count vectors (15 625 for M = 4) are enumerated and the rolls
of each are polished from several starts (the relaxed rolls and jittered copies), in
batches. Exact over the counts; the roll polish of each vector is multi-start local
optimisation, as the problem is nonconvex. It measures the rounding's optimality gap.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from tqdm import tqdm

from .._errors import InvalidValueError
from ._polish import polish_rolls
from ._rounding import Candidate, Problem

EXACT_MAX_SEGMENTS = 6
_BATCH = 4096


@dataclass(frozen=True)
class ExactOutcome:
    """Best candidate over all count vectors.

    Attributes
    ----------
    best : Candidate
    n_vectors : int
        Count vectors enumerated.
    n_problems : int
        Roll polishes run (vectors x starts).
    """

    best: Candidate
    n_vectors: int
    n_problems: int


def exact_search(problem: Problem, relaxed_rolls: np.ndarray, rng: np.random.Generator, *,
                 starts: int = 3, jitter: float = 0.3, max_n: int = EXACT_MAX_SEGMENTS,
                 progress: bool = True) -> ExactOutcome:
    """Enumerate all count vectors in {0..M}^n and polish the rolls of each.

    Parameters
    ----------
    problem : Problem
    relaxed_rolls : (n,) float, rad
        Rolls of the relaxed optimum (undefined ones filled), the first start.
    rng : numpy.random.Generator
        Jitter of the other starts (normal, ``jitter`` rad).
    starts : int
    max_n : int
        Refuse larger problems (the count grows as (M + 1)^n).
    progress : bool
        Show a progress bar on stderr (only on a terminal).

    Raises
    ------
    InvalidValueError
        If n > max_n.
    """
    n, m = problem.n, problem.max_pinches
    if n > max_n:
        raise InvalidValueError(
            f"exact mode: n = {n} segments is too many (it enumerates (M + 1)^n = "
            f"{(m + 1) ** n:,} count vectors); it runs for n <= {max_n}: plan a shorter "
            "target or leave --exact out")
    vectors = np.array(list(itertools.product(range(m + 1), repeat=n)), dtype=float)
    per_batch = max(1, _BATCH // starts)
    best = Candidate(np.zeros(n, dtype=int), np.array(relaxed_rolls, dtype=float),
                     float(problem.cost(relaxed_rolls, np.zeros(n))[0]))
    bar = tqdm(total=len(vectors), desc="exact mode", unit="vec", disable=None if progress
               else True, leave=False)
    for start in range(0, len(vectors), per_batch):
        chunk = vectors[start:start + per_batch]
        c = len(chunk)
        counts = np.repeat(chunk, starts, axis=0)
        noise = rng.normal(0.0, jitter, size=(c, starts, n))
        noise[:, 0] = 0.0
        rolls0 = (relaxed_rolls[None, None, :] + noise).reshape(c * starts, n)
        out = polish_rolls(problem.kernels, counts, rolls0, problem.theta, problem.feeds,
                           problem.target)
        i = int(np.argmin(out.cost))
        if out.cost[i] < best.cost:
            best = Candidate(counts[i].astype(int), out.x[i].copy(), float(out.cost[i]))
        bar.update(c)
    bar.close()
    return ExactOutcome(best, len(vectors), len(vectors) * starts)

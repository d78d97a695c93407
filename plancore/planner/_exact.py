"""Exact mode: every count vector for small n, each with a multi-start roll polish.

For n <= 6 the (M + 1)^n count vectors (15 625 for M = 4) are enumerated. Phase 1
polishes the rolls of every vector from several starts (the relaxed rolls and jittered
copies) with a short Levenberg-Marquardt run, in batches; phase 2 re-polishes the best
``refine`` vectors of phase 1 to convergence from many more starts (kicked copies, see
:func:`._rounding.deep_polish`). Exact over the counts up to that ranking; the roll
polish of each vector is multi-start local optimisation, as the problem is nonconvex.
It measures the rounding's optimality gap.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from .._errors import InvalidValueError
from ._polish import polish_rolls
from ._rounding import Candidate, Problem, deep_polish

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
        Roll polishes run (vectors x starts, both phases).
    """

    best: Candidate
    n_vectors: int
    n_problems: int


def exact_search(problem: Problem, relaxed_rolls: np.ndarray, rng: np.random.Generator, *,
                 starts: int = 3, jitter: float = 0.3, refine: int = 64,
                 refine_starts: int = 12, phase1_iter: int = 12,
                 max_n: int = EXACT_MAX_SEGMENTS, progress: bool = True) -> ExactOutcome:
    """Enumerate all count vectors in {0..M}^n and polish the rolls of each.

    Parameters
    ----------
    problem : Problem
    relaxed_rolls : (n,) float, rad
        Rolls of the relaxed optimum (undefined ones filled), the first start.
    rng : numpy.random.Generator
        Jitter and kicks of the other starts.
    starts : int
        Phase-1 starts per vector (normal jitter of ``jitter`` rad).
    refine, refine_starts : int
        Phase 2: how many of the best vectors, and starts for each.
    phase1_iter : int
        Levenberg-Marquardt iterations of phase 1.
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
            "target or leave exact out")
    vectors = np.array(list(itertools.product(range(m + 1), repeat=n)), dtype=float)
    per_batch = max(1, _BATCH // starts)
    best_cost = np.empty(len(vectors))
    best_rolls = np.empty((len(vectors), n))
    from tqdm import tqdm  # noqa: PLC0415 - only when the exact mode runs

    bar = tqdm(total=len(vectors), desc="exact mode", unit="vec",
               disable=None if progress else True, leave=False)
    for start in range(0, len(vectors), per_batch):
        chunk = vectors[start:start + per_batch]
        c = len(chunk)
        counts = np.repeat(chunk, starts, axis=0)
        noise = rng.normal(0.0, jitter, size=(c, starts, n))
        noise[:, 0] = 0.0
        rolls0 = (relaxed_rolls[None, None, :] + noise).reshape(c * starts, n)
        out = polish_rolls(problem.kernels, counts, rolls0, problem.theta, problem.feeds,
                           problem.target, max_iter=phase1_iter, rtol=1e-6,
                           lumen=problem.lumen)
        cost = out.cost.reshape(c, starts)
        pick = np.argmin(cost, axis=1)
        best_cost[start:start + c] = cost[np.arange(c), pick]
        best_rolls[start:start + c] = out.x.reshape(c, starts, n)[np.arange(c), pick]
        bar.update(c)
    bar.close()
    order = np.argsort(best_cost, kind="stable")[:refine]
    top = [Candidate(vectors[i].astype(int), best_rolls[i], float(best_cost[i]))
           for i in order]
    top = deep_polish(problem, top, rng, starts=refine_starts, max_iter=40)
    # converge the phase-1 rolls too (deep_polish keeps the better of the two)
    out = polish_rolls(problem.kernels, np.array([t.counts for t in top], dtype=float),
                       np.array([t.rolls for t in top]), problem.theta, problem.feeds,
                       problem.target, max_iter=60, rtol=1e-14, lumen=problem.lumen)
    final = [Candidate(t.counts, out.x[i], float(out.cost[i])) if out.cost[i] < t.cost
             else t for i, t in enumerate(top)]
    best = min(final, key=lambda cand: cand.cost)
    return ExactOutcome(best, len(vectors), len(vectors) * starts + len(top) * refine_starts)

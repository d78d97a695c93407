"""From the relaxed optimum to an executable plan: integer counts, then rolls on the grid.

Naive rounding of each count loses accuracy along the chain (an error at a proximal
joint swings the whole distal part). The rounding here:

1. builds candidates: naive rounding, sum-up rounding of the cumulative bend (proximal
   to distal), and the floor / ceil combinations of the most ambiguous counts screened
   by their unpolished cost;
2. polishes the rolls of every candidate from several starts (batched, see
   :mod:`._polish`);
3. runs a local search over +-1 count moves and moves of one pinch to a neighbouring
   segment, each neighbour re-polished from several starts, until no move helps;
4. snaps the rolls to the hardware grid, with the global roll (gauge) continuous.

The naive candidate is always among the polished ones, so the result is never worse than
naive rounding followed by polishing.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from ._kernels import Kernels
from ._polish import polish_global_roll, polish_rolls


@dataclass(frozen=True)
class Candidate:
    """Integer counts with continuous polished rolls in the working frame.

    Attributes
    ----------
    counts : (n,) int
    rolls : (n,) float, rad
    cost : float, mm^2 (mean squared point deviation)
    """

    counts: np.ndarray
    rolls: np.ndarray
    cost: float


@dataclass(frozen=True)
class Problem:
    """What every rounding step shares: kernels, target, feeds, bend per pinch, limits."""

    kernels: Kernels
    target: np.ndarray
    feeds: np.ndarray
    theta: float
    max_pinches: int

    @property
    def n(self) -> int:
        return self.kernels.n

    def cost(self, rolls: np.ndarray, counts: np.ndarray) -> np.ndarray:
        """(K, n), (K, n) -> (K,) mm^2."""
        return self.kernels.cost(np.atleast_2d(rolls), np.atleast_2d(counts).astype(float),
                                 self.theta, self.feeds, self.target)


def fill_undefined_rolls(rolls: np.ndarray, magnitude: np.ndarray,
                         eps: float = 1e-9) -> np.ndarray:
    """Give segments without a bend the roll of the nearest bent segment (tip side first).

    Parameters
    ----------
    rolls, magnitude : (n,) float (rad, pinches)

    Returns
    -------
    (n,) float, rad
    """
    out = np.array(rolls, dtype=float)
    bent = np.flatnonzero(magnitude > eps)
    if bent.size == 0:
        return np.zeros_like(out)
    for k in np.flatnonzero(magnitude <= eps):
        out[k] = out[bent[np.argmin(np.abs(bent - k))]]
    return out


def naive_counts(magnitude: np.ndarray, max_pinches: int) -> np.ndarray:
    """Each relaxed count rounded to the nearest integer in 0..M."""
    return np.clip(np.rint(magnitude), 0, max_pinches).astype(int)


def sum_up_counts(magnitude: np.ndarray, max_pinches: int) -> np.ndarray:
    """Sum-up rounding of the cumulative bend, proximal (segment n) to distal.

    Keeps ``|sum_(j>=k) m_j - sum_(j>=k) a_j| <= 1/2`` wherever the bounds allow.
    """
    counts = np.zeros(magnitude.size, dtype=int)
    carried = 0.0
    for k in range(magnitude.size - 1, -1, -1):
        want = carried + magnitude[k]
        counts[k] = int(np.clip(np.rint(want), 0, max_pinches))
        carried = want - counts[k]
    return counts


def box_candidates(problem: Problem, magnitude: np.ndarray, rolls: np.ndarray, *,
                   max_free: int, keep: int) -> list[np.ndarray]:
    """Floor / ceil combinations of the most ambiguous counts, best ``keep`` by cost.

    The ``max_free`` counts whose fractional part is nearest 1/2 take both values, the
    others are rounded; all 2^free vectors are screened at the relaxed rolls without
    polishing (one batched forward evaluation).
    """
    m = problem.max_pinches
    lo = np.clip(np.floor(magnitude), 0, m).astype(int)
    hi = np.clip(lo + 1, 0, m)
    frac = magnitude - lo
    ambiguous = np.flatnonzero((hi > lo) & (frac > 0.05) & (frac < 0.95))
    order = ambiguous[np.argsort(np.abs(frac[ambiguous] - 0.5))][:max_free]
    base = naive_counts(magnitude, m)
    if order.size == 0:
        return [base]
    combos = np.array(list(itertools.product((0, 1), repeat=order.size)), dtype=int)
    counts = np.repeat(base[None], combos.shape[0], axis=0)
    counts[:, order] = lo[order] + combos * (hi[order] - lo[order])
    costs = problem.cost(np.repeat(rolls[None], counts.shape[0], axis=0), counts)
    best = np.argsort(costs, kind="stable")[:keep]
    return [counts[i] for i in best]


def polish_many(problem: Problem, counts: list[np.ndarray], rolls: list[np.ndarray],
                rng: np.random.Generator, *, starts: int, jitter: float,
                max_iter: int = 40) -> list[Candidate]:
    """Polish each (counts, rolls) from ``starts`` starts: the rolls and jittered copies.

    Parameters
    ----------
    counts, rolls : lists of (n,) arrays (int, rad), one per candidate
    rng : numpy.random.Generator
        Draws the jitter (normal, ``jitter`` rad standard deviation).

    Returns
    -------
    One Candidate per input, its best start.
    """
    c = len(counts)
    if c == 0:
        return []
    n = problem.n
    cm = np.repeat(np.array(counts, dtype=float), starts, axis=0)
    r0 = np.repeat(np.array(rolls, dtype=float), starts, axis=0)
    noise = rng.normal(0.0, jitter, size=(c, starts, n))
    noise[:, 0] = 0.0
    r0 = r0 + noise.reshape(c * starts, n)
    out = polish_rolls(problem.kernels, cm, r0, problem.theta, problem.feeds,
                       problem.target, max_iter=max_iter)
    cost = out.cost.reshape(c, starts)
    best = np.argmin(cost, axis=1)
    x = out.x.reshape(c, starts, n)
    return [Candidate(np.asarray(counts[i], dtype=int).copy(), x[i, best[i]],
                      float(cost[i, best[i]])) for i in range(c)]


def neighbours(counts: np.ndarray, max_pinches: int) -> list[np.ndarray]:
    """Count vectors one move away: +-1 at one segment, or one pinch moved to a neighbour."""
    out = []
    n = counts.size
    for k in range(n):
        for d in (1, -1):
            if 0 <= counts[k] + d <= max_pinches:
                c = counts.copy()
                c[k] += d
                out.append(c)
    for k in range(n):
        for j in (k - 1, k + 1):
            if 0 <= j < n and counts[k] > 0 and counts[j] < max_pinches:
                c = counts.copy()
                c[k] -= 1
                c[j] += 1
                out.append(c)
    return out


def local_search(problem: Problem, start: Candidate, relaxed_rolls: np.ndarray,
                 rng: np.random.Generator, *, starts: int, jitter: float, max_moves: int,
                 seen: dict[bytes, Candidate] | None = None) -> tuple[Candidate, int]:
    """Best-improvement search over :func:`neighbours`, rolls re-polished for each.

    A segment that gains its first pinch starts from its relaxed roll. Returns the final
    candidate and the number of moves made.
    """
    seen = {} if seen is None else seen
    seen.setdefault(start.counts.tobytes(), start)
    current = start
    moves = 0
    while moves < max_moves:
        todo, rolls = [], []
        for c in neighbours(current.counts, problem.max_pinches):
            if c.tobytes() in seen:
                continue
            r = current.rolls.copy()
            gained = (current.counts == 0) & (c > 0)
            r[gained] = relaxed_rolls[gained]
            todo.append(c)
            rolls.append(r)
        for cand in polish_many(problem, todo, rolls, rng, starts=starts, jitter=jitter):
            seen[cand.counts.tobytes()] = cand
        best = min((seen[c.tobytes()] for c in neighbours(current.counts,
                                                           problem.max_pinches)),
                   key=lambda cand: cand.cost, default=current)
        if not best.cost < current.cost * (1 - 1e-9) - 1e-18:
            break
        current = best
        moves += 1
    return current, moves


@dataclass(frozen=True)
class SnappedPlan:
    """Rolls on the hardware grid and the global roll that maps them onto the target.

    Attributes
    ----------
    rolls : (n,) float, rad
        Plan rolls (absolute nozzle angles), on the grid; the first bent segment is at 0
        when the gauge is free; unbent segments keep the previous segment's roll.
    gamma : float, rad
        Global roll: the working-frame shape is ``forward(rolls + gamma)``.
    cost : float, mm^2
    """

    rolls: np.ndarray
    gamma: float
    cost: float


def _wrap(a: np.ndarray) -> np.ndarray:
    return (np.asarray(a) + math.pi) % (2 * math.pi) - math.pi


def snap_to_grid(problem: Problem, counts: np.ndarray, rolls: np.ndarray, step: float, *,
                 free_gauge: bool, max_passes: int = 50) -> SnappedPlan:
    """Put rolls on the grid ``q * step`` (``step = 0``: continuous) and fix the gauge.

    With a free gauge the global roll gamma stays continuous: it is re-optimised after
    every pass of a coordinate descent over +-1 grid steps of the bent segments' rolls.

    Parameters
    ----------
    counts : (n,) int
    rolls : (n,) float, rad, working frame
    step : float, rad (0 = continuous)
    free_gauge : bool
        False: gamma = 0, the rolls are absolute in the working frame.

    Returns
    -------
    SnappedPlan
    """
    counts = np.asarray(counts, dtype=int)
    bent = np.flatnonzero(counts > 0)
    if bent.size == 0:
        zeros = np.zeros(counts.size)
        return SnappedPlan(zeros, 0.0, float(problem.cost(zeros, counts)[0]))
    first = bent[0]
    gamma = float(rolls[first]) if free_gauge else 0.0
    if step == 0.0:
        plan = np.array(rolls, dtype=float) - gamma
    else:
        q = np.rint((np.asarray(rolls) - gamma) / step)
        cost = float(problem.cost(q * step + gamma, counts)[0])
        for _ in range(max_passes):
            if free_gauge:
                g = polish_global_roll(problem.kernels, counts[None], (q * step)[None],
                                       np.array([gamma]), problem.theta, problem.feeds,
                                       problem.target)
                if g.cost[0] < cost:
                    gamma, cost = float(g.x[0, 0]), float(g.cost[0])
            trials = []
            for k in bent:
                for d in (1, -1):
                    t = q.copy()
                    t[k] += d
                    trials.append(t)
            trials = np.array(trials)
            costs = problem.cost(trials * step + gamma, np.repeat(counts[None], len(trials), 0))
            i = int(np.argmin(costs))
            if not costs[i] < cost * (1 - 1e-12):
                break
            q, cost = trials[i], float(costs[i])
        if free_gauge:  # shift whole grid steps into gamma so that the first bend is at 0
            gamma += q[first] * step
            q = q - q[first]
        periods = 2 * math.pi / step
        if abs(periods - round(periods)) < 1e-9:  # the grid closes: wrap to (-pi, pi]
            per = int(round(periods))
            q = q - per * np.round(q / per)
        plan = q * step
    if step == 0.0:
        plan = _wrap(plan)
    gamma = float(_wrap(gamma))
    # unbent segments: keep the nozzle where it was (previous, more distal segment)
    out = np.array(plan, dtype=float)
    prev = 0.0
    for k in range(counts.size):
        if counts[k] == 0:
            out[k] = prev
        prev = out[k]
    cost = float(problem.cost(out + gamma, counts)[0])
    return SnappedPlan(out, gamma, cost)

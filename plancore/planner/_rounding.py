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

import functools
import itertools
import math
from dataclasses import dataclass

import numpy as np

from ._kernels import Kernels
from ._lumen import LumenPenalty
from ._polish import polish_global_roll, polish_rolls

# relative cost decrease at which a search-stage polish stops; the winner is refined
_SEARCH_RTOL = 1e-6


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
    """What every rounding step shares: kernels, target, feeds, bend per pinch, limits.

    Attributes
    ----------
    kernels : Kernels
    target : (n+1, 3) float, mm
        The target at the joints' arc lengths for these feeds (working frame).
    feeds : (n,) float, mm
        Feed of each segment (segment 1 first), fixed in this stage; free feeds are
        chosen by the relaxed NLP and put on the stage grid before rounding.
    theta : float, rad per pinch
    max_pinches : int
    lumen : LumenPenalty or None
        The lumen constraint (see :mod:`._lumen`). When set, :meth:`cost` and every
        roll polish include its penalty, so that every ranking of the discrete stage
        puts plans that keep the clearance first; :meth:`violation` gives the largest
        violation (mm) of a plan.
    """

    kernels: Kernels
    target: np.ndarray
    feeds: np.ndarray
    theta: float
    max_pinches: int
    lumen: LumenPenalty | None = None

    @property
    def n(self) -> int:
        return self.kernels.n

    def cost(self, rolls: np.ndarray, counts: np.ndarray) -> np.ndarray:
        """(K, n), (K, n) -> (K,) mm^2, the lumen penalty included."""
        return self.kernels.cost(np.atleast_2d(rolls), np.atleast_2d(counts).astype(float),
                                 self.theta, self.feeds, self.target, self.lumen)

    def points(self, rolls: np.ndarray, counts: np.ndarray) -> np.ndarray:
        """(K, n), (K, n) -> shapes (K, n+1, 3) mm, base first."""
        return self.kernels.points(np.atleast_2d(rolls),
                                   np.atleast_2d(counts).astype(float), self.theta,
                                   self.feeds)

    def violation(self, rolls: np.ndarray, counts: np.ndarray) -> np.ndarray:
        """Largest lumen-constraint violation (K,) mm; zeros without a lumen."""
        if self.lumen is None:
            return np.zeros(np.atleast_2d(rolls).shape[0])
        return self.lumen.violation(self.points(rolls, counts))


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


def deep_polish(problem: Problem, cands: list[Candidate], rng: np.random.Generator, *,
                starts: int, max_iter: int = 15) -> list[Candidate]:
    """Polish each candidate's rolls from many starts: its own rolls and kicked copies.

    A kick redraws the rolls of one, two or half of the bent segments uniformly on the
    circle, so that out-of-plane optima far from a planar stationary point are reached.

    Returns
    -------
    One Candidate per input, never worse than the input.
    """
    if not cands:
        return []
    n, c = problem.n, len(cands)
    counts = np.repeat(np.array([x.counts for x in cands], dtype=float), starts, axis=0)
    rolls = np.repeat(np.array([x.rolls for x in cands]), starts, axis=0)
    # start 0 as given; the others redraw 1, 2 or half of the bent segments' rolls
    kick = np.zeros((c * starts, n), dtype=bool)
    for row in range(c * starts):
        s = row % starts
        if s == 0:
            continue
        bent = np.flatnonzero(counts[row] > 0)
        if bent.size == 0:
            continue
        size = (1, 2, max(1, bent.size // 2))[s % 3]
        kick[row, rng.choice(bent, size=min(size, bent.size), replace=False)] = True
    rolls = np.where(kick, rng.uniform(-math.pi, math.pi, (c * starts, n)), rolls)
    out = polish_rolls(problem.kernels, counts, rolls, problem.theta, problem.feeds,
                       problem.target, max_iter=max_iter, rtol=_SEARCH_RTOL,
                       lumen=problem.lumen)
    cost = out.cost.reshape(c, starts)
    x = out.x.reshape(c, starts, n)
    best = np.argmin(cost, axis=1)
    return [Candidate(cands[i].counts, x[i, best[i]], float(cost[i, best[i]]))
            if cost[i, best[i]] < cands[i].cost else cands[i] for i in range(c)]


def polish_many(problem: Problem, counts: list[np.ndarray], rolls: list[np.ndarray],
                rng: np.random.Generator, *, starts: int, jitter: float,
                max_iter: int = 40) -> list[Candidate]:
    """Polish each (counts, rolls) from ``starts`` starts: the rolls and jittered copies
    (normal jitter of ``jitter`` and ``3 jitter`` rad standard deviation, alternately).

    Parameters
    ----------
    counts, rolls : lists of (n,) arrays (int, rad), one per candidate
    rng : numpy.random.Generator
        Draws the jitter.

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
    # start 0 as given; then alternately small and large jitter (planar stationary
    # points need a large kick to reach out-of-plane optima)
    scale = np.where(np.arange(starts) % 2 == 1, jitter, 3.0 * jitter)
    scale[0] = 0.0
    noise = rng.normal(0.0, 1.0, size=(c, starts, n)) * scale[None, :, None]
    r0 = r0 + noise.reshape(c * starts, n)
    out = polish_rolls(problem.kernels, cm, r0, problem.theta, problem.feeds,
                       problem.target, max_iter=max_iter, rtol=_SEARCH_RTOL,
                       lumen=problem.lumen)
    cost = out.cost.reshape(c, starts)
    best = np.argmin(cost, axis=1)
    x = out.x.reshape(c, starts, n)
    return [Candidate(np.asarray(counts[i], dtype=int).copy(), x[i, best[i]],
                      float(cost[i, best[i]])) for i in range(c)]


def neighbours(counts: np.ndarray, max_pinches: int, *, pairs: bool = True
               ) -> list[np.ndarray]:
    """Count vectors near ``counts``: +-1 at one segment, and (``pairs``) +-1 at two.

    The pair moves include moving one pinch between any two segments, the move that
    sum-preserving rounding errors need.
    """
    n = counts.size
    out = []
    singles = [(k, d) for k in range(n) for d in (1, -1) if 0 <= counts[k] + d <= max_pinches]
    for k, d in singles:
        c = counts.copy()
        c[k] += d
        out.append(c)
    if pairs:
        for (k, d), (j, e) in itertools.combinations(singles, 2):
            if k != j:
                c = counts.copy()
                c[k] += d
                c[j] += e
                out.append(c)
    return out


def screen(problem: Problem, counts: list[np.ndarray], rolls: list[np.ndarray], *,
           steps: int = 3) -> np.ndarray:
    """Cost of each (counts, rolls) after a few batched Levenberg-Marquardt steps.

    A cheap forecast of the polished cost, used to rank neighbours.

    Returns
    -------
    (K,) float, mm^2
    """
    out = polish_rolls(problem.kernels, np.array(counts, dtype=float),
                       np.array(rolls, dtype=float), problem.theta, problem.feeds,
                       problem.target, max_iter=steps, lumen=problem.lumen)
    return out.cost


def move_set(n: int, *, full_up_to: int = 16000) -> np.ndarray:
    """Count changes the local search forecasts.

    ``{-2..2}^n`` if it has at most ``full_up_to`` vectors (n <= 6), else ``{-1, 0, 1}^n``
    if that does (n <= 8), else every change on two segments and every change inside a
    window of four consecutive segments.

    Returns
    -------
    (D, n) int, without the zero vector.
    """
    if 5**n <= full_up_to:
        moves = np.array(list(itertools.product(range(-2, 3), repeat=n)), dtype=int)
    elif 3**n <= full_up_to:
        moves = np.array(list(itertools.product((-1, 0, 1), repeat=n)), dtype=int)
    else:
        rows = set()
        for k, j in itertools.combinations(range(n), 2):
            for d, e in itertools.product((-1, 1), repeat=2):
                v = [0] * n
                v[k], v[j] = d, e
                rows.add(tuple(v))
        width = 4
        for start in range(n - width + 1):
            for ch in itertools.product((-1, 0, 1), repeat=width):
                v = [0] * n
                v[start:start + width] = ch
                rows.add(tuple(v))
        for k in range(n):
            for d in (-1, 1):
                v = [0] * n
                v[k] = d
                rows.add(tuple(v))
        moves = np.array(sorted(rows), dtype=int)
    return moves[np.any(moves != 0, axis=1)]


@functools.lru_cache(maxsize=32)
def _move_table(n: int) -> np.ndarray:
    table = move_set(n)
    table.setflags(write=False)
    return table


def forecast_moves(problem: Problem, current: Candidate, moves: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Linearised cost of each count change with the rolls re-optimised to first order.

    At the current plan the residual r, its Jacobian in the rolls J_phi and in the
    counts J_m come from one AD evaluation; a change dm forecasts
    ``|P (r + J_m dm)|^2`` with P the projector onto the complement of J_phi's range
    (the best linear roll correction). One matrix product covers every move.

    Returns
    -------
    counts : (D', n) int, the feasible new count vectors
    forecast : (D',) float, mm^2
    """
    new = current.counts[None, :] + moves
    ok = np.all((new >= 0) & (new <= problem.max_pinches), axis=1)
    new, dm = new[ok], moves[ok]
    p, jp, jm = problem.kernels.linearise(current.rolls, current.counts.astype(float),
                                          problem.theta, problem.feeds)
    scale = 1.0 / math.sqrt(problem.n)
    r = (p - problem.target.reshape(-1)) * scale
    u, sv, _ = np.linalg.svd(jp * scale, full_matrices=False)
    basis = u[:, sv > 1e-9 * max(sv.max(initial=0.0), 1e-300)]
    jm = jm * scale
    r_perp = r - basis @ (basis.T @ r)
    jm_perp = jm - basis @ (basis.T @ jm)
    e = r_perp[None, :] + dm @ jm_perp.T
    return new, np.einsum("ki,ki->k", e, e)


def local_search(problem: Problem, start: Candidate, relaxed_rolls: np.ndarray,
                 rng: np.random.Generator, *, starts: int, jitter: float, max_moves: int,
                 top: int = 8, moves_table: np.ndarray | None = None,
                 seen: dict[bytes, Candidate] | None = None) -> tuple[Candidate, int]:
    """Linearised large-neighbourhood search over count changes, rolls re-polished.

    Each round forecasts every change of :func:`move_set` by :func:`forecast_moves`,
    polishes the ``top`` best unseen ones from ``starts`` starts (from the current
    rolls; a segment that gains its first pinch starts from its relaxed roll) and moves
    to the best if it beats the current plan. Returns the final candidate and the number
    of moves made.
    """
    seen = {} if seen is None else seen
    seen.setdefault(start.counts.tobytes(), start)
    table = _move_table(problem.n) if moves_table is None else moves_table
    current = start
    moves = 0
    while moves < max_moves:
        counts, forecast = forecast_moves(problem, current, table)
        order = np.argsort(forecast, kind="stable")
        todo, rolls = [], []
        for i in order:
            c = counts[i]
            if c.tobytes() in seen:
                continue
            r = current.rolls.copy()
            gained = (current.counts == 0) & (c > 0)
            r[gained] = relaxed_rolls[gained]
            todo.append(c)
            rolls.append(r)
            if len(todo) == top:
                break
        polished = polish_many(problem, todo, rolls, rng, starts=starts, jitter=jitter,
                               max_iter=10)
        for cand in polished:
            seen[cand.counts.tobytes()] = cand
        best = min(polished, key=lambda cand: cand.cost, default=current)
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
                                       problem.target, lumen=problem.lumen)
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

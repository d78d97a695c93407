"""Beam search over the integer bend counts, base first, with relaxed completions.

The joints near the base depend only on the segments near the base, and an error there
swings the whole distal part; so the counts are fixed one segment at a time from the base
(segment n) towards the tip (segment 1). A partial plan is scored by its *relaxed
completion*: the fixed segments keep their integer counts, every other segment keeps a
real bend magnitude, and all rolls and the free magnitudes are re-optimised together by a
few batched Levenberg-Marquardt steps (warm-started from the parent). That completion
cost is what the rest of the chain can still reach, so it ranks partial plans far better
than the cost of the fixed prefix alone. Each level expands every kept partial plan to the
integers around its completion's magnitude of the next segment and keeps the ``width``
best; at the end every count is fixed and the survivors are the candidates whose rolls
are polished.

Everything the search evaluates comes from the :class:`Problem`: target, per-segment
feeds (free feeds are chosen by the NLP and fixed before rounding), bend per pinch and
max pinches; the search never assumes uniform feeds. The planner runs it on the fit
alone and then makes the best few candidates keep the lumen (penalised polish); should
a Problem carry a lumen penalty, local moves are scored with it too, and every
candidate's final polish includes it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._chain import chain_jacobian
from ._rounding import Candidate, Problem, deep_polish, polish_many

# weight of the soft bound |m| <= M of the relaxed magnitudes (residual per pinch over M)
_BOUND_WEIGHT = 1.0


@dataclass(frozen=True)
class BeamState:
    """Survivors of a beam search: integer counts and their polished rolls.

    Attributes
    ----------
    counts : (S, n) int
    rolls : (S, n) float, rad
    cost : (S,) float, mm^2, sorted ascending
    evaluated : int
        Partial plans scored over the whole search.
    """

    counts: np.ndarray
    rolls: np.ndarray
    cost: np.ndarray
    evaluated: int


def _residuals(problem: Problem, phi: np.ndarray, m: np.ndarray, free: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
    """Residuals and Jacobian in (rolls, magnitudes) of a batch; fixed magnitudes get
    zero Jacobian columns.

    Returns
    -------
    r : (K, q) float
    jac : (K, q, 2n) float
    """
    k, n = phi.shape
    pts, jp, jm = chain_jacobian(phi, m, problem.theta, problem.feeds)
    scale = 1.0 / np.sqrt(n)
    r = (pts - problem.target[None]).reshape(k, -1) * scale
    jac = np.concatenate([jp.reshape(k, -1, n), jm.reshape(k, -1, n) * free[:, None, :]],
                         axis=2) * scale
    # soft bound on the free magnitudes: |m| <= M (a negative magnitude is a roll of pi)
    over = np.maximum(np.abs(m) - problem.max_pinches, 0.0) * free
    r_b = _BOUND_WEIGHT * over
    j_b = np.zeros((k, n, 2 * n))
    idx = np.arange(n)
    j_b[:, idx, n + idx] = _BOUND_WEIGHT * np.sign(m) * (over > 0)
    return np.concatenate([r, r_b], axis=1), np.concatenate([jac, j_b], axis=1)


def relaxed_completion(problem: Problem, phi: np.ndarray, m: np.ndarray, free: np.ndarray, *,
                       iterations: int, lam0: float = 1e-3, rtol: float = 0.0
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A few damped Gauss-Newton steps on rolls and free magnitudes, per instance.

    Compiled (:mod:`._jit`); :func:`relaxed_completion_numpy` is the same iteration in
    numpy, the reference the compiled one is tested against. Same parameters and
    returns; ``rtol > 0`` stops an instance once a step gains less than ``rtol`` of its
    cost (a polish to convergence rather than a fixed number of steps).
    """
    from ._jit import kernel  # numba: imported and compiled (or loaded) on first use

    phi = np.array(phi, dtype=float, order="C")
    m = np.array(m, dtype=float, order="C")
    cost = np.empty(phi.shape[0])
    kernel(phi, m, np.ascontiguousarray(free, dtype=float),
                        np.ascontiguousarray(problem.target, dtype=float),
                        np.ascontiguousarray(problem.feeds, dtype=float),
                        float(problem.theta), float(problem.max_pinches), _BOUND_WEIGHT,
                        int(iterations), float(lam0), float(rtol), cost)
    return phi, m, cost


def relaxed_completion_numpy(problem: Problem, phi: np.ndarray, m: np.ndarray, free: np.ndarray,
                             *, iterations: int, lam0: float = 1e-3
                             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A few damped Gauss-Newton steps on rolls and free magnitudes, per instance.

    Parameters
    ----------
    phi, m : (K, n) float (rad, pinches), start
    free : (K, n) float, 1 where the magnitude is free, 0 where fixed (integer)
    iterations : int

    Returns
    -------
    phi, m : (K, n) float, the improved variables
    cost : (K,) float, mm^2 (joint residual plus the soft-bound term)
    """
    k, n = phi.shape
    x = np.concatenate([phi, m], axis=1)
    r, jac = _residuals(problem, phi, m, free)
    cost = np.einsum("ki,ki->k", r, r)
    lam = np.full(k, lam0)
    eye = np.eye(2 * n)
    # fixed magnitudes: a unit diagonal keeps their rows regular, their gradient is 0
    fixed = np.concatenate([np.zeros((k, n)), 1.0 - free], axis=1)
    for _ in range(iterations):
        jt = jac.transpose(0, 2, 1)
        a = np.matmul(jt, jac)
        g = np.matmul(jt, r[:, :, None])[:, :, 0]
        diag = np.einsum("kii->ki", a)
        scale = np.maximum(diag, 1e-9 * (1.0 + diag.max(axis=1, keepdims=True))) + fixed
        lhs = a + (lam[:, None] * scale)[:, :, None] * eye
        step = -np.linalg.solve(lhs, g[:, :, None])[:, :, 0]
        x_new = x + step
        r_new, j_new = _residuals(problem, x_new[:, :n], x_new[:, n:], free)
        c_new = np.einsum("ki,ki->k", r_new, r_new)
        ok = c_new < cost
        x[ok], r[ok], jac[ok], cost[ok] = x_new[ok], r_new[ok], j_new[ok], c_new[ok]
        lam = np.where(ok, np.maximum(lam * 0.2, 1e-12), lam * 8.0)
    return x[:, :n], x[:, n:], cost


def beam_search(problem: Problem, mags: np.ndarray, rolls: np.ndarray, *, width: int,
                spread: int = 0, iterations: int = 4, order: str = "base",
                rng: np.random.Generator | None = None, jitter: float = 0.0) -> BeamState:
    """Fix the counts segment by segment, keeping the ``width`` best partial plans.

    Parameters
    ----------
    problem : Problem
    mags, rolls : (n,) float (pinches, rad), the relaxed optimum (every segment free)
    width : int
        Partial plans kept per level.
    spread : int
        Integers tried per level: floor and ceil of the completion's magnitude, and
        ``spread`` more on each side.
    iterations : int
        Gauss-Newton steps per scored partial plan.
    order : {"base", "tip"}
        Fix segment n first ("base") or segment 1 first.

    Returns
    -------
    BeamState with the survivors (every count fixed), best first.
    """
    n, big_m = problem.n, problem.max_pinches
    phi = np.asarray(rolls, dtype=float)[None].copy()
    m = np.asarray(mags, dtype=float)[None].copy()
    free = np.ones((1, n))
    seq = range(n - 1, -1, -1) if order == "base" else range(n)
    evaluated = 0
    cost = np.zeros(1)
    for seg in seq:
        a = np.abs(m[:, seg])
        lo = np.floor(a).astype(int)
        offs = np.arange(-spread, spread + 2)
        vals = lo[:, None] + offs[None, :]  # (S, 2 + 2 spread)
        parent = np.repeat(np.arange(m.shape[0]), offs.size)
        vals = vals.ravel()
        ok = (vals >= 0) & (vals <= big_m)
        parent, vals = parent[ok], vals[ok]
        c_phi, c_m, c_free = phi[parent].copy(), m[parent].copy(), free[parent].copy()
        # a negative completion magnitude is the opposite roll
        neg = c_m[:, seg] < 0
        c_phi[neg, seg] += np.pi
        c_m[:, seg] = vals
        c_free[:, seg] = 0.0
        if jitter > 0 and rng is not None:
            # planar configurations are stationary points: break the symmetry
            c_phi = c_phi + rng.normal(0.0, jitter, c_phi.shape)
        c_phi, c_m, c_cost = relaxed_completion(problem, c_phi, c_m, c_free,
                                                iterations=iterations)
        evaluated += c_cost.size
        # one survivor per distinct integer prefix (its best completion), then the best
        key = np.rint(np.where(c_free > 0, -1, c_m)).astype(int)
        order_c = np.argsort(c_cost, kind="stable")
        _, first = np.unique(key[order_c], axis=0, return_index=True)
        keep = order_c[np.sort(first)][:width]
        phi, m, free, cost = c_phi[keep], c_m[keep], c_free[keep], c_cost[keep]
    counts = np.rint(m).astype(int)
    best = np.argsort(cost, kind="stable")
    return BeamState(counts[best], phi[best], cost[best], evaluated)


def count_moves(n: int, *, reach: int = 1) -> np.ndarray:
    """Count changes of the local search: +-1 on one segment, and +-1 on two segments at
    most ``reach`` apart (``reach = 1``: neighbours; a pinch moved from one segment to the
    next is ``(+1, -1)``).

    Returns
    -------
    (D, n) int
    """
    rows = []
    for k in range(n):
        for d in (1, -1):
            v = np.zeros(n, dtype=int)
            v[k] = d
            rows.append(v)
    for k in range(n):
        for j in range(k + 1, min(n, k + reach + 1)):
            for d in (1, -1):
                for e in (1, -1):
                    v = np.zeros(n, dtype=int)
                    v[k], v[j] = d, e
                    rows.append(v)
    return np.array(rows)


def move_search(problem: Problem, counts: np.ndarray, rolls: np.ndarray, cost: float,
                rng: np.random.Generator, *, moves: np.ndarray, iterations: int,
                jitter: float, max_rounds: int, seen: dict[bytes, float] | None = None
                ) -> tuple[np.ndarray, np.ndarray, float, int]:
    """Best-improvement search over count moves, each neighbour's rolls polished from the
    current rolls (warm start, a small jitter to leave planar stationary points).

    Parameters
    ----------
    counts : (n,) int
    rolls : (n,) float, rad
    cost : float, mm^2, of (counts, rolls)
    moves : (D, n) int, see :func:`count_moves`
    iterations : int
        Gauss-Newton steps per neighbour.
    max_rounds : int
    seen : dict, optional
        Counts (``tobytes``) already scored, with their cost; skipped, and updated.

    Returns
    -------
    counts, rolls, cost, rounds
    """
    seen = {} if seen is None else seen
    counts = np.asarray(counts, dtype=int)
    seen[counts.tobytes()] = cost
    rounds = 0
    while rounds < max_rounds:
        new = counts[None] + moves
        ok = np.all((new >= 0) & (new <= problem.max_pinches), axis=1)
        new = new[ok]
        fresh = np.array([c.tobytes() not in seen for c in new], dtype=bool)
        new = new[fresh]
        if new.shape[0] == 0:
            break
        phi = np.repeat(np.asarray(rolls, dtype=float)[None], new.shape[0], axis=0)
        if jitter > 0:
            phi = phi + rng.normal(0.0, jitter, phi.shape)
        phi, _, c_cost = relaxed_completion(problem, phi, new.astype(float),
                                            np.zeros_like(phi), iterations=iterations)
        if getattr(problem, "lumen", None) is not None:
            # scored as every other stage scores: fit plus the lumen penalty
            c_cost = problem.cost(phi, new)
        for c, v in zip(new, c_cost, strict=True):
            seen[c.tobytes()] = float(v)
        i = int(np.argmin(c_cost))
        rounds += 1
        if not c_cost[i] < cost * (1 - 1e-9):
            break
        counts, rolls, cost = new[i], phi[i], float(c_cost[i])
    return counts, rolls, cost, rounds


@dataclass(frozen=True)
class SearchSettings:
    """Budget of :func:`search_counts` (one preset per planner effort).

    Attributes
    ----------
    width : int
        Beam width (partial plans kept per level).
    iterations : int
        Gauss-Newton steps per scored partial plan.
    jitters : tuple of float, rad
        One beam per entry, its children's rolls jittered by that standard deviation
        (planar stationary points need a nudge); more entries, more diverse beams.
    polish_top : int
        Survivors of each beam whose rolls are polished from several starts.
    move_reach : int
        Pair moves of the local search span at most this many segments.
    move_rounds : int
        Local search moves at most.
    move_iterations : int
        Gauss-Newton steps per scored neighbour.
    deep_candidates, deep_starts : int
        Best count vectors re-polished from kicked starts at the end (0 = off).
    """

    width: int = 6
    iterations: int = 12
    jitters: tuple[float, ...] = (0.1, 0.05)
    polish_top: int = 2
    move_reach: int = 1
    move_rounds: int = 6
    move_iterations: int = 8
    deep_candidates: int = 2
    deep_starts: int = 6


EFFORTS: dict[str, SearchSettings] = {
    "default": SearchSettings(),
    "thorough": SearchSettings(width=16, iterations=12, jitters=(0.1, 0.05, 0.2),
                               polish_top=8, move_reach=3, move_rounds=20,
                               move_iterations=12, deep_candidates=6, deep_starts=24),
}


def polish_starts(problem: Problem, counts: list[np.ndarray], rolls: list[np.ndarray],
                  rng: np.random.Generator, *, starts: int, jitter: float,
                  iterations: int = 30, kick: bool = False) -> list[Candidate]:
    """Polish the rolls of each (counts, rolls) from ``starts`` starts, keep the best.

    Start 0 is the rolls as given; the others add normal jitter (``jitter`` and
    ``3 jitter`` rad alternately), or with ``kick`` redraw the rolls of one, two or half
    of the bent segments uniformly on the circle (out-of-plane optima far from a planar
    stationary point). Compiled polish (to a relative gain of 1e-6 per step) when the
    problem has no lumen penalty; otherwise the penalised polish of :mod:`._rounding`.

    Returns
    -------
    One Candidate per input.
    """
    if not counts:
        return []
    if getattr(problem, "lumen", None) is not None:
        if kick:
            base = [Candidate(np.asarray(c, dtype=int), np.asarray(r, dtype=float),
                              float(problem.cost(r, c)[0])) for c, r in zip(counts, rolls,
                                                                             strict=True)]
            return deep_polish(problem, base, rng, starts=starts, max_iter=iterations)
        return polish_many(problem, counts, rolls, rng, starts=starts, jitter=jitter,
                           max_iter=iterations)
    n, c = problem.n, len(counts)
    cm = np.repeat(np.array(counts, dtype=float), starts, axis=0)
    r0 = np.repeat(np.array(rolls, dtype=float), starts, axis=0)
    s_idx = np.tile(np.arange(starts), c)
    if kick:
        for row in np.flatnonzero(s_idx > 0):
            bent = np.flatnonzero(cm[row] > 0)
            if bent.size:
                size = (1, 2, max(1, bent.size // 2))[s_idx[row] % 3]
                pick = rng.choice(bent, size=min(size, bent.size), replace=False)
                r0[row, pick] = rng.uniform(-np.pi, np.pi, pick.size)
    else:
        scale = np.where(s_idx % 2 == 1, jitter, 3.0 * jitter) * (s_idx > 0)
        r0 = r0 + rng.normal(0.0, 1.0, r0.shape) * scale[:, None]
    phi, _, cost = relaxed_completion(problem, r0, cm, np.zeros_like(r0),
                                      iterations=iterations, rtol=1e-6)
    cost = cost.reshape(c, starts)
    best = np.argmin(cost, axis=1)
    phi = phi.reshape(c, starts, n)
    return [Candidate(np.asarray(counts[i], dtype=int).copy(), phi[i, best[i]],
                      float(cost[i, best[i]])) for i in range(c)]


def search_counts(problem: Problem, mags: np.ndarray, rolls: np.ndarray, rng: np.random.Generator,
                  settings: SearchSettings, *, extra: list[Candidate] | None = None
                  ) -> tuple[list[Candidate], int, int]:
    """Beam search, multi-start polish of the survivors, local count moves, deep polish.

    Parameters
    ----------
    problem : Problem
    mags, rolls : (n,) float (pinches, rad), the relaxed optimum
    rng : numpy.random.Generator
    settings : SearchSettings
    extra : list of Candidate, optional
        Already polished candidates (naive rounding, ...) that compete too.

    Returns
    -------
    candidates : list of Candidate, best first (distinct counts)
    evaluated : int
        Count vectors and partial plans scored.
    moves : int
        Local search moves made.
    """
    pool: dict[bytes, Candidate] = {}

    def add(cands: list) -> None:
        for c in cands:
            key = np.asarray(c.counts, dtype=int).tobytes()
            if key not in pool or c.cost < pool[key].cost:
                pool[key] = c

    add(extra or [])
    evaluated = 0
    for jitter in settings.jitters:
        beam = beam_search(problem, mags, rolls, width=settings.width,
                           iterations=settings.iterations, rng=rng, jitter=jitter)
        evaluated += beam.evaluated
        top = min(settings.polish_top, beam.counts.shape[0])
        add(polish_starts(problem, list(beam.counts[:top]), list(beam.rolls[:top]), rng,
                          starts=3, jitter=0.3, iterations=20))
    moves = 0
    table = count_moves(problem.n, reach=settings.move_reach)
    seen = {k: c.cost for k, c in pool.items()}
    for _ in range(2):  # local moves from the best, again after a deep polish helped
        best = min(pool.values(), key=lambda c: c.cost)
        counts, r, cost, rounds = move_search(
            problem, best.counts, best.rolls, best.cost, rng, moves=table,
            iterations=settings.move_iterations, jitter=0.05,
            max_rounds=settings.move_rounds, seen=seen)
        evaluated += len(seen)
        moves += rounds - (1 if cost >= best.cost else 0)
        if cost < best.cost:
            add(polish_starts(problem, [counts], [r], rng, starts=3, jitter=0.3,
                              iterations=20))
        if settings.deep_candidates == 0:
            break
        ranked = sorted(pool.values(), key=lambda c: c.cost)[: settings.deep_candidates]
        deep = polish_starts(problem, [c.counts for c in ranked], [c.rolls for c in ranked],
                             rng, starts=settings.deep_starts, jitter=0.0, iterations=20,
                             kick=True)
        deep = [d if d.cost < c.cost else c for d, c in zip(deep, ranked, strict=True)]
        if not any(d.cost < c.cost * (1 - 1e-9) for d, c in zip(deep, ranked, strict=True)):
            add(deep)
            break
        add(deep)
    return sorted(pool.values(), key=lambda c: c.cost), evaluated, moves

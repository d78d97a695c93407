"""The constrained relaxed stage: free feeds and the lumen in the NLP, feeds on the grid.

After the plain relaxed NLP (uniform feeds, no lumen) the planner solves the general NLP
of :class:`._nlp.GeneralNlp` from its optimum: the feeds become variables (their sum
fixed, each in the hardware's range) and / or the lumen constraint holds at sample
points along every segment. The lumen model's foot points and mesh correction are
refreshed at each solution and the NLP re-solved (warm) until the model agrees with the
wall at the solution. The feeds are then put on the stage grid with their sum kept (the
nearest grid total to the target's length), and the loss of that rounding is measured
against the target as given.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..kinematics import forward_points, forward_points_bend_vectors
from ..metrics import arc_length, resample_at_arc_length
from ._lumen import (
    ACTIVE_TOLERANCE_MM,
    FEASIBILITY_TOLERANCE_MM,
    MODEL_BUFFER_MM,
    PROFILE_SPACING_MM,
    Lumen,
    LumenModel,
    along_wire,
)
from ._nlp import TARGET_KNOTS, GeneralSolution, general_nlp

# refreshes of the lumen model (foot points, mesh correction) per constrained solve
MAX_REFRESH = 4
# the model has converged when its clearance at the samples moves less than this, mm
REFRESH_TOLERANCE_MM = 5e-3


def joint_arc_lengths(feeds: np.ndarray) -> np.ndarray:
    """Arc length of each base-first joint, (n,) feeds (segment 1 first) -> (n+1,) mm."""
    return np.concatenate([[0.0], np.cumsum(np.asarray(feeds, dtype=float)[::-1])])


def target_at_feeds(polyline: np.ndarray, feeds: np.ndarray,
                    length_mm: float | None = None) -> np.ndarray:
    """The target (working-frame polyline) at the joints of ``feeds``: (n+1, 3) mm.

    With ``length_mm`` (the target length the plan covers) the joints' arc lengths are
    scaled to it, so that the distal joint is compared with the target's end even when
    the feeds on the stage's grid sum to a hair more or less.
    """
    s = joint_arc_lengths(feeds)
    if length_mm is not None and s[-1] > 0:
        s = s * (float(length_mm) / s[-1])
    out = resample_at_arc_length(polyline, s)
    out[0] = polyline[0]
    return out


def feeds_on_grid(feeds: np.ndarray, step: float, low: float, high: float) -> np.ndarray:
    """Feeds on the grid ``q * step`` with their sum kept (largest remainders first).

    The sum becomes the grid value nearest to the sum of ``feeds`` (the target's length:
    19.99999985 mm is fed as 6400 steps of 1/320 mm, not 6399); each feed moves by less
    than one step. ``step = 0`` returns the feeds unchanged.
    """
    f = np.asarray(feeds, dtype=float)
    if step == 0:
        return f.copy()
    q = f / step
    total = int(round(f.sum() / step))
    base = np.floor(q + 1e-9)
    lo_q, hi_q = math.ceil(low / step - 1e-9), math.floor(high / step + 1e-9)
    base = np.clip(base, lo_q, hi_q)
    rem = total - int(base.sum())
    frac = q - base
    order = np.argsort(-frac, kind="stable") if rem > 0 else np.argsort(frac, kind="stable")
    for k in order:
        if rem == 0:
            break
        d = 1 if rem > 0 else -1
        if lo_q <= base[k] + d <= hi_q:
            base[k] += d
            rem -= d
    return base * step


@dataclass
class ConstrainedOutcome:
    """The constrained relaxed optimum and the feeds the discrete stage uses.

    Attributes
    ----------
    solution : GeneralSolution, at continuous feeds
    feeds : (n,) float, mm, on the stage grid (segment 1 first)
    target : (n+1, 3) float, mm, the target at the joints of ``feeds``
    model : LumenModel or None, refreshed at the relaxed solution
    solves, iterations : IPOPT work
    feeds_info : dict, the report of the feeds (continuous, grid, loss)
    """

    solution: GeneralSolution
    feeds: np.ndarray
    target: np.ndarray
    model: LumenModel | None
    solves: int = 0
    iterations: int = 0
    feeds_info: dict[str, Any] = field(default_factory=dict)


def _solve_refreshing(run: Any, nlp: Any, u: np.ndarray, feeds: np.ndarray,
                      model: LumenModel | None, coeffs: np.ndarray | None,
                      counts: np.ndarray | None) -> tuple[GeneralSolution, int, int]:
    """Solve, refresh the lumen model at the solution, re-solve warm until it agrees."""
    theta, m, limits = run.theta, run.m, run.limits
    total = run.prep.target_length_mm
    solves = iterations = 0
    sol = None
    for _ in range(MAX_REFRESH if model is not None else 1):
        kw: dict[str, Any] = {"counts": counts}
        if nlp.free_feeds:
            kw.update(target_coeffs=coeffs, total_mm=total,
                      feed_range_mm=(limits.feed_min_mm, limits.feed_max_mm))
        else:
            kw.update(target_joints=target_at_feeds(run.polyline, feeds, total))
        if model is not None:
            kw.update(lumen=(model.foot, model.tangent, model.bound))
        sol = nlp.solve(u, feeds, theta, m, warm=sol, **kw)
        solves += 1
        iterations += sol.iterations
        u, feeds = sol.u, sol.feeds
        if model is None:
            break
        change = model.refresh(forward_points_bend_vectors(u, theta, feeds))
        if change < REFRESH_TOLERANCE_MM:
            break
    return sol, solves, iterations


def _on_grid(run: Any, sol: GeneralSolution, model: LumenModel | None, solves: int,
             iterations: int) -> ConstrainedOutcome:
    limits, theta, polyline = run.limits, run.theta, run.polyline
    feeds, u = sol.feeds, sol.u
    length = run.prep.target_length_mm
    grid = feeds_on_grid(feeds, limits.feed_step_mm, limits.feed_min_mm, limits.feed_max_mm)
    target = target_at_feeds(polyline, grid, length)
    cont_target = target_at_feeds(polyline, feeds, length)
    cont = forward_points_bend_vectors(u, theta, feeds)
    on_grid = forward_points_bend_vectors(u, theta, grid)
    rms_cont = float(np.sqrt(np.mean(np.sum((cont[1:] - cont_target[1:]) ** 2, axis=1))))
    rms_grid = float(np.sqrt(np.mean(np.sum((on_grid[1:] - target[1:]) ** 2, axis=1))))
    info = {"mode": "free" if run.free_feeds else "uniform",
            "continuous_mm": [float(f) for f in feeds], "grid_mm": [float(f) for f in grid],
            "grid_step_mm": limits.feed_step_mm, "total_mm": float(np.sum(feeds)),
            "grid_total_mm": float(np.sum(grid)), "target_length_mm": length,
            "rms_continuous_mm": rms_cont, "rms_on_grid_mm": rms_grid,
            "grid_rounding_loss_rms_mm": rms_grid - rms_cont,
            "max_grid_change_mm": float(np.max(np.abs(grid - feeds)))}
    return ConstrainedOutcome(sol, grid, target, model, solves, iterations, info)


def _coeffs(run: Any, total: float) -> np.ndarray | None:
    if not run.free_feeds:
        return None
    return resample_at_arc_length(run.polyline, np.linspace(0.0, total, TARGET_KNOTS))


def constrained_relax(run: Any, u0: np.ndarray, *, free_feeds: bool,
                      lumen: Lumen | None) -> ConstrainedOutcome:
    """Solve the general NLP from ``u0`` (uniform feeds) and put the feeds on the grid.

    Parameters
    ----------
    run : the planner's ``_Run`` (n, theta, M, limits, options, working-frame polyline)
    u0 : (n, 2) float, the plain relaxed optimum
    free_feeds : bool
    lumen : Lumen in the working frame, or None
    """
    n, theta = run.n, run.theta
    feeds0 = np.asarray(run.feeds, dtype=float)
    model = LumenModel(lumen, n) if lumen is not None else None
    nlp = general_nlp(n, run.opt.nlp, free_feeds, None if model is None else model.a)
    if model is not None:  # first foot points at the start's shape
        model.refresh(forward_points_bend_vectors(u0, theta, feeds0))
    sol, solves, its = _solve_refreshing(run, nlp, np.asarray(u0, dtype=float), feeds0,
                                         model, _coeffs(run, run.prep.target_length_mm), None)
    return _on_grid(run, sol, model, solves, its)


def refine_counts(run: Any, counts: np.ndarray, rolls: np.ndarray,
                  model: LumenModel | None) -> ConstrainedOutcome:
    """Counts fixed: rolls and (free) feeds by the NLP, lumen kept; feeds on the grid.

    Parameters
    ----------
    counts : (n,) int
    rolls : (n,) float, rad, working frame (the start)
    model : the run's LumenModel (refreshed in place), or None
    """
    feeds0 = np.asarray(run.feeds, dtype=float)
    nlp = general_nlp(run.n, run.opt.nlp, run.free_feeds,
                      None if model is None else model.a, fixed_counts=True)
    u0 = np.column_stack([np.cos(rolls), np.sin(rolls)])
    sol, solves, its = _solve_refreshing(run, nlp, u0, feeds0, model,
                                         _coeffs(run, run.prep.target_length_mm),
                                         np.asarray(counts, dtype=float))
    return _on_grid(run, sol, model, solves, its)


def lumen_report(lumen: Lumen, model: LumenModel | None, points_working: np.ndarray,
                 feeds: np.ndarray, turn: np.ndarray, multipliers: np.ndarray | None
                 ) -> dict[str, Any]:
    """Clearance along the whole wire, the narrowest point and the active constraints.

    Parameters
    ----------
    lumen : Lumen, working frame
    model : LumenModel refreshed at ``points_working`` (or None)
    points_working : (n+1, 3) float, mm, the plan's shape in the working frame
    feeds : (n,) float, mm
    turn : (3, 3), working frame -> plan frame
    multipliers : (S,) float or None, the relaxed NLP's lumen multipliers

    Returns
    -------
    dict (plain JSON): ``min_clearance_mm``, ``required_clearance_mm``, ``feasible``,
    ``violation_mm``, ``narrowest`` (arc length, segment, point in the plan frame),
    ``clearance_along_wire`` (arc lengths and clearances at PROFILE_SPACING_MM),
    ``active_constraints`` and the method.
    """
    n = feeds.size
    s_joint = joint_arc_lengths(feeds)
    # chord i: base-first joint i -> i + 1, segment n - i
    a, chord, frac = along_wire(np.linalg.norm(np.diff(points_working, axis=0), axis=1))
    pts = a @ points_working
    s = s_joint[chord] + frac * (s_joint[chord + 1] - s_joint[chord])
    seg = n - chord
    clear = lumen.wall_clearance(pts)
    w = int(np.argmin(clear))
    min_c = float(clear[w])
    violation = max(0.0, lumen.margin_mm - min_c)
    active = []
    if model is not None:
        mc = model.clearance(points_working[None])[0]  # minus the margin
        where = model.where
        for idx in np.flatnonzero(mc <= ACTIVE_TOLERANCE_MM):
            i, f = int(where[idx, 0]), float(where[idx, 1])
            entry = {"segment": int(n - i), "fraction": f,
                     "s_mm": float(s_joint[i] + f * (s_joint[i + 1] - s_joint[i])),
                     "clearance_mm": float(mc[idx] + lumen.margin_mm + MODEL_BUFFER_MM)}
            if multipliers is not None and multipliers.size == mc.size:
                entry["relaxed_multiplier"] = float(multipliers[idx])
            active.append(entry)
    narrow = pts[w] @ turn.T
    return {
        "method": "wall distance (mesh)" if lumen.wall_distance is not None
        else "centerline tube",
        "wire_radius_mm": lumen.wire_radius_mm,
        "required_clearance_mm": lumen.margin_mm,
        "min_clearance_mm": min_c,
        "feasible": bool(violation <= FEASIBILITY_TOLERANCE_MM),
        "violation_mm": violation,
        "narrowest": {"s_mm": float(s[w]), "segment": int(seg[w]),
                      "point_plan_mm": [float(v) for v in narrow]},
        "clearance_along_wire": {"spacing_mm": PROFILE_SPACING_MM,
                                 "s_mm": np.round(s, 5).tolist(),
                                 "clearance_mm": np.round(clear, 5).tolist()},
        "active_constraints": active,
        "samples_per_segment": None if model is None else int(model.a.shape[0] // n),
        "source": lumen.source,
    }


def plan_shape(rolls: np.ndarray, counts: np.ndarray, theta: float,
               feeds: np.ndarray) -> np.ndarray:
    """Forward model of integer counts: (n+1, 3) mm."""
    return forward_points(rolls, np.asarray(counts, dtype=float) * theta, feeds)


def polyline_length(points: np.ndarray) -> float:
    return float(arc_length(points)[-1])

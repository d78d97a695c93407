"""Fields a plan document stores twice must agree with each other, within their rounding.

A plan keeps one source of truth for what the robot executes: ``commands.rolls_rad``,
``commands.counts``, ``commands.feeds_mm`` and ``calibration.theta_per_pinch_rad``. The
rest of the document repeats or derives from them for people and reports, and is
checked against them here, so that a hand edit of the copy a person reads (the
degrees, say) cannot leave the robot executing what the person did not write:

- degrees beside radians: ``commands.rolls_deg``, ``calibration.theta_per_pinch_deg``,
  ``global_roll_deg`` and ``alignment.global_roll_deg`` (to 1e-6 deg); the global roll
  stored at the top and in ``alignment``;
- the segment count ``n``: ``target.n_segments`` (the wire's ``n_segments`` is checked
  by ``robot.check_plan`` with the plan's fit to its wire), the
  ``n + 1`` points of ``predicted_points_mm`` and ``target_points_mm``, the ``n``
  ``errors.per_point_mm`` and feeds of the ``feeds`` report, ``compiled``'s per-segment
  lists, and its ``n_pinches`` = the sum of the counts;
- ``predicted_points_mm``: the forward model of the commands (to 1e-6 mm), and the
  ``errors`` the distances from it to ``target_points_mm`` (their min, max, mean, RMS);
- the ``feeds`` report: the last on-grid feeds are ``commands.feeds_mm``, each on the
  stage's grid step (``limits.feed_step_mm``) and within two steps of its continuous
  feed, which add up to ``total_mm``;
- the fit check and the lumen report: ``penetrates_wall`` and ``feasible`` agree with
  the clearances they are computed from (rounded to 4 and 5 decimals there).

Only fields present are checked (a plan may be minimal); a primary field that is not
valid is left to the typed checks of the caller.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from .kinematics import forward_points

DEG_TOL = 1e-6  # deg: degrees beside radians
POINT_TOL_MM = 1e-6  # recomputed points and distances
FEED_TOL_MM = 1e-9  # a copied feed
_MISSING = object()


def _get(doc: Any, dotted: str) -> Any:
    node = doc
    for key in dotted.split("."):
        if not isinstance(node, dict) or key not in node:
            return _MISSING
        node = node[key]
    return node


def _number(value: Any) -> float | None:
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    x = float(value)
    return x if math.isfinite(x) else None


def _numbers(value: Any) -> np.ndarray | None:
    """A list of finite numbers as a float array, else None."""
    if not isinstance(value, list):
        return None
    xs = [_number(v) for v in value]
    return None if any(x is None for x in xs) else np.array(xs, dtype=float)


def _points(value: Any) -> np.ndarray | None:
    """An (m, 3) list of finite numbers as an array, else None."""
    if not isinstance(value, list) or not all(isinstance(r, list) and len(r) == 3
                                              for r in value):
        return None
    rows = [_numbers(r) for r in value]
    return None if any(r is None for r in rows) else np.array(rows, dtype=float)


class _Plan:
    """The primaries of a document, each None when absent or not valid."""

    def __init__(self, doc: dict[str, Any]) -> None:
        self.doc = doc
        self.rolls = _numbers(_get(doc, "commands.rolls_rad"))
        counts = _get(doc, "commands.counts")
        self.counts = (np.array(counts, dtype=float) if isinstance(counts, list) and all(
            isinstance(c, int) and not isinstance(c, bool) and c >= 0 for c in counts)
            else None)
        self.feeds = _numbers(_get(doc, "commands.feeds_mm"))
        self.theta = _number(_get(doc, "calibration.theta_per_pinch_rad"))
        lengths = {len(a) for a in (self.rolls, self.counts, self.feeds) if a is not None}
        self.n = lengths.pop() if len(lengths) == 1 and self.rolls is not None else None

    @property
    def complete(self) -> bool:
        return (self.n is not None and self.counts is not None and self.feeds is not None
                and self.theta is not None and len(self.counts) == len(self.feeds) == self.n)


def _deg_vs_rad(deg_field: str, rad_field: str, what: str = "") -> Callable[[_Plan], str]:
    def check(plan: _Plan) -> str:
        deg = _get(plan.doc, deg_field)
        if deg is _MISSING:
            return ""
        rad = _get(plan.doc, rad_field)
        if isinstance(rad, list):
            rads, degs = _numbers(rad), _numbers(deg)
            if rads is None:
                return ""  # the typed checks refuse it
            if degs is None or len(degs) != len(rads):
                return (f"{deg_field} must be {len(rads)} finite numbers, the degrees of "
                        f"{rad_field}")
            for i, (d, r) in enumerate(zip(degs.tolist(), rads.tolist(), strict=True)):
                if abs(d - math.degrees(r)) > DEG_TOL * max(1.0, abs(d)):
                    return (f"{deg_field}[{i}] = {d!r} deg{what.format(i + 1)} disagrees with "
                            f"{rad_field}[{i}] = {r!r} rad = {math.degrees(r):.6f} deg (the "
                            "robot executes the radians)")
            return ""
        r, d = _number(rad), _number(deg)
        if r is None:
            return ""
        if d is None or abs(d - math.degrees(r)) > DEG_TOL * max(1.0, abs(d)):
            return (f"{deg_field} = {deg!r} disagrees with {rad_field} = {rad!r} rad = "
                    f"{math.degrees(r):.6f} deg")
        return ""
    return check


def _global_roll_copies(plan: _Plan) -> str:
    top, inner = _get(plan.doc, "global_roll_rad"), _get(plan.doc, "alignment.global_roll_rad")
    if _MISSING in (top, inner) or _number(top) is None:
        return ""
    if _number(inner) is None or abs(_number(inner) - _number(top)) > 1e-12:
        return f"alignment.global_roll_rad = {inner!r} disagrees with global_roll_rad = {top!r}"
    return ""


def _sized(plan: _Plan, name: str, value: Any, size: int) -> str:
    if value is _MISSING:
        return ""
    if not isinstance(value, list) or len(value) != size:
        got = len(value) if isinstance(value, list) else type(value).__name__
        return (f"{name} has {got} entries but commands has {plan.n} segment(s) "
                f"(expected {size})")
    return ""


def _segment_counts(plan: _Plan) -> str:
    if plan.n is None:
        return ""
    n, doc = plan.n, plan.doc
    # (wire.n_segments against the commands: robot.check_plan's whole-plan check)
    value = _get(doc, "target.n_segments")
    if value is not _MISSING and value != n:
        return f"target.n_segments = {value!r} but commands has {n} segment(s)"
    sized = [("predicted_points_mm", n + 1), ("target_points_mm", n + 1),
             ("errors.per_point_mm", n), ("compiled.roll_error_deg", n),
             ("compiled.feed_error_mm", n)]
    for stage in ("feeds", "feeds.after_counts"):
        sized += [(f"{stage}.continuous_mm", n), (f"{stage}.grid_mm", n)]
    for name, size in sized:
        msg = _sized(plan, name, _get(doc, name), size)
        if msg:
            return msg
    pinches = _get(doc, "compiled.n_pinches")
    if pinches is not _MISSING and plan.counts is not None and pinches != int(plan.counts.sum()):
        return (f"compiled.n_pinches = {pinches!r} but commands.counts add up to "
                f"{int(plan.counts.sum())}")
    return ""


def _predicted(plan: _Plan) -> str:
    pts = _get(plan.doc, "predicted_points_mm")
    if pts is _MISSING or not plan.complete:
        return ""
    have = _points(pts)
    model = forward_points(plan.rolls, plan.counts * plan.theta, plan.feeds)
    if have is None or have.shape != model.shape:
        return "predicted_points_mm must be (n + 1) points [x, y, z] of finite numbers"
    gap = np.linalg.norm(have - model, axis=1)
    if gap.max() > POINT_TOL_MM:
        k = int(np.argmax(gap))
        return (f"predicted_points_mm[{k}] is {gap[k]:.3g} mm from the forward model of "
                "commands and calibration (the shape shown is not the one the commands "
                "make)")
    return ""


def _errors(plan: _Plan) -> str:
    errors = _get(plan.doc, "errors")
    if not isinstance(errors, dict):
        return ""
    per = _numbers(errors.get("per_point_mm"))
    if per is None:
        return "errors.per_point_mm must be a list of finite numbers"
    have, goal = (_points(_get(plan.doc, k)) for k in ("predicted_points_mm",
                                                        "target_points_mm"))
    if have is not None and goal is not None and have.shape == goal.shape \
            and len(per) == len(have) - 1:
        gap = np.abs(np.linalg.norm(have[1:] - goal[1:], axis=1) - per)
        if gap.max() > POINT_TOL_MM:
            k = int(np.argmax(gap))
            return (f"errors.per_point_mm[{k}] = {float(per[k])!r} mm is not the distance from "
                    f"predicted_points_mm[{k + 1}] to target_points_mm[{k + 1}]")
    if per.size == 0:
        return ""
    stats = {"min_mm": per.min(), "max_mm": per.max(), "mean_mm": per.mean(),
             "rms_mm": math.sqrt(float(np.mean(per ** 2)))}
    for key, value in stats.items():
        if key in errors and (_number(errors[key]) is None
                              or abs(_number(errors[key]) - value) > 1e-9):
            return f"errors.{key} = {errors[key]!r} but errors.per_point_mm give {value:.9g}"
    return ""


def _feed_stage(plan: _Plan, name: str, stage: Any) -> str:
    if not isinstance(stage, dict):
        return ""
    cont, grid = _numbers(stage.get("continuous_mm")), _numbers(stage.get("grid_mm"))
    if cont is None or grid is None or len(cont) != len(grid):
        return f"{name}.continuous_mm and {name}.grid_mm must be equal-length lists of numbers"
    step = _number(_get(plan.doc, "limits.feed_step_mm"))
    if "grid_step_mm" in stage and step is not None and stage["grid_step_mm"] != step:
        return (f"{name}.grid_step_mm = {stage['grid_step_mm']!r} but limits.feed_step_mm = "
                f"{step!r}")
    if step:
        off = np.abs(grid / step - np.round(grid / step))
        if off.max() > 1e-6:
            k = int(np.argmax(off))
            return (f"{name}.grid_mm[{k}] = {float(grid[k])!r} mm is not on the {step:g} mm "
                    "feed grid")
    change = np.abs(grid - cont)
    if change.max() > 2.0 * (step or 0.0) + POINT_TOL_MM:
        k = int(np.argmax(change))
        return (f"{name}.grid_mm[{k}] = {float(grid[k])!r} mm is not its continuous feed "
                f"{float(cont[k])!r} mm put on the grid")
    total = _number(stage.get("total_mm"))
    if "total_mm" in stage and (total is None or abs(total - cont.sum()) > POINT_TOL_MM):
        return (f"{name}.total_mm = {stage['total_mm']!r} but {name}.continuous_mm add up "
                f"to {cont.sum():.9g}")
    return ""


def _feeds(plan: _Plan) -> str:
    report = _get(plan.doc, "feeds")
    if not isinstance(report, dict):
        return ""
    stages = [("feeds", report)]
    if isinstance(report.get("after_counts"), dict):
        stages.append(("feeds.after_counts", report["after_counts"]))
    for name, stage in stages:
        msg = _feed_stage(plan, name, stage)
        if msg:
            return msg
    name, last = stages[-1]
    grid = _numbers(last.get("grid_mm"))
    if plan.feeds is not None and grid is not None and len(grid) == len(plan.feeds):
        gap = np.abs(grid - plan.feeds)
        if gap.max() > FEED_TOL_MM:
            k = int(np.argmax(gap))
            return (f"commands.feeds_mm[{k}] = {float(plan.feeds[k])!r} mm (segment {k + 1}) "
                    f"disagrees with {name}.grid_mm[{k}] = {float(grid[k])!r} mm, the feeds "
                    "planned")
    return ""


def _stored_min(field: str, low: float | None, values_field: str,
                values: np.ndarray | None, tol: float) -> str:
    """A stored minimum against the list it is the minimum of (within ``tol``)."""
    if low is None or values is None or not values.size or abs(values.min() - low) <= tol:
        return ""
    return f"{field} = {low!r} but {values_field} reach down to {float(values.min())!r} mm"


def _fit_check(plan: _Plan) -> str:
    fit = _get(plan.doc, "anatomy.fit_check")
    if not isinstance(fit, dict):
        return ""
    half = 0.5e-4 + 1e-12  # the fit check rounds clearances to 4 decimals
    low = _number(fit.get("min_clearance_mm"))
    method = fit.get("method")
    key = {"mesh": "clearance_mesh_mm", "centerline": "clearance_centerline_mm"}.get(
        method if isinstance(method, str) else "")
    values = _numbers(fit.get(key)) if key else None
    msg = _stored_min("anatomy.fit_check.min_clearance_mm", low,
                      f"anatomy.fit_check.{key}", values, 2 * half)
    if msg:
        return msg
    flag = fit.get("penetrates_wall")
    if low is not None and isinstance(flag, bool) and (
            (flag and low > half) or (not flag and low < -half)):
        return (f"anatomy.fit_check.penetrates_wall = {str(flag).lower()} disagrees with its "
                f"min_clearance_mm = {low!r} (the wall is crossed below 0)")
    return ""


def _lumen(plan: _Plan) -> str:
    from .planner._lumen import FEASIBILITY_TOLERANCE_MM  # noqa: PLC0415 - rarely needed

    lumen = _get(plan.doc, "lumen")
    if not isinstance(lumen, dict):
        return ""
    low, need = _number(lumen.get("min_clearance_mm")), _number(lumen.get(
        "required_clearance_mm"))
    along = _numbers(_get(lumen, "clearance_along_wire.clearance_mm"))
    msg = _stored_min("lumen.min_clearance_mm", low, "lumen.clearance_along_wire.clearance_mm",
                      along, 0.5e-5 + 1e-12)  # rounded to 5 decimals there
    if msg:
        return msg
    if low is None or need is None:
        return ""
    violation = max(0.0, need - low)
    stated = lumen.get("violation_mm", violation)
    if _number(stated) is None or abs(_number(stated) - violation) > 1e-9:
        return (f"lumen.violation_mm = {stated!r} but required_clearance_mm - "
                f"min_clearance_mm = {violation:.9g}")
    feasible = lumen.get("feasible")
    if isinstance(feasible, bool) and feasible != (violation <= FEASIBILITY_TOLERANCE_MM):
        return (f"lumen.feasible = {str(feasible).lower()} disagrees with its clearance "
                f"{low!r} mm against the required {need!r} mm")
    return ""


_CHECKS: tuple[Callable[[_Plan], str], ...] = (
    _segment_counts,
    _deg_vs_rad("commands.rolls_deg", "commands.rolls_rad", " (segment {})"),
    _deg_vs_rad("calibration.theta_per_pinch_deg", "calibration.theta_per_pinch_rad"),
    _deg_vs_rad("global_roll_deg", "global_roll_rad"),
    _deg_vs_rad("alignment.global_roll_deg", "alignment.global_roll_rad"),
    _global_roll_copies,
    _feeds,
    _predicted,
    _errors,
    _fit_check,
    _lumen,
)


def disagreement(document: dict[str, Any]) -> str:
    """The first field of ``document`` that disagrees with its other copy, or "".

    See the module docstring for the fields and their tolerances.
    """
    if not isinstance(document, dict):
        return ""
    plan = _Plan(document)
    for check in _CHECKS:
        msg = check(plan)
        if msg:
            return msg
    return ""

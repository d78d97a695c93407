"""The cheap screening model that proposes each family's candidates for the navigation.

A tip's shape fit to the path with free placement and torque: its base at depth
``delta`` (0 to 6 mm) past the window's proximal end, its shaft along the path there, its
best torque about the shaft (closed-form 2D Procrustes), RMS at equal arc length every
1 mm (base left out). Milliseconds per tip, so a family's every size, placement and
continuous shape parameter can be screened; the navigation simulation then chooses among
the best few (:mod:`cohort._navigate`), so the endpoint that decides is navigation, not
this fit.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy import optimize

from plancore.metrics import arc_length, resample_at_arc_length

from ._shapes import StudyTip, j_tip, one_bend_tip, two_bend_tip

DEPTHS_MM = (0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0)
FIT_SPACING_MM = 1.0


@dataclass(frozen=True)
class Fit:
    """A tip's screening fit: RMS (mm), its torque (rad, the roll to push at) and depth."""

    rms_mm: float
    torque_rad: float
    depth_mm: float


class WindowFit:
    """The path beyond the window's proximal end in local frames, one per depth.

    Parameters
    ----------
    target : an :class:`anatomy.AnatomyTarget`
    tip_length_mm : the shaped length compared
    depths_mm : base depths tried (those that leave the path's end are dropped)
    """

    def __init__(self, target, tip_length_mm: float, depths_mm=DEPTHS_MM) -> None:
        from navigation import insertion_frame  # noqa: PLC0415

        path = target.path.path
        s0 = float(target.window.s_start)
        self.arcs = np.arange(1, int(round(tip_length_mm / FIT_SPACING_MM)) + 1) \
            * FIT_SPACING_MM
        base_R = np.asarray(target.transform[:3, :3], dtype=float)
        local, depths = [], []
        for d in depths_mm:
            s = s0 + d
            if s + self.arcs[-1] > path.length + 1e-9:
                continue
            if d == 0.0:  # the target's own base frame
                R, origin = base_R, np.asarray(target.transform[:3, 3], dtype=float)
            else:
                R = insertion_frame(path, s, base_R, s0)
                origin = np.array([np.interp(s, path.s, path.points[:, k]) for k in range(3)])
            q = np.stack([np.interp(s + self.arcs, path.s, path.points[:, k])
                          for k in range(3)], axis=1)
            local.append((q - origin) @ R)
            depths.append(d)
        self.depths = np.array(depths)
        self.local = np.array(local)  # (depths, k, 3)

    def __call__(self, points: np.ndarray) -> Fit:
        """The best (depth, torque) fit of a tip polyline (base frame, base first)."""
        pts = np.asarray(points, dtype=float)
        s = arc_length(pts)
        if s[-1] < self.arcs[-1] - 1e-6:  # a shorter shape: compare what it has
            p = resample_at_arc_length(pts, np.minimum(self.arcs, s[-1]))
        else:
            p = resample_at_arc_length(pts, self.arcs)
        q = self.local
        cross = np.sum(p[None, :, 0] * q[:, :, 1] - p[None, :, 1] * q[:, :, 0], axis=1)
        dot = np.sum(p[None, :, 0] * q[:, :, 0] + p[None, :, 1] * q[:, :, 1], axis=1)
        g = np.arctan2(cross, dot)
        c, sn = np.cos(g), np.sin(g)
        x = c[:, None] * p[None, :, 0] - sn[:, None] * p[None, :, 1]
        y = sn[:, None] * p[None, :, 0] + c[:, None] * p[None, :, 1]
        d2 = (x - q[:, :, 0]) ** 2 + (y - q[:, :, 1]) ** 2 + (p[None, :, 2] - q[:, :, 2]) ** 2
        rms = np.sqrt(d2.mean(axis=1))
        i = int(np.argmin(rms))
        return Fit(float(rms[i]), float(g[i]), float(self.depths[i]))


def best_distinct(scored: list[tuple[Fit, StudyTip]], k: int,
                  distinct: Callable[[StudyTip, StudyTip], bool] | None = None
                  ) -> list[tuple[Fit, StudyTip]]:
    """The ``k`` best-fitting tips, each ``distinct`` from those kept (default: any)."""
    out: list[tuple[Fit, StudyTip]] = []
    for fit, tip in sorted(scored, key=lambda ft: ft[0].rms_mm):
        if all(distinct is None or distinct(tip, t) for _, t in out):
            out.append((fit, tip))
        if len(out) == k:
            break
    return out


def _param_distance(a: StudyTip, b: StudyTip, scale: dict[str, float]) -> float:
    return math.sqrt(sum(((a.params[n] - b.params[n]) / s) ** 2 for n, s in scale.items()))


def _polish(make: Callable[..., StudyTip], fit: WindowFit, x0: np.ndarray,
            bounds: list[tuple[float, float]], length_mm: float) -> tuple[Fit, StudyTip] | None:
    """Nelder-Mead on the screening fit from ``x0`` within ``bounds``."""
    def objective(x: np.ndarray) -> float:
        try:
            return fit(make(*x, length_mm).points).rms_mm
        except ValueError:  # the bent part does not fit on the tip
            return 1e3
    res = optimize.minimize(objective, x0, method="Nelder-Mead", bounds=bounds,
                            options={"xatol": 0.05, "fatol": 1e-3, "maxfev": 150})
    try:
        tip = make(*res.x, length_mm)
    except ValueError:
        return None
    return fit(tip.points), tip


def _grid_and_polish(make: Callable[..., StudyTip], grid: list[tuple[float, ...]],
                     bounds: list[tuple[float, float]], fit: WindowFit, length_mm: float,
                     k: int, scale: dict[str, float], starts: int = 3
                     ) -> list[tuple[Fit, StudyTip]]:
    scored = []
    for x in grid:
        try:
            tip = make(*x, length_mm)
        except ValueError:
            continue
        scored.append((fit(tip.points), tip))
    scored.sort(key=lambda ft: ft[0].rms_mm)
    polished = [p for p in (_polish(make, fit, np.array([tip.params[n] for n in scale]),
                                    bounds, length_mm) for _, tip in scored[:starts]) if p]
    return best_distinct(polished + scored, k,
                         lambda a, b: _param_distance(a, b, scale) >= 1.0)


def j_candidates(fit: WindowFit, length_mm: float, k: int) -> list[tuple[Fit, StudyTip]]:
    """J tips of radius 1 to 3 mm (every 0.25 mm), ``k`` best at least 0.5 mm apart."""
    scored = [(fit(t.points), t) for t in (j_tip(r, length_mm)
                                           for r in np.linspace(1.0, 3.0, 9))]
    return best_distinct(scored, k, lambda a, b: abs(a.params["radius_mm"]
                                                     - b.params["radius_mm"]) >= 0.5)


def one_bend_candidates(fit: WindowFit, length_mm: float, k: int
                        ) -> list[tuple[Fit, StudyTip]]:
    """One hand bend (15-150 deg, 0.5-10 mm beyond): grid, then Nelder-Mead."""
    grid = [(a, d) for a in (15, 30, 45, 60, 75, 90, 120, 150)
            for d in (0.5, 1.0, 2.0, 3.0, 5.0, 7.0, 10.0)]
    return _grid_and_polish(one_bend_tip, grid, [(15.0, 150.0), (0.5, 10.0)], fit,
                            length_mm, k, {"angle_deg": 15.0, "distal_mm": 1.0})


def two_bend_candidates(fit: WindowFit, length_mm: float, k: int
                        ) -> list[tuple[Fit, StudyTip]]:
    """Two hand bends (proximal 15-150 deg, 0.5-10 mm, distal -150..150 deg, 0.5-10 mm):
    grid, then Nelder-Mead."""
    grid = [(a1, b, a2, d) for a1 in (20, 45, 70, 90, 120) for b in (1.0, 3.0, 6.0)
            for a2 in (-90, -45, 45, 90) for d in (1.0, 3.0, 6.0)]
    return _grid_and_polish(two_bend_tip, grid,
                            [(15.0, 150.0), (0.5, 10.0), (-150.0, 150.0), (0.5, 10.0)], fit,
                            length_mm, k, {"angle1_deg": 15.0, "between_mm": 1.0,
                                           "angle2_deg": 15.0, "distal_mm": 1.0})

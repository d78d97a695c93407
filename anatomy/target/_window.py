"""The tip window: the stretch of the path the shaped tip must follow.

Default rule: the window's distal end lies ``DEFAULT_INTO_BRANCH_MM`` (5 mm) into the
target branch past the last bifurcation on the path (for ica_pcom: 5 mm into the PComm
past its origin on the ICA), clipped to the path's end; with no bifurcation on the path
it is the path's end. Given the network, the bifurcation is taken where the path's
centerline has separated from the other branches at its last junction by half the
parent's radius (:func:`branch_origin_s`): the node where Dijkstra paths merge moves with
the surface's tessellation (by up to 0.6 mm on the phantom when its faces are
subdivided), the separation point moves by < 0.1 mm. The window spans the shapeable tip
length proximally from there.
``window_end_mm`` (arc length from the path's start; negative counts back from its end)
and ``tip_length_mm`` override.

Arc lengths along the path are measured on a copy smoothed over ``PATH_SMOOTHING_MM``
(:func:`smooth_path`): the sub-millimetre wiggles an extracted centerline has near its
junctions lengthen it by up to 1% in a way that depends on the mesh, so that the window's
proximal end (20 mm of arc back) would move by 0.2 mm between two tessellations of the
same vessel.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.ndimage import gaussian_filter1d

from .._errors import TargetWindowError
from ..centerlines import CenterlineNetwork, NetworkPath, point_to_polyline
from ..centerlines._smooth import arc_length

DEFAULT_INTO_BRANCH_MM = 5.0
DEFAULT_TIP_LENGTH_MM = 20.0
# separation from the other branches, as a fraction of the parent's radius at the junction,
# that marks where the target branch leaves its parent
ORIGIN_SEPARATION = 0.5
# Gaussian width (mm of arc) of the smoothing applied to a path before the window is cut
PATH_SMOOTHING_MM = 0.5
_FINE_STEP_MM = 0.05


def smooth_path(path: NetworkPath, sigma_mm: float = PATH_SMOOTHING_MM) -> NetworkPath:
    """``path`` Gaussian-smoothed along its arc length (ends kept), arc lengths remapped.

    The points are resampled at 0.05 mm and smoothed with width ``sigma_mm``; radii
    follow, and the arc lengths of junctions and pieces are mapped through the sample
    correspondence. Lengths cut along the result (the tip window) do not pick up the
    centerline's wiggles. Bias on a bend of radius R: about sigma^2 / (2 R) towards its
    inside (0.025 mm for sigma = 0.5 mm, R = 5 mm).
    """
    if sigma_mm <= 0 or len(path.points) < 3 or path.length <= 0:
        return path
    n = max(int(np.ceil(path.length / _FINE_STEP_MM)), 2)
    s_raw = np.linspace(0.0, path.length, n + 1)
    fine = np.stack([np.interp(s_raw, path.s, path.points[:, k]) for k in range(3)], axis=1)
    sm = gaussian_filter1d(fine, sigma_mm / (s_raw[1] - s_raw[0]), axis=0, mode="nearest")
    sm[0], sm[-1] = fine[0], fine[-1]
    s_new = arc_length(sm)

    def remap(x):
        return np.interp(x, s_raw, s_new)

    return replace(path, points=sm, radii=np.interp(s_raw, path.s, path.radii), s=s_new,
                   pieces=[(b, float(remap(a0)), float(remap(a1))) for b, a0, a1 in path.pieces],
                   junctions=[(float(remap(x)), node, deg) for x, node, deg in path.junctions])


@dataclass(frozen=True)
class TipWindow:
    """Arc lengths along the path (mm) of the window's proximal and distal ends.

    rule : how the distal end was chosen; bifurcation_s : arc length of the last
    bifurcation on the path (None if there is none); clipped : the default end was
    past the path's end and was clipped to it
    """

    s_start: float
    s_end: float
    rule: str
    bifurcation_s: float | None
    clipped: bool = False

    @property
    def length(self) -> float:
        return self.s_end - self.s_start

    def to_dict(self) -> dict:
        return {"s_start_mm": round(self.s_start, 4), "s_end_mm": round(self.s_end, 4),
                "length_mm": round(self.length, 4), "rule": self.rule,
                "last_bifurcation_s_mm": None if self.bifurcation_s is None
                else round(self.bifurcation_s, 4), "clipped_to_path_end": self.clipped}


def branch_origin_s(path: NetworkPath, network: CenterlineNetwork,
                    separation: float = ORIGIN_SEPARATION) -> float | None:
    """Arc length (mm) on ``path`` where it leaves its last junction's other branches.

    The first point past the last junction node (degree >= 3) whose distance to every
    other branch at that node reaches ``separation`` x the path's radius at the node,
    interpolated linearly between samples. None when the path passes no junction; the
    node's own arc length when no other branch is there or the path never separates.
    """
    junctions = [(s, n) for s, n, deg in path.junctions if deg >= 3]
    if not junctions:
        return None
    s_node, node = junctions[-1]
    on_path = {b for b, _s0, _s1 in path.pieces}
    others = [b.points for b in network.branches
              if node in (b.start, b.end) and b.id not in on_path and len(b.points) >= 2]
    if not others:
        return float(s_node)
    past = path.s >= s_node - 1e-9
    s, pts = path.s[past], path.points[past]
    d = np.min([point_to_polyline(pts, q) for q in others], axis=0)
    tau = separation * float(np.interp(s_node, path.s, path.radii))
    hit = np.nonzero(d >= tau)[0]
    if len(hit) == 0:
        return float(s_node)
    k = int(hit[0])
    if k == 0:
        return float(s[0])
    return float(s[k - 1] + (tau - d[k - 1]) / (d[k] - d[k - 1]) * (s[k] - s[k - 1]))


def tip_window(path: NetworkPath, *, tip_length_mm: float = DEFAULT_TIP_LENGTH_MM,
               window_end_mm: float | None = None,
               into_branch_mm: float = DEFAULT_INTO_BRANCH_MM,
               network: CenterlineNetwork | None = None) -> TipWindow:
    """Choose the window on ``path`` (see the module docstring for the rule).

    ``network`` (the one ``path`` runs on) places the bifurcation by separation
    (:func:`branch_origin_s`); without it, at the last junction node.

    Raises
    ------
    TargetWindowError
        When the window does not fit between the path's start and its end.
    """
    L = path.length
    if not tip_length_mm > 0:
        raise TargetWindowError(f"tip length {tip_length_mm!r} mm is invalid; allowed: > 0")
    if network is not None:
        last = branch_origin_s(path, network)
    else:
        bif = [s for s, _n, deg in path.junctions if deg >= 3]
        last = bif[-1] if bif else None
    clipped = False
    if window_end_mm is not None:
        end = float(window_end_mm) if window_end_mm >= 0 else L + float(window_end_mm)
        if not 0 < end <= L + 1e-9:
            raise TargetWindowError(f"window end {window_end_mm:g} mm is off the path (its "
                                    f"length is {L:.1f} mm); allowed: 0 < end <= {L:.1f}, or "
                                    "negative to count back from the end")
        rule = f"window end given: {end:.2f} mm from the path's start"
    elif last is not None:
        end = last + into_branch_mm
        rule = (f"{into_branch_mm:g} mm into the target branch past the last bifurcation "
                f"(at {last:.2f} mm)")
        if end > L:
            end, clipped = L, True
            rule += "; clipped to the path's end"
    else:
        end = L
        rule = "no bifurcation on the path: the path's end"
    end = min(end, L)
    start = end - float(tip_length_mm)
    if start < -1e-9:
        raise TargetWindowError(f"the {tip_length_mm:g} mm tip does not fit: only {end:.1f} mm "
                                "of path lie proximal to the window's end; start the path "
                                f"further back or use --tip-length {max(end, 0.0):.1f}")
    return TipWindow(max(start, 0.0), end, rule, last, clipped)

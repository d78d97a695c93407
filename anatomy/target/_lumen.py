"""The lumen around a tip target, for the planner: the path's centerline and radius over
the window (a tube), and the signed distance to the vessel wall against the mesh.

Everything is handed over in the target's base frame (the frame of
``AnatomyTarget.base_frame_points``), as a :class:`plancore.planner.Lumen`; plancore
never sees the mesh, only the callable. Wall distance: unsigned distance to the open
surface (libigl's AABB tree, built once), signed by the fast winding number of the
surface closed at its ports (> 0.5: inside the lumen), as in :func:`.fit_check`.
"""

from __future__ import annotations

from typing import Any

import igl
import numpy as np

from plancore._errors import check_finite_scalar
from plancore.planner import Lumen

from ..mesh import VesselMesh
from ._frame import to_base, to_patient

# centerline kept on each side of the window, mm (the wire may cut a corner past it)
LUMEN_PAD_PROXIMAL_MM = 3.0
LUMEN_PAD_DISTAL_MM = 6.0


class WallDistance:
    """Signed distance (mm, > 0 inside) from points to a vessel wall, in a given frame.

    Parameters
    ----------
    vessel : VesselMesh
    patient_from_frame : (4, 4) float, maps the points' frame to the mesh's axes
    """

    def __init__(self, vessel: VesselMesh, patient_from_frame: np.ndarray) -> None:
        self._v = np.ascontiguousarray(vessel.vertices, dtype=float)
        self._f = np.ascontiguousarray(vessel.faces, dtype=np.int64)
        self._tree = igl.AABB()
        self._tree.init(self._v, self._f)
        vc, fc, _ = vessel.capped()
        self._vc = np.ascontiguousarray(vc, dtype=float)
        self._fc = np.ascontiguousarray(fc, dtype=np.int64)
        self._t = np.asarray(patient_from_frame, dtype=float)

    def __call__(self, points: np.ndarray) -> np.ndarray:
        """(m, 3) points in the frame -> (m,) signed distance to the wall, mm."""
        p = np.ascontiguousarray(to_patient(self._t, np.atleast_2d(points)), dtype=float)
        d2, _, _ = self._tree.squared_distance(self._v, self._f, p)
        inside = igl.fast_winding_number(self._vc, self._fc, p) > 0.5
        d = np.sqrt(np.maximum(d2, 0.0))
        return np.where(inside, d, -d)


def lumen_for_target(target: Any, wire_diameter_mm: float, margin_mm: float,
                     *, refine: bool = True) -> Lumen:
    """The planner's lumen for an :class:`anatomy.AnatomyTarget`, in its base frame.

    Parameters
    ----------
    target : AnatomyTarget
    wire_diameter_mm : float, mm
    margin_mm : float, mm, clearance kept beyond the wire radius
    refine : bool
        Refine the tube against the mesh (the wall-distance callable); False uses the
        centerline radius only.

    Returns
    -------
    plancore.planner.Lumen
    """
    wd = check_finite_scalar("wire diameter (mm)", wire_diameter_mm, low=0.0, low_open=True)
    margin = check_finite_scalar("clearance margin (mm)", margin_mm, low=0.0)
    path, win = target.path.path, target.window
    s = path.s
    lo = max(0.0, win.s_start - LUMEN_PAD_PROXIMAL_MM)
    hi = min(float(s[-1]), win.s_end + LUMEN_PAD_DISTAL_MM)
    keep = (s > lo) & (s < hi)
    at = [lo, *s[keep].tolist(), hi]
    pts = np.column_stack([np.interp(at, s, path.points[:, k]) for k in range(3)])
    radii = np.interp(at, s, path.radii)
    base = to_base(target.transform, pts)
    wall = WallDistance(target.vessel, target.transform) if refine else None
    return Lumen(base, np.maximum(radii, 1e-3), 0.5 * wd, margin, wall,
                 source=f"path {target.path.name}, {lo:.1f}-{hi:.1f} mm"
                        + (", refined against the mesh" if refine else ""))

"""Fit check: how close a planned tip shape, placed on the target window, comes to the
vessel wall. Clearance = distance to the wall minus the wire radius, from the mesh
itself (trimesh proximity; negative when the point is outside the lumen, by winding
number) and, as a cross-check, from the centerline radius (r - distance to the
centerline). A negative mesh clearance anywhere is a wall penetration.
"""

from __future__ import annotations

from dataclasses import dataclass

import igl
import numpy as np
import trimesh

from plancore._errors import check_finite_scalar, check_points

from ..centerlines import CenterlineNetwork
from ..mesh import VesselMesh
from ._frame import to_patient


@dataclass(frozen=True)
class FitCheck:
    """Per-point clearances (mm) of a planned shape, base first.

    clearance_mesh_mm : (m,) wall distance (signed: < 0 outside) minus wire radius
    clearance_centerline_mm : (m,) local radius - distance to centerline - wire radius
    """

    points_patient: np.ndarray
    clearance_mesh_mm: np.ndarray | None
    clearance_centerline_mm: np.ndarray
    wire_diameter_mm: float

    @property
    def clearance_mm(self) -> np.ndarray:
        """The mesh clearance when a mesh was available, else the centerline one."""
        return (self.clearance_mesh_mm if self.clearance_mesh_mm is not None
                else self.clearance_centerline_mm)

    @property
    def min_clearance_mm(self) -> float:
        return float(self.clearance_mm.min())

    @property
    def worst_point(self) -> int:
        return int(np.argmin(self.clearance_mm))

    @property
    def penetrates(self) -> bool:
        return bool(self.min_clearance_mm < 0.0)

    def to_dict(self) -> dict:
        r = lambda a: None if a is None else [round(float(x), 4) for x in a]  # noqa: E731
        return {"wire_diameter_mm": self.wire_diameter_mm,
                "min_clearance_mm": round(self.min_clearance_mm, 4),
                "worst_point": self.worst_point, "penetrates_wall": self.penetrates,
                "method": "mesh" if self.clearance_mesh_mm is not None else "centerline",
                "clearance_mesh_mm": r(self.clearance_mesh_mm),
                "clearance_centerline_mm": r(self.clearance_centerline_mm),
                "min_clearance_centerline_mm": round(float(self.clearance_centerline_mm.min()),
                                                     4)}


def clearances(points_patient: np.ndarray, wire_diameter_mm: float,
               network: CenterlineNetwork, vessel: VesselMesh | None) -> FitCheck:
    """Clearances of patient-frame points (m, 3) mm for a wire of the given diameter."""
    pts = check_points("planned points", points_patient, min_points=1)
    wd = check_finite_scalar("wire diameter (mm)", wire_diameter_mm, low=0.0, low_open=True)
    wr = 0.5 * wd
    tree, owner = network._index()
    d_cl, idx = tree.query(pts)
    r_cl = np.array([network.branches[int(b)].radii[int(k)] for b, k in owner[idx]])
    cl = r_cl - d_cl - wr
    mesh_c = None
    if vessel is not None:
        mesh = trimesh.Trimesh(vessel.vertices, vessel.faces, process=False)
        _, dist, _ = trimesh.proximity.closest_point(mesh, pts)
        vc, fc, _ = vessel.capped()
        w = igl.fast_winding_number(vc, fc, np.ascontiguousarray(pts))
        mesh_c = np.where(w > 0.5, dist, -dist) - wr
    return FitCheck(pts, mesh_c, cl, wd)


def fit_check(target, planned_points_base_frame: np.ndarray, wire_diameter_mm: float
              ) -> FitCheck:
    """Place a planned shape (base frame, (m, 3) mm, base first) on ``target``'s window and
    measure its clearance to the vessel wall.

    Parameters
    ----------
    target : AnatomyTarget (its transform, centerlines and vessel mesh are used)
    planned_points_base_frame : (m, 3) float, mm, e.g. the planner's predicted points
    wire_diameter_mm : wire diameter, mm
    """
    base = check_points("planned points", planned_points_base_frame, min_points=1)
    pts = to_patient(target.transform, base)
    return clearances(pts, wire_diameter_mm, target.centerlines, target.vessel)

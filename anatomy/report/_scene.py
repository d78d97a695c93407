"""What the 3D report and the 3D Slicer files show, gathered from a planned anatomy target:
:class:`PlanScene` (patient coordinates, mm, in the vessel's axes)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..target import clearances
from ._geometry import resample_polyline

# spacing of the wire's samples for its clearance colouring, mm
CLEARANCE_STEP_MM = 0.1


@dataclass(frozen=True)
class PlanScene:
    """A planned tip on its vessel, ready to draw.

    Attributes
    ----------
    coordinate_system : "RAS" or "LPS", the axes of every array here
    vessel_vertices, vessel_faces : the vessel surface, mm (None for a point target)
    network_lines : list of (q, 3) mm, every centerline branch
    path_points : (p, 3) mm, the named path (None for a point target)
    path_name : str
    window_points : (w, 3) mm, the target the tip was planned for
    planned_points : (n+1, 3) mm, the planned tip's joints, base first
    wire_points : (d, 3) mm, the planned tip resampled densely
    wire_clearance_mm : (d,) wall clearance of the wire's surface along it (None: no mesh)
    wire_diameter_mm : float
    """

    coordinate_system: str
    vessel_vertices: np.ndarray | None
    vessel_faces: np.ndarray | None
    network_lines: list[np.ndarray]
    path_points: np.ndarray | None
    path_name: str
    window_points: np.ndarray
    planned_points: np.ndarray
    wire_points: np.ndarray
    wire_clearance_mm: np.ndarray | None
    wire_diameter_mm: float

    @property
    def narrowest_index(self) -> int | None:
        """Index into ``wire_points`` of the smallest clearance, or None."""
        if self.wire_clearance_mm is None:
            return None
        return int(np.argmin(self.wire_clearance_mm))

    @property
    def narrowest_clearance_mm(self) -> float | None:
        i = self.narrowest_index
        return None if i is None else float(self.wire_clearance_mm[i])

    @property
    def narrowest_point(self) -> np.ndarray | None:
        i = self.narrowest_index
        return None if i is None else self.wire_points[i]

    @property
    def narrowest_arc_mm(self) -> float | None:
        """Arc length (mm) of the narrowest point from the tip's base."""
        i = self.narrowest_index
        if i is None:
            return None
        return float(np.linalg.norm(np.diff(self.wire_points[:i + 1], axis=0), axis=1).sum())


def scene_from_target(target, planned_patient_mm: np.ndarray, wire_diameter_mm: float
                      ) -> PlanScene:
    """The scene of an :class:`anatomy.AnatomyTarget` and a planned tip on it.

    Parameters
    ----------
    target : AnatomyTarget (vessel, centerlines, path, window)
    planned_patient_mm : (n+1, 3) float, mm, the planned tip in the vessel's axes
    wire_diameter_mm : float, mm
    """
    planned = np.asarray(planned_patient_mm, dtype=float)
    dense = resample_polyline(planned, CLEARANCE_STEP_MM)
    fit = clearances(dense, wire_diameter_mm, target.centerlines, target.vessel)
    return PlanScene(
        coordinate_system=str(target.vessel.coordinate_system),
        vessel_vertices=np.asarray(target.vessel.vertices, dtype=float),
        vessel_faces=np.asarray(target.vessel.faces, dtype=np.int64),
        network_lines=[np.asarray(b.points, dtype=float) for b in target.centerlines.branches],
        path_points=np.asarray(target.path.path.points, dtype=float),
        path_name=str(target.path.name),
        window_points=np.asarray(target.patient_points, dtype=float),
        planned_points=planned, wire_points=dense, wire_clearance_mm=fit.clearance_mm,
        wire_diameter_mm=float(wire_diameter_mm))


def scene_from_points(target_points_mm: np.ndarray, planned_points_mm: np.ndarray,
                      wire_diameter_mm: float) -> PlanScene:
    """The scene of a point target (no vessel): target and planned tip, one frame."""
    planned = np.asarray(planned_points_mm, dtype=float)
    return PlanScene("base frame", None, None, [], None, "point target",
                     np.asarray(target_points_mm, dtype=float), planned,
                     resample_polyline(planned, CLEARANCE_STEP_MM), None,
                     float(wire_diameter_mm))

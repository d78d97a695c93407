"""anatomy: from a segmented vessel surface to the tip target the shaped wire must follow.

Mesh loading and checks (:mod:`anatomy.mesh`), centerlines and the branch network
(:mod:`anatomy.centerlines`), landmarks and named paths (:mod:`anatomy.paths`), the tip
window, base frame and fit check (:mod:`anatomy.target`), and the bundled Circle of
Willis phantom (:mod:`anatomy.phantom`). Units: mm inside. Imports plancore, never robot.
"""

from ._api import DEFAULT_PATH, AnatomyTarget, landmark_problems, target_from_vessel
from ._errors import (
    AnatomyError,
    BackendUnavailableError,
    CenterlineError,
    CoordinateSystemError,
    LandmarkError,
    MeshFileError,
    NoPathError,
    PathNameError,
    TargetWindowError,
    UnitsError,
)
from .centerlines import (
    CenterlineNetwork,
    extract_centerlines,
    read_centerlines,
    vtk_available,
    write_centerlines_csv,
    write_centerlines_vtp,
)
from .mesh import Port, VesselMesh, load_vessel
from .paths import Landmarks, load_landmarks, parse_path_name
from .target import FitCheck, TipWindow, WallDistance, fit_check, lumen_for_target

__all__ = [
    "DEFAULT_PATH",
    "AnatomyError",
    "AnatomyTarget",
    "BackendUnavailableError",
    "CenterlineError",
    "CenterlineNetwork",
    "CoordinateSystemError",
    "FitCheck",
    "LandmarkError",
    "Landmarks",
    "MeshFileError",
    "NoPathError",
    "PathNameError",
    "Port",
    "TargetWindowError",
    "TipWindow",
    "UnitsError",
    "VesselMesh",
    "WallDistance",
    "extract_centerlines",
    "fit_check",
    "landmark_problems",
    "load_landmarks",
    "lumen_for_target",
    "load_vessel",
    "parse_path_name",
    "read_centerlines",
    "target_from_vessel",
    "vtk_available",
    "write_centerlines_csv",
    "write_centerlines_vtp",
]

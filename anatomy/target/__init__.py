"""The tip target on a vessel path: window, base frame, and the fit check."""

from ._fit import FitCheck, clearances, fit_check
from ._frame import SHAFT_TANGENT_MM, base_frame, shaft_direction, to_base, to_patient
from ._lumen import WallDistance, lumen_for_target
from ._window import (
    DEFAULT_INTO_BRANCH_MM,
    DEFAULT_TIP_LENGTH_MM,
    ORIGIN_SEPARATION,
    PATH_SMOOTHING_MM,
    TipWindow,
    branch_origin_s,
    smooth_path,
    tip_window,
)

__all__ = [
    "DEFAULT_INTO_BRANCH_MM",
    "DEFAULT_TIP_LENGTH_MM",
    "ORIGIN_SEPARATION",
    "PATH_SMOOTHING_MM",
    "SHAFT_TANGENT_MM",
    "FitCheck",
    "TipWindow",
    "WallDistance",
    "base_frame",
    "branch_origin_s",
    "clearances",
    "fit_check",
    "lumen_for_target",
    "shaft_direction",
    "smooth_path",
    "tip_window",
    "to_base",
    "to_patient",
]

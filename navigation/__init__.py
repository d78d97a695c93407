"""navigation: push and turn a shaped wire through a patient's vessel, in simulation.

A quasi-static elastic rod (bending and twisting stiffness, the shapeable tip's rest shape
from any tip polyline) is fed from a catheter exit and rolled at its proximal end; every
step solves for static equilibrium against the lumen's signed distance field with exact
second derivatives. Above plancore and anatomy: it uses their types; cohort and the CLI use
it; nothing below imports it. Units: mm, N, rad.
"""

from ._anatomy import scene_from_target
from ._errors import NavigationInputError
from ._field import DistanceField, field_from_mesh, field_from_tubes
from ._insertion import SimSettings, WireFrame, WireInVessel
from ._newton import NewtonSettings
from ._route import Route
from ._run import OUTCOMES, RunLimits, RunResult, Strategy, push_run, strategy_run
from ._scene import NavigationScene, insertion_frame
from ._study import TIP_CHOICES, NavigationStudy, comparison_tips, navigate_tips, study_for_target
from ._sweep import SweepResult, TorqueWindow, roll_sweep
from ._tips import CandidateTip, planned_tip
from ._tubes import bent_tube, y_bifurcation
from ._wire import WireModel, check_tip_points, wire_model

__all__ = [
    "OUTCOMES",
    "TIP_CHOICES",
    "CandidateTip",
    "NavigationInputError",
    "NavigationStudy",
    "SweepResult",
    "TorqueWindow",
    "comparison_tips",
    "navigate_tips",
    "planned_tip",
    "roll_sweep",
    "scene_from_target",
    "study_for_target",
    "DistanceField",
    "NavigationScene",
    "NewtonSettings",
    "Route",
    "RunLimits",
    "RunResult",
    "SimSettings",
    "Strategy",
    "WireFrame",
    "WireInVessel",
    "WireModel",
    "bent_tube",
    "check_tip_points",
    "field_from_mesh",
    "field_from_tubes",
    "insertion_frame",
    "push_run",
    "strategy_run",
    "wire_model",
    "y_bifurcation",
]

"""navigation: push and turn a shaped wire through a patient's vessel, in simulation.

A quasi-static elastic rod (bending and twisting stiffness, the shapeable tip's rest shape
from any tip polyline) is fed from a catheter exit and rolled at its proximal end; every
step solves for static equilibrium against the lumen's signed distance field with exact
second derivatives. Above plancore and anatomy: it uses their types; cohort and the CLI use
it; nothing below imports it. Units: mm, N, rad.
"""

from ._field import DistanceField, field_from_mesh, field_from_tubes
from ._insertion import SimSettings, WireFrame, WireInVessel
from ._newton import NewtonSettings
from ._route import Route
from ._run import OUTCOMES, RunLimits, RunResult, Strategy, push_run, strategy_run
from ._scene import NavigationScene, insertion_frame
from ._tubes import bent_tube, y_bifurcation
from ._wire import WireModel, check_tip_points, wire_model

__all__ = [
    "OUTCOMES",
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

"""plancore: the shaping model, its calibration and the inverse planner.

Units: mm and rad everywhere. Conventions: ``../shared/docs/model.md`` (summarised in
``docs/conventions.md``). plancore imports neither ``anatomy`` nor ``robot``.
"""

from ._errors import InvalidValueError, TipplanError
from .kinematics import (
    bend_matrix,
    bend_matrix_from_vector,
    bend_vectors_to_commands,
    chain_points,
    commands_to_bend_vectors,
    forward_points,
    forward_points_bend_vectors,
)
from .metrics import ShapeErrors, arc_length, resample_at_arc_length, shape_errors
from .plandoc import (
    PlanFormatError,
    check_agreement,
    dumps_plan,
    loads_plan,
    plan_checksum,
    seal,
    verify,
)
from .process import simulate_shaping
from .shapes import SHAPE_NAMES, paper_shape
from .types import Calibration, CommandSequence, HardwareLimits, Wire


def predict_shape(commands: CommandSequence, calibration: Calibration):
    """Forward model of a command sequence: (n+1, 3) float ndarray, mm, base first."""
    return forward_points(
        commands.rolls_rad, commands.bend_angles(calibration), commands.feeds_mm
    )


__all__ = [
    "SHAPE_NAMES",
    "Calibration",
    "CommandSequence",
    "HardwareLimits",
    "InvalidValueError",
    "PlanFormatError",
    "ShapeErrors",
    "TipplanError",
    "Wire",
    "arc_length",
    "bend_matrix",
    "bend_matrix_from_vector",
    "bend_vectors_to_commands",
    "chain_points",
    "check_agreement",
    "commands_to_bend_vectors",
    "dumps_plan",
    "forward_points",
    "forward_points_bend_vectors",
    "loads_plan",
    "paper_shape",
    "plan_checksum",
    "predict_shape",
    "resample_at_arc_length",
    "seal",
    "shape_errors",
    "simulate_shaping",
    "verify",
]

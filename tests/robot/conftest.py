"""Fixtures of the robot tests: the default profile and a builder of sealed plans.

Plans are built from plancore values (``paper_shape``, ``CommandSequence``) and sealed
with ``plancore.plandoc.seal``, as the planner would write them.
"""

from __future__ import annotations

import pytest

import plancore
from plancore.plandoc import seal
from robot import Program, RobotProfile, check_plan, compile_plan, load_profile


class PlanBuilder:
    """Makes sealed plan documents and compiled programs for a profile."""

    def __init__(self, profile: RobotProfile) -> None:
        self.profile = profile

    def doc(self, commands: plancore.CommandSequence, robot_profile: RobotProfile | None = None,
            calibration: plancore.Calibration | None = None, **extra) -> dict:
        """A sealed plan for ``robot_profile`` (its limits and, unless ``calibration`` is
        given, its default calibration), its predicted shape made with that calibration."""
        prof = robot_profile or self.profile
        cal = prof.calibration() if calibration is None else calibration
        # a wire whose shapeable tip holds the feeds (send checks the plan as a whole)
        wire = plancore.Wire(tip_length_mm=max(20.0, 2.0 * commands.n, sum(commands.feeds_mm)),
                             segment_length_mm=2.0, n_segments=commands.n)
        body = {"wire": wire.to_dict(), "calibration": cal.to_dict(),
                "limits": prof.hardware_limits().to_dict(), "commands": commands.to_dict(),
                "predicted_points_mm": plancore.predict_shape(commands, cal).tolist(), **extra}
        return seal(body)

    def program(self, commands: plancore.CommandSequence,
                robot_profile: RobotProfile | None = None, **extra) -> Program:
        prof = robot_profile or self.profile
        return compile_plan(check_plan(self.doc(commands, prof, **extra), prof), prof)


@pytest.fixture(scope="session")
def profile() -> RobotProfile:
    """The shipped default profile (the paper's bench)."""
    return load_profile()


@pytest.fixture(scope="session")
def build(profile: RobotProfile) -> PlanBuilder:
    return PlanBuilder(profile)

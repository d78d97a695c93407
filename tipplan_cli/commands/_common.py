"""Helpers shared by several subcommands."""

from __future__ import annotations

from pathlib import Path

from plancore import Calibration, HardwareLimits


def load_robot_setup(profile_path: Path | None):
    """The robot profile (default: shipped), its calibration and its hardware limits.

    Plans and the robot agree on one grid because both come from the same profile.
    """
    import robot

    profile = robot.load_profile(profile_path)
    calibration: Calibration = profile.calibration()
    limits: HardwareLimits = profile.hardware_limits()
    return profile, calibration, limits

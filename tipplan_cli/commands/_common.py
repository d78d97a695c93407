"""Helpers shared by several subcommands."""

from __future__ import annotations

import argparse
from pathlib import Path

from plancore import Calibration, HardwareLimits


def seed_int(text: str) -> int:
    """argparse type of a ``--seed``: an integer >= 0 (numpy's seeds are non-negative)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"{value} is negative; give an integer >= 0")
    return value


def load_robot_setup(profile_path: Path | None):
    """The robot profile (default: shipped), its calibration and its hardware limits.

    Plans and the robot agree on one grid because both come from the same profile.
    """
    import robot

    profile = robot.load_profile(profile_path)
    calibration: Calibration = profile.calibration()
    limits: HardwareLimits = profile.hardware_limits()
    return profile, calibration, limits

"""Helpers shared by several subcommands."""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path

from plancore import Calibration, HardwareLimits, InvalidValueError


def seed_int(text: str) -> int:
    """argparse type of a ``--seed``: an integer >= 0 (numpy's seeds are non-negative)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"{value} is negative; give an integer >= 0")
    return value


# a camera's noise per point and axis, mm: below a micrometre no camera measures a wire,
# above a millimetre (half a segment) a frame says nothing about the bend
CAMERA_SIGMA_RANGE_MM = (1e-4, 1.0)


def camera_sigma_mm(text: str) -> float:
    """argparse type of a ``--camera-sigma``: mm, within :data:`CAMERA_SIGMA_RANGE_MM`."""
    lo, hi = CAMERA_SIGMA_RANGE_MM
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number (mm)") from None
    if not (math.isfinite(value) and lo <= value <= hi):
        raise argparse.ArgumentTypeError(
            f"{text} mm is outside the plausible range {lo:g} to {hi:g} mm (a camera's noise "
            "per point and axis; default 0.05 mm)")
    return value


def machine_cpus() -> int:
    """CPUs this process may run on (its affinity mask where the OS has one)."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return max(1, os.cpu_count() or 1)


def worker_count(requested: int, option: str, command: str) -> int:
    """A process count from the command line: >= 1, and no more than this machine's CPUs
    (more would only thrash: it is clamped to them, with a one-line warning on stderr).

    Raises
    ------
    InvalidValueError
        Below 1.
    """
    if requested < 1:
        raise InvalidValueError(f"{option} {requested} is invalid; give 1 or more")
    cpus = machine_cpus()
    if requested > cpus:
        print(f"plan-tip {command}: warning: {option} {requested} is more than the {cpus} "
              f"CPU(s) of this machine; using {cpus}", file=sys.stderr)
        return cpus
    return requested


def load_robot_setup(profile_path: Path | None):
    """The robot profile (default: shipped), its calibration and its hardware limits.

    Plans and the robot agree on one grid because both come from the same profile.
    """
    import robot

    profile = robot.load_profile(profile_path)
    calibration: Calibration = profile.calibration()
    limits: HardwareLimits = profile.hardware_limits()
    return profile, calibration, limits


NAVIGATION_MODES = ("push", "strategy")


def add_navigation_arguments(p: argparse.ArgumentParser) -> None:
    """The navigation options (``plan --navigate`` and ``navigate``)."""
    g = p.add_argument_group("navigation (simulated push and turn)")
    g.add_argument("--navigate", action="store_true",
                   help="also simulate pushing and turning the tip through the vessel "
                        "(what 'plan-tip navigate' does)")
    g.add_argument("--from", dest="start", default=None, metavar="WHERE",
                   help="insertion point: 'path-start' (default, 5 mm along the path: the "
                        "petrous ICA on the phantom), 'catheter' (25 mm before the target "
                        "branch), a landmark or port name, or an arc length in mm")
    g.add_argument("--rolls", type=int, default=12, metavar="N",
                   help="proximal rolls tried per tip, evenly spaced (default 12)")
    g.add_argument("--mode", choices=NAVIGATION_MODES, default="push",
                   help="push: fixed roll to the end (torque window); strategy: a "
                        "clinician's pull back and turn when the tip stalls or goes astray")
    g.add_argument("--tips", default=None, metavar="LIST",
                   help="which tips, comma-separated (default all): planned, helix, "
                        "straight, C, S, Angled, Hook, J")
    g.add_argument("--field", choices=("mesh", "centerlines"), default="mesh",
                   help="the lumen: signed distance to the mesh (default) or the "
                        "centerline-radius tube model (faster, for screening)")
    g.add_argument("--jobs", type=int, default=None, metavar="N",
                   help="worker processes (default: the CPUs available)")

"""Execution noise of open-loop shaping, and a simulated execution of a command sequence.

The model has one draw per wire and independent draws per pinch and per segment:

- ``wire_theta_sigma_rad``: wire-to-wire spread of the bend per pinch (one draw per
  wire: material and fixture differences; the paper's 18.7 +/- 0.21 mm chord over three
  wires fixes it);
- ``pinch_theta_sigma_rad``: scatter of each single pinch;
- ``roll_sigma_rad``: error of each absolute nozzle roll;
- ``feed_sigma_mm``: error of each feed.

Used by the virtual robot (pinch by pinch), by the paper benchmark (whole sequences) and
by the executed-result prediction of every plan (:mod:`plancore.robust`), whose default is
:data:`TABLE_I_NOISE`, the one place the fitted noise is written down.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from ._errors import check_finite_scalar
from .process import WireProcessState
from .types import Calibration, CommandSequence


@dataclass(frozen=True)
class ExecutionNoise:
    """Standard deviations of execution errors (rad, mm); all zero = exact execution."""

    wire_theta_sigma_rad: float = 0.0
    pinch_theta_sigma_rad: float = 0.0
    roll_sigma_rad: float = 0.0
    feed_sigma_mm: float = 0.0

    def __post_init__(self) -> None:
        for name in ("wire_theta_sigma_rad", "pinch_theta_sigma_rad", "roll_sigma_rad",
                     "feed_sigma_mm"):
            object.__setattr__(self, name,
                               check_finite_scalar(f"noise.{name}", getattr(self, name), low=0))

    def draw_wire_theta(self, nominal_rad: float, rng: np.random.Generator) -> float:
        """The bend per pinch of one physical wire, rad."""
        return float(nominal_rad + self.wire_theta_sigma_rad * rng.standard_normal())

    def draw_pinch(self, wire_theta_rad: float, rng: np.random.Generator) -> float:
        """The bend of one pinch on that wire, rad."""
        return float(wire_theta_rad + self.pinch_theta_sigma_rad * rng.standard_normal())

    def draw_roll(self, commanded_rad: float, rng: np.random.Generator) -> float:
        return float(commanded_rad + self.roll_sigma_rad * rng.standard_normal())

    def draw_feed(self, commanded_mm: float, rng: np.random.Generator) -> float:
        return float(max(commanded_mm + self.feed_sigma_mm * rng.standard_normal(), 0.0))

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


#: The execution noise fitted to the paper's Table I: what ``plan-tip bench`` (open loop,
#: seed 0, 1000 wires per shape) and ``plan-tip bench --closed-loop`` fit, i.e.
#: ``fit_execution_noise(paper_table_i(), rng=numpy.random.default_rng(0), n_wires=1000)``
#: (``tests/plancore/test_robust.py`` re-fits it). Wire-to-wire 0.598 deg per pinch (the
#: chord's 0.21 mm, held fixed), pinch scatter 2.245 deg, roll scatter 18.17 deg, feed
#: 0.003 mm (the stage's spec, held fixed). Table I hardly constrains the roll scatter (the
#: camera-plane errors of planar shapes depend on it at second order; the fit's standard
#: error exceeds its value): it is the least certain and, on 3D tips, the largest term.
#: A robot profile may override it (``[execution]``, :meth:`robot.RobotProfile.execution_noise`).
TABLE_I_NOISE = ExecutionNoise(wire_theta_sigma_rad=0.010444039925514317,
                               pinch_theta_sigma_rad=0.03917731360840817,
                               roll_sigma_rad=0.3171906348272216, feed_sigma_mm=0.003)


@dataclass(frozen=True)
class Execution:
    """One simulated execution.

    Attributes
    ----------
    rolls_rad : (n,) float, rad, rolls actually applied
    bends_rad : (n,) float, rad, total bend applied to each segment
    feeds_mm : (n,) float, mm, feeds actually applied
    points : (n+1, 3) float, mm, realised shape, base first
    """

    rolls_rad: np.ndarray
    bends_rad: np.ndarray
    feeds_mm: np.ndarray
    points: np.ndarray


def execute(
    commands: CommandSequence,
    calibration: Calibration,
    noise: ExecutionNoise,
    rng: np.random.Generator,
    *,
    true_theta_per_pinch_rad: float | None = None,
) -> Execution:
    """Shape one wire through the step-by-step process with noisy actuation.

    Parameters
    ----------
    commands : the sequence as planned
    calibration : what the plan assumed (used as the wire's mean bend unless
        ``true_theta_per_pinch_rad`` says what the wire really does, e.g. to model a
        calibration bias)
    noise : execution noise
    rng : explicit random generator

    Returns
    -------
    Execution
    """
    nominal = (calibration.theta_per_pinch_rad if true_theta_per_pinch_rad is None
               else float(true_theta_per_pinch_rad))
    wire_theta = noise.draw_wire_theta(nominal, rng)
    n = commands.n
    rolls, bends, feeds = np.zeros(n), np.zeros(n), np.zeros(n)
    state = WireProcessState()
    for k in range(n):
        feeds[k] = noise.draw_feed(commands.feeds_mm[k], rng)
        state.feed(feeds[k])
        rolls[k] = noise.draw_roll(commands.rolls_rad[k], rng)
        state.roll_to(rolls[k])
        for _ in range(commands.counts[k]):
            theta = noise.draw_pinch(wire_theta, rng)
            state.pinch(theta)
            bends[k] += theta
    return Execution(rolls, bends, feeds, state.in_material_frame())

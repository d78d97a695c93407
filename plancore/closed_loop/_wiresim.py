"""Simulated wires for the closed-loop benchmark: execution-error models and a wire.

Two models of what goes wrong in open-loop execution (Table I cannot tell them apart):

- ``fitted``: the model of :mod:`plancore.paper_validation` fitted to Table I: one
  bend-per-pinch draw per wire (the chord's 0.21 mm spread), independent per-pinch
  scatter, an independent error on every absolute nozzle roll, the stage's feed error;
- ``bias-backlash``: each wire bends by its own bias (the same wire-to-wire spread),
  small per-pinch scatter, and the nozzle drive has **backlash**: the wire lags the
  motor by half the wire's backlash against the direction of the last move, so the
  roll error jumps by the whole backlash at every reversal, plus a small random error.

A trim (a pinch at a light level the controller calibrated at ``ratio`` of a full one)
has a model of its own here, separate from what the controller assumes: it bends by
``trim_level_factor x ratio`` times the wire's bend per pinch (1 = as calibrated), with
a scatter of ``trim_scatter_share`` times a full pinch's (None, the default: ``ratio``,
scatter proportional to the bend, which is what the controller assumes) and an absolute
``trim_sigma_rad`` on top (in quadrature), cut at zero (a pinch does not unbend), after
a roll with an error of its own.

A :class:`SimWire` draws all its randomness up front (per wire, per pinch slot, per
roll, per trim) so that open and closed loop executed on the same draws are paired: the same
wire, the same pinch-by-pinch scatter, the same roll errors, whatever commands run.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from .._errors import InvalidValueError, check_finite_scalar
from ..process import WireProcessState
from ..types import CommandSequence


@dataclass(frozen=True)
class ExecutionModel:
    """Execution errors of one wire population (rad, mm).

    Attributes
    ----------
    name : str
    wire_theta_sigma_rad : wire-to-wire sd of the bend per pinch
    pinch_theta_sigma_rad : sd of each pinch around the wire's bend per pinch
    roll_sigma_rad : sd of the random error of each nozzle roll
    feed_sigma_mm : sd of each feed
    backlash_mean_rad, backlash_sd_rad : the wire's nozzle backlash (|N(mean, sd)|)
    trim_level_factor : a trim's true bend over its calibrated one (the controller's)
    trim_scatter_share : a trim's bend scatter as a share of a full pinch's
        (``pinch_theta_sigma_rad``); None = the trim's calibrated share of a full pinch
        (scatter proportional to the bend)
    trim_sigma_rad : absolute bend scatter of a trim, rad, added in quadrature
    """

    name: str
    wire_theta_sigma_rad: float = 0.0
    pinch_theta_sigma_rad: float = 0.0
    roll_sigma_rad: float = 0.0
    feed_sigma_mm: float = 0.0
    backlash_mean_rad: float = 0.0
    backlash_sd_rad: float = 0.0
    trim_level_factor: float = 1.0
    trim_scatter_share: float | None = None
    trim_sigma_rad: float = 0.0

    def __post_init__(self) -> None:
        for k in ("wire_theta_sigma_rad", "pinch_theta_sigma_rad", "roll_sigma_rad",
                  "feed_sigma_mm", "backlash_mean_rad", "backlash_sd_rad",
                  "trim_level_factor", "trim_sigma_rad"):
            check_finite_scalar(f"model.{k}", getattr(self, k), low=0)
        if self.trim_scatter_share is not None:
            check_finite_scalar("model.trim_scatter_share", self.trim_scatter_share, low=0)

    def trim_bend_sd_rad(self, ratio: float) -> float:
        """A trim's bend scatter, rad, for a level calibrated at ``ratio`` of a full pinch."""
        share = ratio if self.trim_scatter_share is None else self.trim_scatter_share
        return math.hypot(share * self.pinch_theta_sigma_rad, self.trim_sigma_rad)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d.update({k.replace("_rad", "_deg"): math.degrees(v) for k, v in asdict(self).items()
                  if k.endswith("_rad") and v is not None})
        return d


@dataclass(frozen=True)
class WireDraws:
    """Standard normals of one wire: bend, pinch slots, rolls, feeds, backlash, trims."""

    wire: float
    pinch: np.ndarray  # (n, slots)
    roll: np.ndarray  # (n,)
    feed: np.ndarray  # (n,)
    backlash: float
    trim_pinch: np.ndarray | None = None  # (n, trims)
    trim_roll: np.ndarray | None = None  # (n, trims)

    @classmethod
    def draw(cls, n: int, slots: int, rng: np.random.Generator, trims: int = 0) -> WireDraws:
        return cls(float(rng.standard_normal()), rng.standard_normal((n, slots)),
                   rng.standard_normal(n), rng.standard_normal(n), float(rng.standard_normal()),
                   rng.standard_normal((n, trims)), rng.standard_normal((n, trims)))


class SimWire:
    """One physical wire in the simulated bench, lab frame as in ``plancore.process``.

    Parameters
    ----------
    model : ExecutionModel
    mean_theta_rad : float, rad, population mean bend per pinch
    draws : WireDraws
    """

    def __init__(self, model: ExecutionModel, mean_theta_rad: float, draws: WireDraws) -> None:
        self.model = model
        self.theta_rad = mean_theta_rad + model.wire_theta_sigma_rad * draws.wire
        self.backlash_rad = abs(model.backlash_mean_rad + model.backlash_sd_rad * draws.backlash)
        self.draws = draws
        self.state = WireProcessState()
        self.segment = -1
        self.slot = 0
        self.trim_slot = 0
        self.commanded_roll = 0.0
        self.direction = 1.0  # the drive's last move direction (load: positive)
        self.pinches = 0
        self.full_pinches: list[tuple[int, float]] = []  # (segment index, bend rad)

    def feed(self, commanded_mm: float) -> None:
        """Expose the next segment (the first feed exposes segment 1)."""
        self.segment += 1
        self.slot = 0
        self.trim_slot = 0
        if self.segment >= self.draws.roll.size:
            raise InvalidValueError("sim wire: more segments than drawn")
        f = max(commanded_mm + self.model.feed_sigma_mm * self.draws.feed[self.segment], 0.0)
        self.state.feed(f)

    def roll_to(self, commanded_rad: float, z: float | None = None) -> None:
        """Roll the nozzle; ``z`` is the standard normal of its error (default: the
        segment's)."""
        if commanded_rad != self.commanded_roll:
            self.direction = math.copysign(1.0, commanded_rad - self.commanded_roll)
        self.commanded_roll = commanded_rad
        z = self.draws.roll[self.segment] if z is None else z
        actual = (commanded_rad - 0.5 * self.direction * self.backlash_rad
                  + self.model.roll_sigma_rad * z)
        self.state.roll_to(actual)

    def trim(self, commanded_roll_rad: float, ratio: float) -> None:
        """Roll to ``commanded_roll_rad`` and pinch once at the light level calibrated at
        ``ratio`` of a full pinch (its true bend and scatter: the model's trim model)."""
        t = self.trim_slot
        if self.draws.trim_pinch is None or t >= self.draws.trim_pinch.shape[1]:
            raise InvalidValueError("sim wire: more trims on a segment than drawn")
        self.roll_to(commanded_roll_rad, float(self.draws.trim_roll[self.segment, t]))
        m = self.model
        # a pinch cannot unbend the wire: a trim whose scatter is as large as its bend
        # (a share of a full pinch's) is cut at zero
        theta = max(m.trim_level_factor * ratio * self.theta_rad
                    + m.trim_bend_sd_rad(ratio) * self.draws.trim_pinch[self.segment, t], 0.0)
        self.trim_slot += 1
        self.pinches += 1
        self.state.pinch(theta)

    def pinch(self) -> None:
        if self.slot >= self.draws.pinch.shape[1]:
            raise InvalidValueError("sim wire: more pinches on a segment than drawn")
        theta = self.theta_rad + self.model.pinch_theta_sigma_rad * self.draws.pinch[
            self.segment, self.slot]
        self.slot += 1
        self.pinches += 1
        self.full_pinches.append((self.segment, theta))
        self.state.pinch(theta)

    def lab_points(self) -> np.ndarray:
        """(j+1, 3) float, mm: bend point first, tip last, lab frame."""
        return self.state.points.copy()

    def shape(self) -> np.ndarray:
        """(j+1, 3) float, mm: the wire in its material frame, base first."""
        return self.state.in_material_frame()


def execute_open_loop(wire: SimWire, commands: CommandSequence) -> np.ndarray:
    """Run a whole sequence on ``wire``: (n+1, 3) float, mm, material frame, base first."""
    for k in range(commands.n):
        wire.feed(commands.feeds_mm[k])
        wire.roll_to(commands.rolls_rad[k])
        for _ in range(commands.counts[k]):
            wire.pinch()
    return wire.shape()

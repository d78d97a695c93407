"""Execution noise of open-loop shaping, and a simulated execution of a command sequence.

The model has one draw per wire and independent draws per pinch and per segment:

- ``wire_theta_sigma_rad``: wire-to-wire spread of the bend per pinch (one draw per
  wire: material and fixture differences; the paper's 18.7 +/- 0.21 mm chord over three
  wires fixes it);
- ``pinch_theta_sigma_rad``: scatter of each single pinch;
- ``roll_sigma_rad``: error of each absolute nozzle roll;
- ``feed_sigma_mm``: error of each feed.

Used by the virtual robot (pinch by pinch, :func:`execute`), by the paper benchmark and
by the executed-result prediction of every plan (:mod:`plancore.robust`), whose default is
:data:`TABLE_I_NOISE`, the one place the fitted noise is written down. Many wires at once:
:func:`execute_batch`, from standard-normal draws made once (:class:`StandardDraws`) and
scaled by the sigmas afterwards (common random numbers: with the draws fixed, every
realised shape is a continuous function of the sigmas, which makes a least-squares fit
over Monte Carlo runs well posed, and several plans can be compared on the same wires).
The batch is the chain formula of :mod:`plancore.kinematics` evaluated for many wires;
``tests/plancore/test_paper_validation.py`` checks it against :func:`execute`.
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


@dataclass(frozen=True)
class StandardDraws:
    """Standard-normal draws for ``n_wires`` executions of an n-segment sequence.

    Attributes
    ----------
    wire : (N,) float, one per wire (its bend per pinch)
    pinch : (N, n, M) float, one per possible pinch, M = max count
    roll : (N, n) float, one per roll
    feed : (N, n) float, one per feed
    camera : (N, n, 3) float, one per measured joint and axis (measurement noise; the
        camera's projection of an isotropic 3D draw is an isotropic 2D draw)
    """

    wire: np.ndarray
    pinch: np.ndarray
    roll: np.ndarray
    feed: np.ndarray
    camera: np.ndarray

    @property
    def n_wires(self) -> int:
        return int(self.wire.shape[0])

    @classmethod
    def draw(cls, commands: CommandSequence, n_wires: int,
             rng: np.random.Generator) -> StandardDraws:
        n, m = commands.n, max(max(commands.counts), 1)
        return cls(rng.standard_normal(n_wires), rng.standard_normal((n_wires, n, m)),
                   rng.standard_normal((n_wires, n)), rng.standard_normal((n_wires, n)),
                   rng.standard_normal((n_wires, n, 3)))


def realise(commands: CommandSequence, true_theta_rad: float, noise: ExecutionNoise,
            draws: StandardDraws) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rolls, bends and feeds actually applied to each wire.

    Parameters
    ----------
    commands : the planned sequence (n segments)
    true_theta_rad : float, rad, the mean bend per pinch of the wire population
    noise : execution noise sigmas
    draws : standard normals for N wires

    Returns
    -------
    rolls (N, n) rad, bends (N, n) rad (sum of each segment's pinches), feeds (N, n) mm
    """
    counts = np.asarray(commands.counts)
    wire_theta = true_theta_rad + noise.wire_theta_sigma_rad * draws.wire  # (N,)
    applied = np.arange(draws.pinch.shape[2])[None, :] < counts[:, None]  # (n, M)
    pinch_sum = np.sum(draws.pinch * applied[None], axis=2)  # (N, n)
    bends = wire_theta[:, None] * counts[None, :] + noise.pinch_theta_sigma_rad * pinch_sum
    rolls = np.asarray(commands.rolls_rad)[None, :] + noise.roll_sigma_rad * draws.roll
    feeds = np.maximum(np.asarray(commands.feeds_mm)[None, :]
                       + noise.feed_sigma_mm * draws.feed, 0.0)
    return rolls, bends, feeds


def bend_matrices(phi: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """``Rz(phi) Rx(theta) Rz(-phi)`` for arrays: (...,) rad, (...,) rad -> (..., 3, 3)."""
    c, s = np.cos(phi), np.sin(phi)
    ct, st = np.cos(theta), np.sin(theta)
    v = 1 - ct
    out = np.empty(np.broadcast(c, ct).shape + (3, 3))
    out[..., 0, 0] = ct + v * c * c
    out[..., 0, 1] = v * c * s
    out[..., 0, 2] = st * s
    out[..., 1, 0] = v * c * s
    out[..., 1, 1] = ct + v * s * s
    out[..., 1, 2] = -st * c
    out[..., 2, 0] = -st * s
    out[..., 2, 1] = st * c
    out[..., 2, 2] = ct
    return out


def chain_points_batch(rolls: np.ndarray, bends: np.ndarray, feeds: np.ndarray) -> np.ndarray:
    """The chain formula for N wires at once.

    Parameters
    ----------
    rolls, bends : (N, n) float, rad, segment 1 first
    feeds : (N, n) float, mm

    Returns
    -------
    (N, n+1, 3) float, mm, base first (row 0 = origin, row n = tip), as
    :func:`plancore.kinematics.forward_points` gives for each wire.
    """
    mats = bend_matrices(rolls, bends)  # (N, n, 3, 3)
    n_wires, n = bends.shape
    points = np.zeros((n_wires, n + 1, 3))
    orientation = np.broadcast_to(np.eye(3), (n_wires, 3, 3))
    for row, k in enumerate(range(n - 1, -1, -1), start=1):  # segment n first
        orientation = orientation @ mats[:, k]
        points[:, row] = points[:, row - 1] + feeds[:, k, None] * orientation[:, :, 2]
    return points


def execute_batch(commands: CommandSequence, true_theta_rad: float, noise: ExecutionNoise,
                  draws: StandardDraws) -> np.ndarray:
    """Realised shapes of N wires: (N, n+1, 3) float, mm, base first."""
    return chain_points_batch(*realise(commands, true_theta_rad, noise, draws))

"""Many noisy executions of one command sequence at once, with common random numbers.

Physically the same model as :func:`plancore.execution.execute` (one bend-per-pinch draw
per wire, independent draws per pinch, roll and feed, feeds clipped at 0), but the
standard-normal draws are made once (:class:`StandardDraws`) and scaled by the noise
sigmas afterwards. With the draws fixed, every realised shape, and every error statistic
averaged over wires, is a continuous function of the sigmas: that is what makes a least
squares fit over Monte Carlo runs well posed (common random numbers).

The shapes come from the chain formula of ``plancore.kinematics`` evaluated for a batch
of wires; ``tests/plancore/test_paper_validation.py`` checks it against ``execute``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..execution import ExecutionNoise
from ..types import CommandSequence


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

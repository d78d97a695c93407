"""The next trim: its roll, chosen by the expected error of the finished tip.

A trim is one pinch at the light level after a roll of its own (see
:mod:`._controller`). The candidates are ``m`` trims at one roll, m = 1 .. the trims
left (trims at one roll add up to a single bend of m trims), for rolls on the nozzle's
grid within a window around the segment's bend direction: a look-ahead, so that a
segment approached from below sees the bend its trims will complete, not one trim's
worth. The robot applies one trim; the next frame decides again.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ._chain import compose
from ._replan import ReplanResult, pinch_batch

_FD_STEP = 1e-6
_ROLL_SPACING_DEG = 7.5


def trim_rolls(reference_rad: float, window_rad: float, roll_step_rad: float) -> np.ndarray:
    """Candidate trim rolls: within ``window_rad`` of ``reference_rad``, on the grid, rad."""
    half = max(int(round(math.degrees(window_rad) / _ROLL_SPACING_DEG)), 1)
    rolls = reference_rad + np.linspace(-window_rad, window_rad, 2 * half + 1)
    if roll_step_rad > 0:  # on the nozzle's grid, still inside the window
        rolls = np.round(rolls / roll_step_rad) * roll_step_rad
        off = np.remainder(rolls - reference_rad + math.pi, 2 * math.pi) - math.pi
        rolls = rolls[np.abs(off) <= window_rad + 1e-12]
    return rolls


@dataclass(frozen=True)
class TrimChoice:
    """The best trims found: ``count`` trims at ``roll_rad``, then ``plans[plan]``.

    Attributes
    ----------
    roll_rad : float, rad
    count : int, trims at that roll the look-ahead expects (the robot applies one)
    plan : int, index of the plan the remaining segments keep
    expected_mm2 : float, mm^2, the expected squared error (deterministic + variances)
    trim_variance_mm2 : float, mm^2, the trims' own part of it
    bend_variance_mm2 : float, mm^2, the part of that from the trims' bend scatter
    """

    roll_rad: float
    count: int
    plan: int
    expected_mm2: float
    trim_variance_mm2: float
    bend_variance_mm2: float = 0.0


def best_trim(target_mm: np.ndarray, distal_mm: np.ndarray, feeds_mm: np.ndarray,
              plans: Sequence[ReplanResult], *, theta_rad: float, trim_theta_rad: float,
              trim_sigma_rad: float, roll_sigma_rad: float, trims_left: int,
              rolls_rad: np.ndarray) -> tuple[float, float]:
    """The best next trim roll and its expected squared error (:func:`best_trim_choice`)."""
    c = best_trim_choice(target_mm, distal_mm, feeds_mm, plans, theta_rad=theta_rad,
                         trim_theta_rad=trim_theta_rad, trim_sigma_rad=trim_sigma_rad,
                         roll_sigma_rad=roll_sigma_rad, trims_left=trims_left,
                         rolls_rad=rolls_rad)
    return c.roll_rad, c.expected_mm2


def best_trim_choice(target_mm: np.ndarray, distal_mm: np.ndarray, feeds_mm: np.ndarray,
                     plans: Sequence[ReplanResult], *, theta_rad: float,
                     trim_theta_rad: float, trim_sigma_rad: float, roll_sigma_rad: float,
                     trims_left: int, rolls_rad: np.ndarray) -> TrimChoice:
    """The best next trims and the expected squared error they lead to.

    Parameters
    ----------
    target_mm : (n+1, 3) float, mm, target joints, base first
    distal_mm : (j+1, 3) float, mm, the bent part (row 0 the bend point)
    feeds_mm : (n-j,) float, mm, lengths of the segments still to bend
    plans : the plans those segments may keep (each scored as it is, not re-optimised
        for the trims: a conservative estimate of what the trims gain)
    theta_rad : float, rad, this wire's bend per full pinch
    trim_theta_rad, trim_sigma_rad : float, rad, one trim's bend and its scatter
    roll_sigma_rad : float, rad, scatter of each roll (a trim's own roll included)
    trims_left : int, >= 1
    rolls_rad : (R,) float, rad, candidate rolls (:func:`trim_rolls`)

    Returns
    -------
    TrimChoice: the roll of the next trim, and the expected sum over the joints of the
    squared error after the best number of trims at that roll: the error, each trim's
    variance (bend and roll scatter, independent from trim to trim) and the plan's
    future variance
    """
    m = np.arange(1, int(trims_left) + 1)
    grid_r = np.repeat(np.asarray(rolls_rad, dtype=float), m.size)
    grid_m = np.tile(m, len(rolls_rad)).astype(float)
    h = _FD_STEP
    cand = pinch_batch(distal_mm, grid_r, grid_m * trim_theta_rad)
    d_theta = pinch_batch(distal_mm, grid_r, grid_m * trim_theta_rad + h)
    d_roll = pinch_batch(distal_mm, grid_r + h, grid_m * trim_theta_rad)
    b = grid_r.size
    target = np.asarray(target_mm, dtype=float)[None, 1:]
    best = TrimChoice(float(grid_r[0]) if b else 0.0, 1, 0, math.inf, 0.0, 0.0)
    for k, plan in enumerate(plans):
        pr = np.repeat(plan.rolls_rad[None], b, axis=0)
        pb = np.repeat((plan.counts * theta_rad)[None], b, axis=0)
        p0 = compose(pr, pb, feeds_mm, cand)[:, 1:]
        pt = compose(pr, pb, feeds_mm, d_theta)[:, 1:]
        pp = compose(pr, pb, feeds_mm, d_roll)[:, 1:]
        err = np.sum((p0 - target) ** 2, axis=(1, 2))
        # m independent trims: m times one trim's bend variance; along the roll one
        # trim's derivative is 1/m of the m-trim bend's, so m (1/m)^2 = 1/m
        var_bend = grid_m * trim_sigma_rad ** 2 * np.sum(((pt - p0) / h) ** 2, axis=(1, 2))
        var = var_bend + roll_sigma_rad ** 2 / grid_m * np.sum(((pp - p0) / h) ** 2,
                                                                axis=(1, 2))
        total = err + var + (plan.expected_mm2 - plan.cost_mm2)
        i = int(np.argmin(total))
        if total[i] < best.expected_mm2:
            best = TrimChoice(float(grid_r[i]), int(grid_m[i]), k, float(total[i]),
                              float(var[i]), float(var_bend[i]))
    return best

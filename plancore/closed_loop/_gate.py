"""The no-harm gate: act only where the measured deficit is more than the noise explains.

After every frame the loop may go on as planned (the *baseline*: finish the segment
and keep the plan in force; on a segment approached from below, the full pinch the plan
had there first) or act: re-plan the remaining segments, add a corrective pinch, trim.
Each :class:`Option` is scored by its expected squared joint error at the fitted bent
part and the wire's estimate. Those are estimates: with the camera's noise alone an
exactly executed wire shows deficits, and the option that looks best at the estimate
fits that noise (the optimiser's curse): a loop that always takes it makes an exact wire
worse than the open loop.

So an option other than the baseline is taken only when its estimated gain over the
baseline exceeds ``z`` standard deviations of that gain, where the standard deviation is
what the fit's uncertainty (camera noise, the roll prior: the shape fit's covariance of
all bends and rolls) and the posterior of the wire's bend per pinch give it (sigma
points along the covariance's principal axes, first order), and the posterior of the
wire's pinch spread gives its variance terms (a gain in expected scatter is uncertain
as far as the spread is: a camera cannot tell a spread below its resolution from none).
``z = 1`` (the default) takes an option when it is better with about 84 % posterior
probability (one-sided).
The floor in the deficit this implies: a deficit whose correction gains ``g`` is acted
on when ``g > z sd(g)``; for a gain quadratic in a deviation ``d`` seen with noise ``s``
in that direction, ``g ~ d^2`` and ``sd(g) ~ 2 d s``: a deviation is corrected when it
exceeds about ``2 z s``, twice the standard deviation of its estimate.

A re-plan or a corrective pinch (``deficit_only``) is judged on the *deterministic*
part of its gain instead, the part the frames measure: it must exceed ``z`` standard
deviations of that part (camera noise and the estimate of the wire's bend per pinch),
and the whole expected gain, future scatter included, must be positive. Otherwise
the loop would change a plan only to trade the future noise it assumes (its roll
scatter, 5 deg by default, a prior it cannot learn from a few frames) against a
measured error, and on a wire that has no roll error that makes the tip worse. Trims
are exempt: their point is less scatter than the full pinch they replace, with the
wire's spread from the posterior.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..paper_validation._batch import bend_matrices
from ._chain import compose
from ._replan import ReplanResult
from ._shapefit import distal_from_params


@dataclass(frozen=True)
class Option:
    """One way to go on: pinches at the bend point (``pre``), then ``plan``.

    Attributes
    ----------
    name : ``"finish"`` (the plan in force), ``"replan"``, ``"pinch"`` or ``"trim"``
    pre : ((roll rad or None, bend as a multiple of the wire's bend per pinch), ...),
        applied in order at the bend point before the remaining segments; a roll of None
        is the active segment's own (fitted) roll: a corrective pinch
    plan : ReplanResult, the remaining segments (scored at the fitted bent part)
    expected_mm2 : float, mm^2, expected squared joint error of the finished tip
    deterministic_mm2 : float, mm^2, its part without the future noise (at the estimate)
    deficit_only : the option is taken only for what the frames show: its gain in the
        deterministic part must pass the gate too (a re-plan or a corrective pinch; not
        a trim, whose point is less scatter than the full pinch it replaces)
    spread_coef_mm2 : float, mm^2 per rad^2, the part of ``expected_mm2`` proportional to
        the square of the wire's pinch spread sigma_p (its pinches' and trims' scatter)
    """

    name: str
    pre: tuple[tuple[float | None, float], ...]
    plan: ReplanResult
    expected_mm2: float
    deterministic_mm2: float
    deficit_only: bool = False
    spread_coef_mm2: float = 0.0


@dataclass(frozen=True)
class GateResult:
    """What the gate decided.

    Attributes
    ----------
    chosen : Option
    best : Option, the option with the lowest expected error
    gain_mm2 : float, mm^2, its expected gain over the baseline (0 if it is the baseline)
    gain_sd_mm2 : float, mm^2, the standard deviation of that gain
    held : bool, the best option was not taken: its gain is within the noise (the
        chosen one is the baseline or the best of those whose gain is not)
    """

    chosen: Option
    best: Option
    gain_mm2: float
    gain_sd_mm2: float
    held: bool


def deterministic_costs(option: Option, target_mm: np.ndarray, feeds_mm: np.ndarray,
                        distals_mm: np.ndarray, thetas_rad: np.ndarray,
                        active_rolls_rad: np.ndarray) -> np.ndarray:
    """Sum of squared joint errors of ``option`` for K bent parts and bends per pinch.

    Parameters
    ----------
    distals_mm : (K, j+1, 3) float, mm, bent parts (row 0 the bend point)
    thetas_rad : (K,) float, rad, the wire's bend per pinch for each
    active_rolls_rad : (K,) float, rad, the active segment's roll for each

    Returns
    -------
    (K,) float, mm^2
    """
    d = np.asarray(distals_mm, dtype=float)
    th = np.asarray(thetas_rad, dtype=float)
    k = th.size
    for roll, mult in option.pre:
        r = (np.asarray(active_rolls_rad, dtype=float) if roll is None
             else np.full(k, float(roll)))
        b = bend_matrices(r, mult * th)
        d = np.einsum("kij,kpj->kpi", b, d)
    plan = option.plan
    rolls = np.repeat(np.asarray(plan.rolls_rad, dtype=float)[None], k, axis=0)
    bends = np.asarray(plan.counts, dtype=float)[None] * th[:, None]
    pts = compose(rolls, bends, feeds_mm, d)
    return np.sum((pts[:, 1:] - np.asarray(target_mm, dtype=float)[None, 1:]) ** 2,
                  axis=(1, 2))


def sigma_points(params: np.ndarray, cov: np.ndarray, group_units: np.ndarray,
                 feeds_mm: np.ndarray, joint_units: np.ndarray, theta_rad: float,
                 theta_sd_rad: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Bent parts and bends per pinch one sd either side along each principal axis.

    Returns (2P, j+1, 3) bent parts, (2P,) bends per pinch and the (2P, G+u) parameters,
    pairs ``+i, -i`` in consecutive rows: the fit's parameters (covariance ``cov``) along
    its eigenvectors, then the bend per pinch by ``theta_sd_rad`` with the fitted bent part.
    """
    x = np.asarray(params, dtype=float)
    lam, vec = np.linalg.eigh(0.5 * (cov + cov.T))
    keep = lam > 1e-14 * max(float(lam.max(initial=0.0)), 1e-300)
    steps = (vec[:, keep] * np.sqrt(lam[keep])).T  # (P, G+u)
    xs = np.empty((2 * steps.shape[0] + 2, x.size))
    xs[0:-2:2] = x + steps
    xs[1:-2:2] = x - steps
    xs[-2:] = x
    distals = distal_from_params(xs, group_units, feeds_mm, joint_units)
    thetas = np.full(xs.shape[0], float(theta_rad))
    thetas[-2] += theta_sd_rad
    thetas[-1] -= theta_sd_rad
    return distals, thetas, xs


def gate(options: list[Option], baseline: Option, *, z: float, target_mm: np.ndarray,
         feeds_mm: np.ndarray, distals_mm: np.ndarray, thetas_rad: np.ndarray,
         active_rolls_rad: np.ndarray, spread2_sd_rad2: float = 0.0) -> GateResult:
    """The option to take (see module docstring).

    Parameters
    ----------
    options : the options, the baseline among them
    baseline : the option that goes on as planned
    z : float, standard deviations the gain must exceed (0: take the best)
    target_mm : (n+1, 3) float, mm; feeds_mm : (r,) float, mm, the segments still to bend
    distals_mm, thetas_rad, active_rolls_rad : sigma points (:func:`sigma_points`), pairs
        in consecutive rows
    spread2_sd_rad2 : float, rad^2, posterior sd of sigma_p^2: what the options' variance
        terms are uncertain by (a camera cannot tell a small spread from none)
    """
    best = min(options, key=lambda o: o.expected_mm2)
    if best is baseline:
        return GateResult(baseline, best, 0.0, 0.0, False)
    if z <= 0:
        return GateResult(best, best, baseline.expected_mm2 - best.expected_mm2, 0.0, False)
    # the variance terms are held at the estimate; the deterministic part moves
    args = (target_mm, feeds_mm, distals_mm, thetas_rad, active_rolls_rad)
    base_costs = deterministic_costs(baseline, *args)
    chosen, gain_best, sd_best = baseline, 0.0, 0.0
    for o in sorted(options, key=lambda o: o.expected_mm2):
        if o is baseline:
            break
        diff = base_costs - deterministic_costs(o, *args)
        spread = (baseline.spread_coef_mm2 - o.spread_coef_mm2) * spread2_sd_rad2
        sd_measured = float(math.sqrt(np.sum((0.5 * (diff[0::2] - diff[1::2])) ** 2)))
        sd = math.hypot(sd_measured, spread)
        gain = baseline.expected_mm2 - o.expected_mm2
        if o is best:
            gain_best, sd_best = gain, sd
        measured = baseline.deterministic_mm2 - o.deterministic_mm2
        # deficit_only: for what the frames show, at no expected cost in scatter
        take = (measured > z * sd_measured and gain > 0) if o.deficit_only else gain > z * sd
        if take:
            chosen = o
            break
    return GateResult(chosen, best, gain_best, sd_best, chosen is not best)

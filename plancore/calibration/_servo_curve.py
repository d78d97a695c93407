"""Monotone bend-per-pinch curve over several servo settings beta (cvxpy least squares).

Trials at several Carriage servo settings beta_j each give a bend per pinch (from their
chord). A firmer pinch never bends less, so theta(beta) is fitted as a non-decreasing
piecewise-linear curve through knots at the distinct beta levels, by constrained least
squares. The planner uses one level; :meth:`ServoCurve.calibration_at` turns the curve
into the plain :class:`~plancore.types.Calibration` value it needs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._errors import InvalidValueError, check_finite_scalar
from ..types import Calibration


@dataclass(frozen=True)
class ServoCurve:
    """A fitted monotone theta(beta).

    Attributes
    ----------
    beta_levels_deg : (j,) float, servo degrees, increasing
    theta_rad : (j,) float, rad, fitted bend per pinch at each level (non-decreasing)
    residuals_rad : (t,) float, rad, trial minus fit, in input order
    rms_residual_rad : float, rad
    unconstrained_theta_rad : (j,) float, rad, the per-level means (plain least squares)
    """

    beta_levels_deg: np.ndarray
    theta_rad: np.ndarray
    residuals_rad: np.ndarray
    rms_residual_rad: float
    unconstrained_theta_rad: np.ndarray

    def theta_at(self, beta_deg: float) -> float:
        """Bend per pinch at ``beta_deg`` (rad), linear between knots, inside their range."""
        b = check_finite_scalar("beta_deg", beta_deg, low=float(self.beta_levels_deg[0]),
                                high=float(self.beta_levels_deg[-1]))
        return float(np.interp(b, self.beta_levels_deg, self.theta_rad))

    def calibration_at(self, beta_deg: float) -> Calibration:
        """The planner's plain calibration value at one servo setting."""
        theta = self.theta_at(beta_deg)
        return Calibration(theta_per_pinch_rad=theta, theta_std_rad=self.rms_residual_rad,
                           method="servo-curve", beta_deg=float(beta_deg),
                           details={"levels_deg": self.beta_levels_deg.tolist(),
                                    "theta_deg": np.degrees(self.theta_rad).tolist()})

    def to_dict(self) -> dict[str, Any]:
        return {
            "beta_levels_deg": self.beta_levels_deg.tolist(),
            "theta_deg": np.degrees(self.theta_rad).tolist(),
            "unconstrained_theta_deg": np.degrees(self.unconstrained_theta_rad).tolist(),
            "residuals_deg": np.degrees(self.residuals_rad).tolist(),
            "rms_residual_deg": math.degrees(self.rms_residual_rad),
        }


def fit_servo_curve(beta_deg: Any, theta_rad: Any) -> ServoCurve:
    """Fit a non-decreasing theta(beta) to trials.

    Parameters
    ----------
    beta_deg : (t,) float, servo degrees of each trial (at least 2 distinct levels)
    theta_rad : (t,) float, rad, bend per pinch measured in each trial

    Returns
    -------
    ServoCurve
    """
    beta = np.asarray(beta_deg, dtype=float).reshape(-1)
    theta = np.asarray(theta_rad, dtype=float).reshape(-1)
    if beta.shape != theta.shape:
        raise InvalidValueError(f"beta_deg and theta_rad: expected equal lengths, got "
                                f"{beta.size} and {theta.size}")
    if not (np.all(np.isfinite(beta)) and np.all(np.isfinite(theta))):
        raise InvalidValueError("beta_deg, theta_rad: every value must be finite")
    if beta.size and not (beta.min() >= 0.0 and beta.max() <= 360.0):
        bad = float(beta[(beta < 0.0) | (beta > 360.0)][0])
        raise InvalidValueError(f"beta_deg = {bad!r} is invalid; allowed: servo settings in "
                                "[0, 360] degrees (as calibration.beta_deg)")
    levels, which = np.unique(beta, return_inverse=True)
    if levels.size < 2:
        raise InvalidValueError(f"beta_deg: need trials at >= 2 distinct levels, got "
                                f"{levels.size}")
    import cvxpy as cp  # noqa: PLC0415 - cvxpy on first use, not at import

    f = cp.Variable(levels.size)
    objective = cp.Minimize(cp.sum_squares(f[which] - theta))
    problem = cp.Problem(objective, [cp.diff(f) >= 0, f >= 0])
    problem.solve()
    if problem.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or f.value is None:
        raise InvalidValueError(f"servo curve fit failed (solver status {problem.status})")
    fitted = np.maximum.accumulate(np.asarray(f.value, dtype=float))  # clean solver noise
    residuals = theta - fitted[which]
    means = np.array([theta[which == j].mean() for j in range(levels.size)])
    return ServoCurve(levels, fitted, residuals, float(np.sqrt(np.mean(residuals**2))), means)

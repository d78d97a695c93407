"""Bayesian estimate of this wire's bend per pinch and its pinch-to-pinch spread.

Model (one wire): every pinch on it bends by ``theta_w + sigma_p z`` (z standard
normal, independent), so a group of c pinches applied at once on one segment bends by
``g ~ N(c theta_w, c sigma_p^2)``. The camera gives estimates ``g_hat`` of the groups'
bends with covariance ``C`` (from the shape fit). Hence, given sigma_p,

    g_hat ~ N(c theta_w, S),   S = sigma_p^2 diag(c) + C,

and with the profile's calibration as the prior ``theta_w ~ N(mu0, s0^2)`` the
posterior of theta_w is Gaussian in closed form (conjugate linear-Gaussian update):

    precision = 1/s0^2 + c' S^-1 c,   mean = (mu0/s0^2 + c' S^-1 g_hat) / precision.

sigma_p is unknown too: it is carried on a grid (log-spaced, with a log-normal prior),
each grid point weighted by its marginal likelihood ``N(g_hat; c mu0, S + s0^2 c c')``;
the posterior of theta_w is the resulting Gaussian mixture (Rao-Blackwellised grid).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._errors import InvalidValueError, check_finite_scalar


@dataclass(frozen=True)
class SpreadPrior:
    """Log-normal prior of the pinch-to-pinch spread sigma_p, on a log-spaced grid.

    Attributes
    ----------
    median_rad : float, rad, prior median
    log_sd : float, prior standard deviation of ln sigma_p
    low_rad, high_rad : float, rad, grid ends
    points : int, grid size
    """

    median_rad: float = math.radians(1.0)
    log_sd: float = 1.0
    low_rad: float = math.radians(0.02)
    high_rad: float = math.radians(8.0)
    points: int = 64

    def __post_init__(self) -> None:
        check_finite_scalar("spread prior median_rad", self.median_rad, low=0, low_open=True)
        check_finite_scalar("spread prior log_sd", self.log_sd, low=0, low_open=True)
        if not 0 < self.low_rad < self.high_rad:
            raise InvalidValueError("spread prior: need 0 < low_rad < high_rad")
        if self.points < 1:
            raise InvalidValueError("spread prior: points must be >= 1")

    def grid(self) -> tuple[np.ndarray, np.ndarray]:
        """Grid (K,) rad and normalised prior weights (K,)."""
        s = np.geomspace(self.low_rad, self.high_rad, self.points)
        logw = -0.5 * ((np.log(s) - math.log(self.median_rad)) / self.log_sd) ** 2
        w = np.exp(logw - logw.max())
        return s, w / w.sum()


@dataclass(frozen=True)
class WirePosterior:
    """Posterior of this wire's bend per pinch (theta_w) and spread (sigma_p).

    Attributes
    ----------
    theta_mean_rad, theta_sd_rad : float, rad, mean and sd of theta_w (mixture)
    sigma_mean_rad : float, rad, posterior mean of sigma_p
    sigma_q05_rad, sigma_q95_rad : float, rad, 5 % and 95 % posterior quantiles of sigma_p
    n_groups, n_pinches : int, evidence used
    grid_rad, weights : (K,) float, sigma_p grid and its posterior weights
    cond_mean_rad, cond_sd_rad : (K,) float, rad, theta_w | sigma_p on the grid
    """

    theta_mean_rad: float
    theta_sd_rad: float
    sigma_mean_rad: float
    sigma_q05_rad: float
    sigma_q95_rad: float
    n_groups: int
    n_pinches: int
    grid_rad: np.ndarray = field(repr=False)
    weights: np.ndarray = field(repr=False)
    cond_mean_rad: np.ndarray = field(repr=False)
    cond_sd_rad: np.ndarray = field(repr=False)

    def to_dict(self) -> dict[str, Any]:
        return {"theta_mean_deg": math.degrees(self.theta_mean_rad),
                "theta_sd_deg": math.degrees(self.theta_sd_rad),
                "sigma_p_mean_deg": math.degrees(self.sigma_mean_rad),
                "sigma_p_90ci_deg": [math.degrees(self.sigma_q05_rad),
                                     math.degrees(self.sigma_q95_rad)],
                "groups": self.n_groups, "pinches": self.n_pinches}


def _quantile(grid: np.ndarray, w: np.ndarray, q: float) -> float:
    cdf = np.cumsum(w)
    return float(grid[min(int(np.searchsorted(cdf, q)), grid.size - 1)])


def theta_posterior(g_hat: np.ndarray, cov: np.ndarray, counts: np.ndarray, *,
                    prior_mean_rad: float, prior_sd_rad: float,
                    spread: SpreadPrior | None = None,
                    sigma_grid_rad: np.ndarray | None = None,
                    sigma_prior_weights: np.ndarray | None = None) -> WirePosterior:
    """Posterior of theta_w and sigma_p from the measured bends of pinch groups.

    Parameters
    ----------
    g_hat : (G,) float, rad, estimated bend of each pinch group
    cov : (G, G) float, rad^2, covariance of ``g_hat`` (measurement only)
    counts : (G,) int, pinches in each group (>= 1)
    prior_mean_rad, prior_sd_rad : float, rad, the calibration's theta* and its sd
    spread : SpreadPrior, optional, the grid prior of sigma_p (default SpreadPrior())
    sigma_grid_rad, sigma_prior_weights : (K,) float, optional, an explicit grid and
        prior instead of ``spread`` (a single point = sigma_p known)

    Returns
    -------
    WirePosterior
    """
    mu0 = check_finite_scalar("prior_mean_rad", prior_mean_rad)
    s0 = check_finite_scalar("prior_sd_rad", prior_sd_rad, low=0, low_open=True)
    if sigma_grid_rad is None:
        grid, prior_w = (spread or SpreadPrior()).grid()
    else:
        grid = np.atleast_1d(np.asarray(sigma_grid_rad, dtype=float))
        prior_w = (np.full(grid.size, 1.0 / grid.size) if sigma_prior_weights is None
                   else np.asarray(sigma_prior_weights, dtype=float))
        prior_w = prior_w / prior_w.sum()
    g = np.atleast_1d(np.asarray(g_hat, dtype=float))
    c = np.atleast_1d(np.asarray(counts, dtype=float))
    n_g = g.size
    if n_g == 0:
        mean_s = float(np.sum(prior_w * grid))
        return WirePosterior(mu0, s0, mean_s, _quantile(grid, prior_w, 0.05),
                             _quantile(grid, prior_w, 0.95), 0, 0, grid, prior_w,
                             np.full(grid.size, mu0), np.full(grid.size, s0))
    cmat = np.asarray(cov, dtype=float).reshape(n_g, n_g)
    if c.shape != (n_g,) or np.any(c < 1):
        raise InvalidValueError("counts: one count >= 1 per pinch group")
    cond_mean = np.empty(grid.size)
    cond_sd = np.empty(grid.size)
    loglik = np.empty(grid.size)
    for i, sig in enumerate(grid):
        s_mat = sig * sig * np.diag(c) + cmat
        s_inv = np.linalg.inv(s_mat)
        prec = 1.0 / (s0 * s0) + c @ s_inv @ c
        cond_mean[i] = (mu0 / (s0 * s0) + c @ s_inv @ g) / prec
        cond_sd[i] = math.sqrt(1.0 / prec)
        marg = s_mat + s0 * s0 * np.outer(c, c)
        resid = g - c * mu0
        sign, logdet = np.linalg.slogdet(marg)
        loglik[i] = -0.5 * (logdet + resid @ np.linalg.solve(marg, resid))
    logw = np.log(prior_w) + loglik
    w = np.exp(logw - logw.max())
    w /= w.sum()
    mean = float(np.sum(w * cond_mean))
    var = float(np.sum(w * (cond_sd**2 + cond_mean**2)) - mean * mean)
    return WirePosterior(mean, math.sqrt(max(var, 0.0)), float(np.sum(w * grid)),
                         _quantile(grid, w, 0.05), _quantile(grid, w, 0.95), n_g,
                         int(c.sum()), grid, w, cond_mean, cond_sd)

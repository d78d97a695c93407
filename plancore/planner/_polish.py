"""Roll polishing with the counts fixed: batched Levenberg-Marquardt from several starts.

With the counts fixed, the rolls are a continuous lever: small out-of-plane deviations
tune the effective bend. The problem is a small nonlinear least-squares problem in the n
rolls, nonconvex (a planar configuration is a stationary point of a planar target by
symmetry), so it is solved from several starts at once. Every instance of a batch runs
the same damped Gauss-Newton iteration on its own damping factor; converged instances
drop out of the batch.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ._kernels import Kernels

ResJac = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]


@dataclass(frozen=True)
class PolishOutcome:
    """Result of a batched polish.

    Attributes
    ----------
    x : (K, nv) float
        Final variables (rolls, rad).
    cost : (K,) float, mm^2
        Mean squared point deviation at ``x``.
    iterations : int
        Batch iterations run (the slowest instance's count).
    """

    x: np.ndarray
    cost: np.ndarray
    iterations: int


def levenberg_marquardt(resjac: Callable[[np.ndarray, np.ndarray], tuple[np.ndarray,
                                                                          np.ndarray]],
                        x0: np.ndarray, *, max_iter: int = 40, rtol: float = 1e-9,
                        atol: float = 1e-26, xtol: float = 1e-10) -> PolishOutcome:
    """Minimise ``|r(x)|^2`` for a batch of independent problems.

    Parameters
    ----------
    resjac : callable
        ``resjac(x, idx) -> (r (k, nr), J (k, nr, nv))`` for the rows ``idx`` of the batch.
    x0 : (K, nv) float
    max_iter : int
    rtol, atol, xtol : float
        An instance stops when an accepted step lowers its cost by less than
        ``rtol * cost + atol``, when a step is shorter than ``xtol`` in every variable,
        or when its damping grows past 1e12.

    Returns
    -------
    PolishOutcome
    """
    x = np.array(x0, dtype=float)
    k, nv = x.shape
    all_idx = np.arange(k)
    r, jac = resjac(x, all_idx)
    cost = np.einsum("ki,ki->k", r, r)
    lam = np.full(k, 1e-3)
    active = np.ones(k, dtype=bool)
    eye = np.eye(nv)
    it = 0
    for it in range(1, max_iter + 1):  # noqa: B007 - the count is returned
        idx = np.flatnonzero(active)
        if idx.size == 0:
            it -= 1
            break
        ja, ra = jac[idx], r[idx]
        a = np.einsum("kri,krj->kij", ja, ja)
        g = np.einsum("kri,kr->ki", ja, ra)
        diag = np.einsum("kii->ki", a)
        # Marquardt scaling, with a floor so that columns of unbent segments stay regular
        scale = np.maximum(diag, 1e-12 * (1.0 + diag.max(axis=1, keepdims=True)))
        lhs = a + (lam[idx, None] * scale)[:, :, None] * eye
        step = -np.linalg.solve(lhs, g[:, :, None])[:, :, 0]
        x_new = x[idx] + step
        r_new, j_new = resjac(x_new, idx)
        c_new = np.einsum("ki,ki->k", r_new, r_new)
        better = c_new < cost[idx]
        acc = idx[better]
        decrease = cost[acc] - c_new[better]
        x[acc], r[acc], jac[acc] = x_new[better], r_new[better], j_new[better]
        cost_old = cost[acc]
        cost[acc] = c_new[better]
        lam[acc] = np.maximum(lam[acc] * 0.2, 1e-12)
        rej = idx[~better]
        lam[rej] *= 8.0
        size = np.max(np.abs(step), axis=1)
        done_acc = (decrease <= rtol * cost_old + atol) | (size[better] < xtol)
        active[acc[done_acc]] = False
        # a rejected step that is already tiny: converged to round-off
        active[rej[(lam[rej] > 1e12) | (size[~better] < xtol)]] = False
    return PolishOutcome(x, cost, it)


def polish_rolls(kernels: Kernels, counts: np.ndarray, rolls0: np.ndarray, theta: float,
                 feeds: np.ndarray, target: np.ndarray, *, max_iter: int = 40,
                 rtol: float = 1e-9, lumen: Any = None) -> PolishOutcome:
    """Polish rolls of a batch of (counts, starting rolls), targets shared.

    Parameters
    ----------
    kernels : Kernels
    counts : (K, n) float or int, pinches (fixed)
    rolls0 : (K, n) float, rad, starting rolls
    theta : float, rad per pinch
    feeds : (n,) float, mm
    target : (n+1, 3) float, mm
    lumen : LumenPenalty, optional
        The lumen constraint's penalty residuals, minimised with the point residuals.

    Returns
    -------
    PolishOutcome with ``x`` the polished rolls (K, n), rad; ``cost`` includes the
    penalty.
    """
    m = np.asarray(counts, dtype=float)

    def resjac(x: np.ndarray, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return kernels.residual_jacobian(x, m[idx], theta, feeds, target, lumen)

    return levenberg_marquardt(resjac, rolls0, max_iter=max_iter, rtol=rtol)


def polish_global_roll(kernels: Kernels, counts: np.ndarray, rolls: np.ndarray,
                       gamma0: np.ndarray, theta: float, feeds: np.ndarray,
                       target: np.ndarray, *, max_iter: int = 30,
                       lumen: Any = None) -> PolishOutcome:
    """Optimise one common roll offset ``gamma`` per instance, rolls fixed.

    ``forward(rolls + gamma)`` is the shape ``forward(rolls)`` turned by gamma about the
    shaft, so this finds the best rotation of the plan about the shaft onto the target.

    Parameters
    ----------
    counts, rolls : (K, n)
    gamma0 : (K,) float, rad

    Returns
    -------
    PolishOutcome with ``x`` of shape (K, 1), rad.
    """
    m = np.asarray(counts, dtype=float)
    base = np.asarray(rolls, dtype=float)

    def resjac(x: np.ndarray, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r, jac = kernels.residual_jacobian(base[idx] + x, m[idx], theta, feeds, target,
                                           lumen)
        return r, jac.sum(axis=2, keepdims=True)

    return levenberg_marquardt(resjac, np.asarray(gamma0, dtype=float).reshape(-1, 1),
                               max_iter=max_iter)

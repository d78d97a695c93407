"""Static equilibrium of the rod: Newton's method on the exact Hessian.

A modified Cholesky (the Hessian shifted by a multiple of the identity until it factors)
where the Hessian is not positive definite, a cap on the largest angle change per
iteration, and an Armijo backtracking line search on the energy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg.lapack import dpotrf, dpotrs

from ._rod import assemble, energy

MAX_ANGLE_STEP_RAD = 0.35


@dataclass(frozen=True)
class NewtonSettings:
    """Stopping rule: residual torque below ``tol_n_mm`` (N mm per rad) after at least one
    Newton step (a tiny load is not "converged" before it has been applied), or
    ``max_iter``."""

    tol_n_mm: float = 1e-3
    max_iter: int = 60


@dataclass
class Equilibrium:
    """One solve: q (3J,), its energy, gradient norm, iterations, converged, and per sample
    point: positions (P, 3) mm, clearance (P,) mm, contact force (P,) N, normals (P, 3)."""

    q: np.ndarray
    energy: float
    residual: float
    iterations: int
    converged: bool
    points: np.ndarray
    clearance: np.ndarray
    force: np.ndarray
    normal: np.ndarray


def solve_equilibrium(q0: np.ndarray, args: tuple, settings: NewtonSettings) -> Equilibrium:
    """Minimise the rod's energy from ``q0``; ``args`` are :func:`navigation._rod.assemble`'s
    arguments after ``q``."""
    q = np.array(q0, dtype=float)
    it = 0
    shift = [0.0]  # the last shift that factored: where the next try starts
    while True:
        E, g, H, pts, clear, force, normal = assemble(q, *args)
        res = float(np.max(np.abs(g))) if len(g) else 0.0
        done = res < settings.tol_n_mm and (it > 0 or res < 1e-9)
        if done or it >= settings.max_iter:
            return Equilibrium(q, float(E), res, it, res < settings.tol_n_mm, pts, clear,
                               force, normal)
        it += 1
        d = _newton_direction(H, g, shift)
        big = float(np.max(np.abs(d)))
        if big > MAX_ANGLE_STEP_RAD:
            d *= MAX_ANGLE_STEP_RAD / big
        slope = float(g @ d)
        if slope >= 0:  # not a descent direction (numerical): fall back to the gradient
            d = -g * (MAX_ANGLE_STEP_RAD / max(float(np.max(np.abs(g))), 1e-300))
            slope = float(g @ d)
        t = 1.0
        for _ in range(40):
            if energy(q + t * d, *args) <= E + 1e-4 * t * slope:
                break
            t *= 0.5
        q = q + t * d


def _newton_direction(H: np.ndarray, g: np.ndarray, shift: list[float]) -> np.ndarray:
    """``-(H + tau I)^-1 g`` with the smallest tau (from a geometric ladder, starting a
    quarter below the last one that worked) that makes ``H + tau I`` positive definite."""
    diag = np.abs(np.diag(H))
    base = max(float(diag.max()) * 1e-8, 1e-10)
    tau = shift[0] / 4.0 if shift[0] > base else 0.0
    eye = np.eye(len(g))
    for _ in range(80):
        c, info = dpotrf(H + tau * eye if tau else H, lower=False, clean=False)
        if info == 0:
            shift[0] = tau
            x, _info = dpotrs(c, g, lower=False)
            return -x
        tau = base if tau == 0.0 else 4.0 * tau
    return -g / max(float(diag.max()), 1e-12)

"""The relaxed planning NLP in CasADi, built once per (n, options), target as a parameter.

Problem (relaxation of the executable plan):

    minimise   (1/n) sum_j || p_j(u) - W_j ||^2      over u = (u_1 .. u_n), u_k in R^2
    subject to |u_k|^2 <= M^2                        (at most M pinches per segment)

with ``u_k = m_k (cos phi_k, sin phi_k)`` the bend vector of segment k in pinches (smooth
where m_k -> 0 and phi_k is undefined) and p(u) the forward model of
:func:`plancore.kinematics.forward_points_bend_vectors` on SX symbols.
Transcription: single shooting over the chain (n is small, the chain is explicit).
Solver: IPOPT through ``casadi.nlpsol`` with ``expand=True`` and its output silenced.
Parameters: the target W (n+1, 3) mm, the feeds (n,) mm and the bend per pinch (rad);
M enters only through the constraint bound, so one compiled solver serves every M.
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..kinematics import forward_points_bend_vectors


@dataclass(frozen=True)
class NlpOptions:
    """IPOPT settings of the relaxed NLP (part of the solver cache key).

    Attributes
    ----------
    tol : float
        IPOPT's convergence tolerance on the scaled KKT error.
    max_iter : int
        IPOPT iteration limit per start.
    """

    tol: float = 1e-8
    max_iter: int = 200


@dataclass(frozen=True)
class RelaxedSolution:
    """One IPOPT solve of the relaxed NLP.

    Attributes
    ----------
    u : (n, 2) float, pinches
        Bend vectors, projected onto ``|u_k| <= M`` (IPOPT may overshoot by ~tol).
    cost : float, mm^2
        Mean squared point deviation at ``u``.
    status : str
        IPOPT's return status.
    iterations : int
    wall_time_s : float
    success : bool
    """

    u: np.ndarray
    cost: float
    status: str
    iterations: int
    wall_time_s: float
    success: bool


class RelaxedNlp:
    """The compiled relaxed NLP for ``n`` segments; call :meth:`solve` per start.

    Parameters
    ----------
    n : int
    options : NlpOptions
    """

    def __init__(self, n: int, options: NlpOptions) -> None:
        self.n, self.options = n, options
        u = ca.SX.sym("u", n, 2)
        target = ca.SX.sym("W", n + 1, 3)
        feeds, theta = ca.SX.sym("feeds", n), ca.SX.sym("theta")
        points = forward_points_bend_vectors(u, theta, feeds)
        cost = ca.sumsqr(points - target) / n
        g = u[:, 0] ** 2 + u[:, 1] ** 2
        nlp = {"x": ca.vec(u), "p": ca.vertcat(ca.vec(target), feeds, theta), "f": cost,
               "g": g}
        self._solver = ca.nlpsol(
            f"relaxed_{n}", "ipopt", nlp,
            {"expand": True, "print_time": False, "error_on_fail": False,
             "ipopt.print_level": 0, "ipopt.sb": "yes", "ipopt.tol": options.tol,
             "ipopt.max_iter": options.max_iter, "ipopt.mu_strategy": "adaptive"},
        )

    def solve(self, u0: np.ndarray, target: np.ndarray, feeds: np.ndarray, theta: float,
              max_pinches: float) -> RelaxedSolution:
        """Solve from one start.

        Parameters
        ----------
        u0 : (n, 2) float, pinches
        target : (n+1, 3) float, mm, working frame
        feeds : (n,) float, mm
        theta : float, rad per pinch
        max_pinches : float, M

        Returns
        -------
        RelaxedSolution
        """
        n = self.n
        p = np.concatenate([np.asarray(target, dtype=float).reshape(-1, order="F"),
                            np.asarray(feeds, dtype=float), [theta]])
        x0 = np.asarray(u0, dtype=float).reshape(-1, order="F")
        t0 = time.perf_counter()
        sol = self._solver(x0=x0, p=p, lbg=-np.inf, ubg=max_pinches**2)
        wall = time.perf_counter() - t0
        stats = self._solver.stats()
        u = np.array(sol["x"]).reshape(n, 2, order="F")
        norm = np.hypot(u[:, 0], u[:, 1])
        over = norm > max_pinches
        u[over] *= (max_pinches / norm[over])[:, None]
        return RelaxedSolution(
            u=u, cost=float(sol["f"]), status=str(stats.get("return_status", "unknown")),
            iterations=int(stats.get("iter_count", 0)), wall_time_s=wall,
            success=bool(stats.get("success", False)),
        )


@functools.lru_cache(maxsize=32)
def relaxed_nlp(n: int, options: NlpOptions) -> RelaxedNlp:
    """The shared compiled NLP for (n, options), built on first use."""
    return RelaxedNlp(n, options)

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
from dataclasses import dataclass, field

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


# knots of the target's B-spline in normalised arc length (free feeds)
TARGET_KNOTS = 41
# exact-penalty weight of the lumen slack, mm^2 of mean squared error per mm of violation
SLACK_WEIGHT = 1e3
HESSIAN = "exact"


def _b3(x: ca.SX) -> ca.SX:
    """The uniform cubic B-spline kernel (support |x| < 2, C2), smooth in SX."""
    a = ca.fabs(x)
    return (ca.fmax(2 - a, 0) ** 3 - 4 * ca.fmax(1 - a, 0) ** 3) / 6


def _bspline(x: ca.SX, coeffs: ca.SX) -> ca.SX:
    """Uniform cubic B-spline with control points ``coeffs`` (G + 2, 3) at knot
    positions -1 .. G, evaluated at ``x`` in knot units; (1, 3)."""
    g = coeffs.shape[0]
    # every kernel at once (one SX operation per step on a g-vector, not g scalar ones)
    w = _b3(x - ca.DM(np.arange(g, dtype=float) - 1.0))
    return ca.mtimes(w.T, coeffs)


def spline_coefficients(values: np.ndarray) -> np.ndarray:
    """Control points (G + 2, 3) of the uniform cubic B-spline through ``values`` (G, 3)
    at knots 0 .. G - 1, with zero second difference at both ends (natural ends)."""
    v = np.asarray(values, dtype=float)
    g = v.shape[0]
    a = np.zeros((g + 2, g + 2))
    rhs = np.zeros((g + 2, v.shape[1]))
    for i in range(g):  # value at knot i: (c_(i-1) + 4 c_i + c_(i+1)) / 6
        a[i + 1, i:i + 3] = (1 / 6, 4 / 6, 1 / 6)
        rhs[i + 1] = v[i]
    a[0, 0:3] = (1, -2, 1)  # second derivative zero at the ends
    a[-1, -3:] = (1, -2, 1)
    return np.linalg.solve(a, rhs)


@dataclass(frozen=True)
class GeneralSolution:
    """One IPOPT solve of the NLP with free feeds and / or the lumen constraint.

    Attributes
    ----------
    u : (n, 2) float, pinches
    feeds : (n,) float, mm (segment 1 first)
    slack : float, mm, smallest lumen violation reached (0 = inside everywhere)
    cost : float, mm^2, mean squared deviation from the spline target (no penalty)
    lumen_multipliers : (S,) float, multipliers of the lumen constraints (>= 0)
    status, iterations, wall_time_s, success : as :class:`RelaxedSolution`
    x, lam_x, lam_g : the primal-dual point (for a warm start)
    """

    u: np.ndarray
    feeds: np.ndarray
    slack: float
    cost: float
    lumen_multipliers: np.ndarray
    status: str
    iterations: int
    wall_time_s: float
    success: bool
    x: np.ndarray | None = field(default=None, repr=False)
    lam_x: np.ndarray | None = field(default=None, repr=False)
    lam_g: np.ndarray | None = field(default=None, repr=False)


class GeneralNlp:
    """Relaxed NLP over bend vectors, optionally free feeds and the lumen constraint.

    Problem::

        minimise   (1/n) sum_j || p_j(u, d) - W(s_j(d) / L) ||^2  +  rho v
        subject to |u_k|^2 <= M^2,
                   sum_k d_k = L,  d_min <= d_k <= d_max          (free feeds)
                   dist_i(u, d) - b_i <= v,  v >= 0               (lumen, i = 1..S)

    ``s_j`` is the arc length of joint j (base first), W the target as a cubic B-spline
    of normalised arc length on :data:`TARGET_KNOTS` knots, ``dist_i`` the distance of
    sample point i (a fixed linear combination of the joints, see
    :func:`._lumen.sample_matrix`) to its centerline tangent line, ``b_i`` its bound
    (effective radius - wire radius - margin). ``v`` is an exact L-infinity penalty
    slack: the NLP is always feasible, and ``v`` is the smallest violation reached.
    With fixed feeds (``free_feeds=False``) the target is given at the joints instead.

    Parameters: target (spline coefficients (G, 3) or joints (n+1, 3)), L (free feeds)
    or feeds (fixed), theta, and per sample point foot (3), tangent (3) and bound.
    """

    def __init__(self, n: int, options: NlpOptions, free_feeds: bool,
                 lumen_matrix: np.ndarray | None, fixed_counts: bool = False) -> None:
        from ._lumen import _EPS_MM

        self.n, self.options, self.free_feeds = n, options, free_feeds
        self.fixed_counts = fixed_counts
        theta = ca.SX.sym("theta")
        ps = []
        if fixed_counts:  # integer counts given: the rolls are the variables
            phi, counts = ca.SX.sym("phi", n), ca.SX.sym("m", n)
            u = ca.horzcat(counts * ca.cos(phi), counts * ca.sin(phi))
            xs = [phi]
            ps.append(counts)
        else:
            u = ca.SX.sym("u", n, 2)
            xs = [ca.vec(u)]
        if free_feeds:
            feeds = ca.SX.sym("feeds", n)
            xs.append(feeds)
            coeffs = ca.SX.sym("C", TARGET_KNOTS + 2, 3)
            total = ca.SX.sym("L")
            ps += [ca.vec(coeffs), total]
            # arc length of base-first joint j: feeds of segments n .. n - j + 1
            rows = [ca.DM.zeros(1, 3)]
            s = 0
            for j in range(1, n + 1):
                s = s + feeds[n - j]
                rows.append(_bspline(s / total * (TARGET_KNOTS - 1), coeffs))
            target = ca.vertcat(*rows)
        else:
            target = ca.SX.sym("W", n + 1, 3)
            feeds = ca.SX.sym("feeds", n)
            ps += [ca.vec(target), feeds]
        ps.append(theta)
        points = forward_points_bend_vectors(u, theta, feeds)
        cost = ca.sumsqr(points - target) / n
        g = [] if fixed_counts else [u[:, 0] ** 2 + u[:, 1] ** 2]
        self.n_samples = 0
        if free_feeds:
            g.append(ca.sum1(feeds))
        if lumen_matrix is not None:
            a = ca.DM(lumen_matrix)
            s_count = lumen_matrix.shape[0]
            self.n_samples = s_count
            v = ca.SX.sym("v")
            xs.append(v)
            foot = ca.SX.sym("foot", s_count, 3)
            tang = ca.SX.sym("tangent", s_count, 3)
            bound = ca.SX.sym("bound", s_count)
            ps += [ca.vec(foot), ca.vec(tang), bound]
            d = ca.mtimes(a, points) - foot
            along = ca.sum2(d * tang)
            perp = d - ca.repmat(along, 1, 3) * tang
            dist = ca.sqrt(ca.sum2(perp * perp) + _EPS_MM**2)
            g.append(dist - bound - v)
            cost = cost + SLACK_WEIGHT * v
            self._excess_fn = ca.Function("excess", [ca.vertcat(*xs), ca.vertcat(*ps)],
                                          [dist - bound])
        self._cost_fn = ca.Function("cost", [ca.vertcat(*xs), ca.vertcat(*ps)],
                                    [ca.sumsqr(points - target) / n])
        nlp = {"x": ca.vertcat(*xs), "p": ca.vertcat(*ps), "f": cost, "g": ca.vertcat(*g)}
        # expanded once; the cold and the warm-start solver share it
        self._nlp_fn = ca.Function("nlp", [nlp["x"], nlp["p"]], [nlp["f"], nlp["g"]],
                                   ["x", "p"], ["f", "g"])
        self._name = f"general_{n}_{int(free_feeds)}_{self.n_samples}_{int(fixed_counts)}"
        self._solver = self._make_solver(warm=False)
        self._warm_solver: ca.Function | None = None

    def _make_solver(self, *, warm: bool) -> ca.Function:
        opts = {"expand": True, "print_time": False, "error_on_fail": False,
                "ipopt.print_level": 0, "ipopt.sb": "yes", "ipopt.tol": self.options.tol,
                "ipopt.max_iter": self.options.max_iter, "ipopt.mu_strategy": "adaptive",
                "ipopt.hessian_approximation": HESSIAN}
        if warm:  # re-solves after a lumen refresh start at the previous primal-dual point
            opts.update({"ipopt.warm_start_init_point": "yes", "ipopt.mu_init": 1e-6,
                         "ipopt.warm_start_bound_push": 1e-9,
                         "ipopt.warm_start_slack_bound_push": 1e-9,
                         "ipopt.warm_start_mult_bound_push": 1e-9})
            # the same problem: reuse the cold solver's derivatives instead of deriving
            # them again (the exact Hessian is most of the time a solver takes to build)
            opts.update({key: self._solver.get_function(name) for key, name in (
                ("grad_f", "nlp_grad_f"), ("jac_g", "nlp_jac_g"), ("hess_lag", "nlp_hess_l"))})
        return ca.nlpsol(self._name + ("_warm" if warm else ""), "ipopt", self._nlp_fn, opts)

    def solve(self, u0: np.ndarray, feeds0: np.ndarray, theta: float, max_pinches: float,
              *, counts: np.ndarray | None = None, target_joints: np.ndarray | None = None,
              target_coeffs: np.ndarray | None = None, total_mm: float | None = None,
              feed_range_mm: tuple[float, float] | None = None,
              lumen: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
              warm: GeneralSolution | None = None) -> GeneralSolution:
        """Solve from one start; see the class docstring for the parameters.

        Parameters
        ----------
        u0 : (n, 2) float, pinches (the start; with fixed counts only its rolls count)
        feeds0 : (n,) float, mm, starting (free) or fixed feeds
        counts : (n,) int, the fixed counts (``fixed_counts`` NLPs only)
        target_joints : (n+1, 3) float, mm, with fixed feeds
        target_coeffs : (G, 3) float, mm, the target at arc lengths
            ``linspace(0, 1, G) * total`` (interpolated by a cubic B-spline)
        total_mm : float, mm, sum of the free feeds
        feed_range_mm : (min, max), mm
        lumen : foot (S, 3), tangent (S, 3), bound (S,), when the NLP has the constraint
        warm : GeneralSolution of this NLP, optional: start from its primal-dual point
            (IPOPT warm start; ``u0`` and ``feeds0`` are then ignored)
        """
        n = self.n
        u0 = np.asarray(u0, dtype=float).reshape(n, 2)
        nu = n if self.fixed_counts else 2 * n
        if self.fixed_counts:
            x0 = [np.arctan2(u0[:, 1], u0[:, 0])]
            p = [np.asarray(counts, dtype=float)]
            lbg, ubg = [], []
        else:
            x0 = [u0.reshape(-1, order="F")]
            p = []
            lbg = [np.full(n, -np.inf)]
            ubg = [np.full(n, max_pinches**2)]
        lbx = [np.full(nu, -np.inf)]
        ubx = [np.full(nu, np.inf)]
        if self.free_feeds:
            lo, hi = feed_range_mm
            x0.append(np.clip(np.asarray(feeds0, dtype=float), lo, hi))
            lbx.append(np.full(n, lo))
            ubx.append(np.full(n, hi))
            p += [spline_coefficients(target_coeffs).reshape(-1, order="F"),
                  [float(total_mm)]]
            lbg.append([float(total_mm)])
            ubg.append([float(total_mm)])
        else:
            p += [np.asarray(target_joints, dtype=float).reshape(-1, order="F"),
                  np.asarray(feeds0, dtype=float)]
        p.append([theta])
        if self.n_samples:
            foot, tang, bound = lumen
            x0.append([0.0])
            lbx.append([0.0])
            ubx.append([np.inf])
            p += [np.asarray(foot).reshape(-1, order="F"),
                  np.asarray(tang).reshape(-1, order="F"), np.asarray(bound, dtype=float)]
            lbg.append(np.full(self.n_samples, -np.inf))
            ubg.append(np.zeros(self.n_samples))
        cat = np.concatenate
        x0v, pv = cat([np.ravel(a) for a in x0]), cat([np.ravel(a) for a in p])
        if self.n_samples:  # start the slack at the start's violation
            g0 = self._violation(x0v, pv, max_pinches)
            x0v[-1] = g0
        t0 = time.perf_counter()
        empty = np.zeros(0)
        args = {"p": pv, "lbx": cat([np.ravel(a) for a in lbx]),
                "ubx": cat([np.ravel(a) for a in ubx]),
                "lbg": cat([empty, *[np.ravel(a) for a in lbg]]),
                "ubg": cat([empty, *[np.ravel(a) for a in ubg]])}
        solver = self._solver
        if warm is not None and warm.x is not None:
            if self._warm_solver is None:
                self._warm_solver = self._make_solver(warm=True)
            solver = self._warm_solver
            x0v = warm.x.copy()
            if self.n_samples:  # the bounds moved: the slack starts at the new violation
                x0v[-1] = max(x0v[-1], self._violation(x0v, pv, max_pinches))
            args.update(lam_x0=warm.lam_x, lam_g0=warm.lam_g)
        sol = solver(x0=x0v, **args)
        wall = time.perf_counter() - t0
        stats = solver.stats()
        x = np.array(sol["x"]).ravel()
        if self.fixed_counts:
            phi = x[:n]
            m = np.asarray(counts, dtype=float)
            u = np.column_stack([m * np.cos(phi), m * np.sin(phi)])
        else:
            u = x[: 2 * n].reshape(n, 2, order="F")
            norm = np.hypot(u[:, 0], u[:, 1])
            over = norm > max_pinches
            u[over] *= (max_pinches / norm[over])[:, None]
        feeds = x[nu: nu + n].copy() if self.free_feeds else np.asarray(feeds0, float)
        if self.free_feeds:  # IPOPT meets the bounds and the sum to ~tol: make them exact
            lo, hi = feed_range_mm
            feeds = np.clip(feeds, lo, hi)
            feeds *= float(total_mm) / feeds.sum()
        slack = float(max(x[-1], 0.0)) if self.n_samples else 0.0
        lam = np.array(sol["lam_g"]).ravel()[-self.n_samples:] if self.n_samples \
            else np.zeros(0)
        xr = x.copy()
        if not self.fixed_counts:
            xr[: 2 * n] = u.reshape(-1, order="F")
        cost = float(self._cost_fn(xr, pv))
        return GeneralSolution(u=u, feeds=feeds, slack=slack, cost=cost,
                               lumen_multipliers=np.maximum(lam, 0.0),
                               status=str(stats.get("return_status", "unknown")),
                               iterations=int(stats.get("iter_count", 0)),
                               wall_time_s=wall, success=bool(stats.get("success", False)),
                               x=x, lam_x=np.array(sol["lam_x"]).ravel(),
                               lam_g=np.array(sol["lam_g"]).ravel())

    def _violation(self, x: np.ndarray, p: np.ndarray, max_pinches: float) -> float:
        """Largest lumen violation at ``x`` (the slack's starting value), mm."""
        del max_pinches
        return float(max(0.0, np.max(np.array(self._excess_fn(x, p)))))


@functools.lru_cache(maxsize=64)
def _general_cached(n: int, options: NlpOptions, free_feeds: bool,
                    matrix_key: bytes | None, samples: int,
                    fixed_counts: bool) -> GeneralNlp:
    matrix = None
    if matrix_key is not None:
        matrix = np.frombuffer(matrix_key).reshape(samples, n + 1)
    return GeneralNlp(n, options, free_feeds, matrix, fixed_counts)


def general_nlp(n: int, options: NlpOptions, free_feeds: bool,
                lumen_matrix: np.ndarray | None, fixed_counts: bool = False) -> GeneralNlp:
    """The shared compiled general NLP for (n, options, free feeds, sample layout,
    fixed counts)."""
    key = None if lumen_matrix is None else np.ascontiguousarray(lumen_matrix, float).tobytes()
    samples = 0 if lumen_matrix is None else lumen_matrix.shape[0]
    return _general_cached(n, options, free_feeds, key, samples, fixed_counts)

"""The search's inner loop compiled with numba: damped Gauss-Newton on rolls and free
bend magnitudes, one instance at a time.

Same mathematics as :func:`._search.relaxed_completion_numpy` (the reference it is
tested against): residuals ``(P - W) / sqrt(n)`` over the n + 1 points plus the soft
bound ``|m_k| <= M`` on the free magnitudes, Jacobians from the chain's geometry
(:mod:`._chain`), Marquardt-scaled damping. The numpy version spends its time in
dispatching tens of small array operations per step; compiled, a step of one
instance is a few microseconds. The compiled code is cached on disk; this module is
imported on first use only (numba's import and the compilation stay out of
``import plancore``).

``kernel(phi, m, free, target, feeds, theta, max_pinches, bound_weight, iterations,
lam0, rtol, cost_out)``: ``phi`` and ``m`` (K, n) are updated in place, ``cost_out``
(K,) receives the final costs; an instance stops early when an accepted step lowers
its cost by at most ``rtol`` times the cost (``rtol = 0``: always ``iterations``
steps) or its damping exceeds 1e12.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, fastmath=False)
def _forward(phi, m, theta, feeds, rot, pts):
    n = phi.shape[0]
    for a in range(3):
        for b in range(3):
            rot[0, a, b] = 1.0 if a == b else 0.0
        pts[0, a] = 0.0
    for i in range(n):
        seg = n - 1 - i
        c, s = np.cos(phi[seg]), np.sin(phi[seg])
        ang = m[seg] * theta
        ca, sa = np.cos(ang), np.sin(ang)
        one = 1.0 - ca
        b00, b01, b02 = ca + c * c * one, c * s * one, s * sa
        b10, b11, b12 = c * s * one, ca + s * s * one, -c * sa
        b20, b21, b22 = -s * sa, c * sa, ca
        for a in range(3):
            r0, r1, r2 = rot[i, a, 0], rot[i, a, 1], rot[i, a, 2]
            rot[i + 1, a, 0] = r0 * b00 + r1 * b10 + r2 * b20
            rot[i + 1, a, 1] = r0 * b01 + r1 * b11 + r2 * b21
            rot[i + 1, a, 2] = r0 * b02 + r1 * b12 + r2 * b22
            pts[i + 1, a] = pts[i, a] + feeds[seg] * rot[i + 1, a, 2]

@numba.njit(cache=True, fastmath=False)
def _residual(phi, m, free, target, feeds, theta, big_m, w, rot, pts, r):
    n = phi.shape[0]
    _forward(phi, m, theta, feeds, rot, pts)
    scale = 1.0 / np.sqrt(n)
    cost = 0.0
    for j in range(n + 1):
        for a in range(3):
            v = (pts[j, a] - target[j, a]) * scale
            r[3 * j + a] = v
            cost += v * v
    for c in range(n):
        over = (abs(m[c]) - big_m) * free[c]
        v = w * over if over > 0.0 else 0.0
        r[3 * (n + 1) + c] = v
        cost += v * v
    return cost

@numba.njit(cache=True, fastmath=False)
def _jacobian(phi, m, free, theta, big_m, w, rot, pts, jac):
    n = phi.shape[0]
    scale = 1.0 / np.sqrt(n)
    jac[:, :] = 0.0
    for c in range(n):
        pos = n - 1 - c
        wr0 = rot[pos, 0, 2] - rot[pos + 1, 0, 2]
        wr1 = rot[pos, 1, 2] - rot[pos + 1, 1, 2]
        wr2 = rot[pos, 2, 2] - rot[pos + 1, 2, 2]
        cc, ss = np.cos(phi[c]), np.sin(phi[c])
        f = theta * free[c]
        wb0 = f * (rot[pos, 0, 0] * cc + rot[pos, 0, 1] * ss)
        wb1 = f * (rot[pos, 1, 0] * cc + rot[pos, 1, 1] * ss)
        wb2 = f * (rot[pos, 2, 0] * cc + rot[pos, 2, 1] * ss)
        for j in range(pos + 1, n + 1):
            d0 = pts[j, 0] - pts[pos, 0]
            d1 = pts[j, 1] - pts[pos, 1]
            d2 = pts[j, 2] - pts[pos, 2]
            jac[3 * j, c] = (wr1 * d2 - wr2 * d1) * scale
            jac[3 * j + 1, c] = (wr2 * d0 - wr0 * d2) * scale
            jac[3 * j + 2, c] = (wr0 * d1 - wr1 * d0) * scale
            jac[3 * j, n + c] = (wb1 * d2 - wb2 * d1) * scale
            jac[3 * j + 1, n + c] = (wb2 * d0 - wb0 * d2) * scale
            jac[3 * j + 2, n + c] = (wb0 * d1 - wb1 * d0) * scale
        over = (abs(m[c]) - big_m) * free[c]
        if over > 0.0:
            jac[3 * (n + 1) + c, n + c] = w * (1.0 if m[c] > 0 else -1.0)

@numba.njit(cache=True, fastmath=False)
def _cholesky_solve(a, b, x):
    """Solve ``a x = b`` for a symmetric positive definite ``a`` (overwritten by its
    Cholesky factor); the damped normal equations always are."""
    nv = a.shape[0]
    for j in range(nv):
        d = a[j, j]
        for q in range(j):
            d -= a[j, q] * a[j, q]
        d = np.sqrt(max(d, 1e-300))
        a[j, j] = d
        for i in range(j + 1, nv):
            v = a[i, j]
            for q in range(j):
                v -= a[i, q] * a[j, q]
            a[i, j] = v / d
    for i in range(nv):
        v = b[i]
        for q in range(i):
            v -= a[i, q] * x[q]
        x[i] = v / a[i, i]
    for i in range(nv - 1, -1, -1):
        v = x[i]
        for q in range(i + 1, nv):
            v -= a[q, i] * x[q]
        x[i] = v / a[i, i]


@numba.njit(cache=True, fastmath=False)
def kernel(phi, m, free, target, feeds, theta, big_m, w, iterations, lam0, rtol, cost_out):
    k, n = phi.shape
    nv, nr = 2 * n, 3 * (n + 1) + n
    rot = np.empty((n + 1, 3, 3))
    pts = np.empty((n + 1, 3))
    r = np.empty(nr)
    r_new = np.empty(nr)
    jac = np.empty((nr, nv))
    lhs = np.empty((nv, nv))
    x_phi = np.empty(n)
    x_m = np.empty(n)
    for inst in range(k):
        cost = _residual(phi[inst], m[inst], free[inst], target, feeds, theta, big_m,
                         w, rot, pts, r)
        _jacobian(phi[inst], m[inst], free[inst], theta, big_m, w, rot, pts, jac)
        lam = lam0
        for _ in range(iterations):
            a = jac.T @ jac
            g = jac.T @ r
            dmax = 0.0
            for i in range(nv):
                dmax = max(dmax, a[i, i])
            for i in range(nv):
                for j in range(nv):
                    lhs[i, j] = a[i, j]
                sc = max(a[i, i], 1e-9 * (1.0 + dmax))
                if i >= n:
                    sc += 1.0 - free[inst, i - n]
                lhs[i, i] += lam * sc
            step = np.linalg.solve(lhs, -g)
            for c in range(n):
                x_phi[c] = phi[inst, c] + step[c]
                x_m[c] = m[inst, c] + step[n + c]
            c_new = _residual(x_phi, x_m, free[inst], target, feeds, theta, big_m, w,
                              rot, pts, r_new)
            if c_new < cost:
                cost = c_new
                phi[inst, :] = x_phi
                m[inst, :] = x_m
                r[:] = r_new
                _jacobian(phi[inst], m[inst], free[inst], theta, big_m, w, rot, pts,
                          jac)
                lam = max(lam * 0.2, 1e-12)
            else:
                lam *= 8.0
        cost_out[inst] = cost


"""The wire as a chain of rigid pieces: kinematics, energy, gradient and exact Hessian.

Unknowns: three angles per joint, ``q[3j:3j+3] = (a, b, c)``, joint 0 being the clamp (the
catheter exit). Piece j's orientation is

    R_j = R_(j-1) Rrest_j Rx(a_j) Ry(b_j) Rz(c_j),   R_(-1) = the clamp's frame,

so ``a, b`` bend the wire and ``c`` twists it about its tangent, each measured from the
rest shape. Joint j sits at ``o_j``; piece j runs ``L_j`` along ``R_j e3`` to ``o_(j+1)``.
Every angle is a revolute joint with world axis ``w_k`` through ``o_j``, so a point p on a
piece downstream of it moves by ``dp/dq_k = w_k x (p - o_j)`` and, for k before l in the
chain, ``d2p/dq_k dq_l = w_k x (w_l x (p - o_l))``: the Hessian below is exact.

Energy (N mm): ``sum_j (kb_j (a_j^2 + b_j^2) + kt_j c_j^2) / 2`` + a C2 penalty on the
clearance ``g = phi(p) - r_wire`` of sample points (stiffness ``k`` N/mm, reached over
``delta`` mm of penetration) - the work of fixed external point forces (friction, loads).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ._bspline import evaluate_field


@njit(cache=True)
def _rx(t: float) -> np.ndarray:
    c, s = np.cos(t), np.sin(t)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


@njit(cache=True)
def _ry(t: float) -> np.ndarray:
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


@njit(cache=True)
def _rz(t: float) -> np.ndarray:
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@njit(cache=True)
def chain(q, rest, lengths, clamp_R, clamp_o):
    """Frames, joint positions and dof axes of the chain.

    Returns
    -------
    R : (J, 3, 3) piece frames; o : (J+1, 3) joint positions (o[J] the distal end), mm;
    axes : (3J, 3) world axis of every angle
    """
    J = lengths.shape[0]
    R = np.empty((J, 3, 3))
    o = np.empty((J + 1, 3))
    axes = np.empty((3 * J, 3))
    prev = clamp_R.copy()
    o[0] = clamp_o
    for j in range(J):
        F = prev @ rest[j]
        Ra = F @ _rx(q[3 * j])
        Rb = Ra @ _ry(q[3 * j + 1])
        Rj = Rb @ _rz(q[3 * j + 2])
        axes[3 * j] = F[:, 0]
        axes[3 * j + 1] = Ra[:, 1]
        axes[3 * j + 2] = Rb[:, 2]
        R[j] = Rj
        o[j + 1] = o[j] + lengths[j] * Rj[:, 2]
        prev = Rj
    return R, o, axes


@njit(cache=True)
def sample_points(R, o, piece, offset):
    """Positions (P, 3) of points ``offset`` mm along piece ``piece`` from its joint."""
    P = piece.shape[0]
    pts = np.empty((P, 3))
    for i in range(P):
        j = piece[i]
        pts[i] = o[j] + offset[i] * R[j, :, 2]
    return pts


@njit(cache=True)
def _penalty(x: float, k: float, delta: float):
    """Penalty P(x), P'(x), P''(x) of a penetration x = delta - clearance (mm)."""
    if x <= 0.0:
        return 0.0, 0.0, 0.0
    if x < delta:
        return k * x ** 3 / (6.0 * delta), k * x * x / (2.0 * delta), k * x / delta
    return k * (x * x / 2.0 - delta * x / 2.0 + delta * delta / 6.0), k * (x - delta / 2.0), k


@njit(cache=True)
def energy(q, rest, lengths, clamp_R, clamp_o, kb, kt, piece, offset, f_ext,
           blocks, table, origin, h, outside, r_wire, k_c, delta):
    """Total energy (N mm) of configuration ``q``."""
    J = lengths.shape[0]
    R, o, _axes = chain(q, rest, lengths, clamp_R, clamp_o)
    pts = sample_points(R, o, piece, offset)
    phi, _g, _h, _ok = evaluate_field(blocks, table, origin, h, outside, pts, False)
    E = 0.0
    for j in range(J):
        E += 0.5 * (kb[j] * (q[3 * j] ** 2 + q[3 * j + 1] ** 2) + kt[j] * q[3 * j + 2] ** 2)
    for i in range(pts.shape[0]):
        P, _d1, _d2 = _penalty(delta - (phi[i] - r_wire), k_c, delta)
        E += P - (f_ext[i, 0] * pts[i, 0] + f_ext[i, 1] * pts[i, 1] + f_ext[i, 2] * pts[i, 2])
    return E


@njit(cache=True)
def _cross(a, b):
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


@njit(cache=True)
def assemble(q, rest, lengths, clamp_R, clamp_o, kb, kt, piece, offset, f_ext,
             blocks, table, origin, h, outside, r_wire, k_c, delta):
    """Energy, gradient (3J,) N mm, exact Hessian (3J, 3J), and per point: positions
    (P, 3), clearance (P,) mm, contact force (P,) N and its unit normal (P, 3)."""
    J = lengths.shape[0]
    n = 3 * J
    R, o, axes = chain(q, rest, lengths, clamp_R, clamp_o)
    pts = sample_points(R, o, piece, offset)
    P = pts.shape[0]
    phi, gphi, hphi, _ok = evaluate_field(blocks, table, origin, h, outside, pts, True)
    E = 0.0
    g = np.zeros(n)
    H = np.zeros((n, n))
    for j in range(J):
        E += 0.5 * (kb[j] * (q[3 * j] ** 2 + q[3 * j + 1] ** 2) + kt[j] * q[3 * j + 2] ** 2)
        g[3 * j] += kb[j] * q[3 * j]
        g[3 * j + 1] += kb[j] * q[3 * j + 1]
        g[3 * j + 2] += kt[j] * q[3 * j + 2]
        H[3 * j, 3 * j] += kb[j]
        H[3 * j + 1, 3 * j + 1] += kb[j]
        H[3 * j + 2, 3 * j + 2] += kt[j]
    # dE/dp per point, and the contact points' second derivative d2E/dp2
    G = np.zeros((P, 3))
    clear = np.empty(P)
    force = np.zeros(P)
    normal = np.zeros((P, 3))
    contact = np.zeros(P, dtype=np.int64)
    A = np.zeros((P, 3, 3))
    nc = 0
    for i in range(P):
        clear[i] = phi[i] - r_wire
        Pv, d1, d2 = _penalty(delta - clear[i], k_c, delta)
        E += Pv - (f_ext[i, 0] * pts[i, 0] + f_ext[i, 1] * pts[i, 1] + f_ext[i, 2] * pts[i, 2])
        for a in range(3):
            G[i, a] = -d1 * gphi[i, a] - f_ext[i, a]
        if d1 > 0.0 or d2 > 0.0:
            force[i] = d1
            nn = np.sqrt(gphi[i, 0] ** 2 + gphi[i, 1] ** 2 + gphi[i, 2] ** 2)
            if nn > 0:
                for a in range(3):
                    normal[i, a] = gphi[i, a] / nn
            for a in range(3):
                for b in range(3):
                    A[nc, a, b] = d2 * gphi[i, a] * gphi[i, b] - d1 * hphi[i, a, b]
            contact[nc] = i
            nc += 1
    # suffix sums over the pieces downstream of each joint
    S = np.zeros((J + 1, 3))
    T = np.zeros((J + 1, 3))
    M = np.zeros((J + 1, 3, 3))  # sum G p^T
    for i in range(P):
        j = piece[i]
        S[j] += G[i]
        T[j] += _cross(pts[i], G[i])
        for a in range(3):
            for b in range(3):
                M[j, a, b] += G[i, a] * pts[i, b]
    for j in range(J - 1, -1, -1):
        S[j] += S[j + 1]
        T[j] += T[j + 1]
        M[j] += M[j + 1]
    # gradient of the point terms: w_k . (T_j - o_j x S_j)
    for j in range(J):
        tau = T[j] - _cross(o[j], S[j])
        for d in range(3):
            k = 3 * j + d
            g[k] += axes[k, 0] * tau[0] + axes[k, 1] * tau[1] + axes[k, 2] * tau[2]
    # geometric term: H[k, l] (k before or at l) = w_l^T M_l w_k - tr(M_l) w_k . w_l with
    # M_l = sum_i G_i (p_i - o_l)^T over the points downstream of l's joint
    for jl in range(J):
        Ml = M[jl].copy()
        for a in range(3):
            for b in range(3):
                Ml[a, b] -= S[jl, a] * o[jl, b]
        tr = Ml[0, 0] + Ml[1, 1] + Ml[2, 2]
        for dl in range(3):
            l = 3 * jl + dl
            wl = axes[l]
            u = Ml.T @ wl
            for k in range(l + 1):
                wk = axes[k]
                val = (wk[0] * u[0] + wk[1] * u[1] + wk[2] * u[2]
                       - tr * (wk[0] * wl[0] + wk[1] * wl[1] + wk[2] * wl[2]))
                H[k, l] += val
                if k != l:
                    H[l, k] += val
    # contact points: J_i^T A_i J_i, J_i[:, k] = w_k x (p_i - o_j(k)) for joints up to piece_i
    if nc > 0:
        Jc = np.zeros((3 * nc, n))
        B = np.zeros((3 * nc, n))
        for c in range(nc):
            i = contact[c]
            last = 3 * (piece[i] + 1)
            for k in range(last):
                r = pts[i] - o[k // 3]
                col = _cross(axes[k], r)
                Jc[3 * c, k] = col[0]
                Jc[3 * c + 1, k] = col[1]
                Jc[3 * c + 2, k] = col[2]
            for a in range(3):
                for k in range(last):
                    B[3 * c + a, k] = (A[c, a, 0] * Jc[3 * c, k] + A[c, a, 1] * Jc[3 * c + 1, k]
                                       + A[c, a, 2] * Jc[3 * c + 2, k])
        H += Jc.T @ B
    return E, g, H, pts, clear, force, normal

"""The paper's forward model, one implementation for numpy arrays and CasADi symbols.

Conventions (``../shared/docs/model.md``): segment 1 is the most distal; the base frame
has its origin at the Stabilizer (proximal end of segment n) and +z along the shaft.
Segment k bends by ``B_k = Rz(phi_k) Rx(theta_k) Rz(-phi_k)``; its orientation is
``R_k = B_n B_(n-1) ... B_k``; points are ``p_(n+1) = 0`` and
``p_k = p_(k+1) + delta_k R_k e3``. Arrays are indexed by segment, index 0 = segment 1.
Returned polylines are base first: row 0 is ``p_(n+1)``, row n is the tip ``p_1``.

Every function here is written against a tiny backend shim, so that the same code
builds a CasADi expression graph (the planner differentiates through it) or evaluates
floats with numpy.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

# below this squared rotation angle (rad^2) the bend-vector form uses its Taylor series
_SMALL_ANGLE_SQ = 1e-8


def _is_symbolic(*values: Any) -> bool:
    return any(isinstance(v, ca.SX | ca.MX | ca.DM) for v in values)


class _NumpyBackend:
    sin = staticmethod(np.sin)
    cos = staticmethod(np.cos)
    sqrt = staticmethod(np.sqrt)

    @staticmethod
    def entry(x: Any, i: int) -> Any:
        return x[i]

    @staticmethod
    def length(x: Any) -> int:
        return int(np.shape(x)[0])

    @staticmethod
    def where(cond: Any, a: Any, b: Any) -> Any:
        return a if cond else b

    @staticmethod
    def rows_to_matrix(rows: list[list[Any]]) -> np.ndarray:
        return np.array(rows, dtype=float)

    @staticmethod
    def stack_points(points: list[Any]) -> np.ndarray:
        return np.array(points, dtype=float)


class _CasadiBackend:
    sin = staticmethod(ca.sin)
    cos = staticmethod(ca.cos)
    sqrt = staticmethod(ca.sqrt)

    @staticmethod
    def entry(x: Any, i: int) -> Any:
        return x[i]

    @staticmethod
    def length(x: Any) -> int:
        return int(x.numel()) if _is_symbolic(x) else int(np.size(x))

    @staticmethod
    def where(cond: Any, a: Any, b: Any) -> Any:
        return ca.if_else(cond, a, b)

    @staticmethod
    def rows_to_matrix(rows: list[list[Any]]) -> Any:
        return ca.vertcat(*[ca.horzcat(*r) for r in rows])

    @staticmethod
    def stack_points(points: list[Any]) -> Any:
        return ca.vertcat(*[ca.reshape(p, 1, 3) for p in points])


def _backend(*values: Any) -> type[_NumpyBackend] | type[_CasadiBackend]:
    return _CasadiBackend if _is_symbolic(*values) else _NumpyBackend


def _as_column(x: Any) -> Any:
    if _is_symbolic(x):
        return ca.vec(x)
    return np.asarray(x, dtype=float).reshape(-1)


def bend_matrix(phi: Any, theta: Any) -> Any:
    """Rotation by ``theta`` about the in-plane axis ``(cos phi, sin phi, 0)``.

    Equals ``Rz(phi) Rx(theta) Rz(-phi)``.

    Parameters
    ----------
    phi : float or CasADi scalar, rad
    theta : float or CasADi scalar, rad

    Returns
    -------
    (3, 3) ndarray or CasADi matrix
    """
    bk = _backend(phi, theta)
    c, s = bk.cos(phi), bk.sin(phi)
    ct, st = bk.cos(theta), bk.sin(theta)
    v = 1 - ct
    return bk.rows_to_matrix(
        [
            [ct + v * c * c, v * c * s, st * s],
            [v * c * s, ct + v * s * s, -st * c],
            [-st * s, st * c, ct],
        ]
    )


def bend_matrix_from_vector(wx: Any, wy: Any) -> Any:
    """Rotation by the in-plane rotation vector ``w = (wx, wy, 0)``, rad.

    This is the "bend vector" form, ``w = theta * (cos phi, sin phi)``: smooth where the
    bend vanishes and phi is undefined, so an optimiser can pass through zero bends.
    Uses ``sin(a)/a`` and ``(1 - cos a)/a^2`` with their Taylor series near ``a = 0``,
    guarded so that neither branch produces NaN (CasADi evaluates both).
    """
    bk = _backend(wx, wy)
    a2 = wx * wx + wy * wy
    small = a2 < _SMALL_ANGLE_SQ
    a2_safe = bk.where(small, 1.0, a2)
    a_safe = bk.sqrt(a2_safe)
    sinc = bk.where(small, 1 - a2 / 6 + a2 * a2 / 120, bk.sin(a_safe) / a_safe)
    cosc = bk.where(small, 0.5 - a2 / 24 + a2 * a2 / 720, (1 - bk.cos(a_safe)) / a2_safe)
    # Rodrigues: I + sinc [w]x + cosc [w]x^2, with wz = 0
    return bk.rows_to_matrix(
        [
            [1 - cosc * wy * wy, cosc * wx * wy, sinc * wy],
            [cosc * wx * wy, 1 - cosc * wx * wx, -sinc * wx],
            [-sinc * wy, sinc * wx, 1 - cosc * a2],
        ]
    )


def chain_points(bends: list[Any], feeds: Any) -> Any:
    """Compose per-segment bends into the polyline.

    Parameters
    ----------
    bends : list of n (3, 3) matrices, ``bends[k-1] = B_k`` (segment 1 first)
    feeds : (n,) segment lengths ``delta_k``, mm

    Returns
    -------
    (n+1, 3) points, mm, base first (row 0 = ``p_(n+1)`` = origin, row n = tip ``p_1``).
    """
    bk = _backend(feeds, *bends)
    feeds = _as_column(feeds)
    n = len(bends)
    if bk.length(feeds) != n:
        raise ValueError(f"feeds: expected {n} values, got {bk.length(feeds)}")
    zero3 = np.zeros(3) if bk is _NumpyBackend else ca.DM.zeros(3, 1)
    points = [zero3]
    orientation = None
    p = zero3
    for k in range(n - 1, -1, -1):  # segment n (proximal) to segment 1 (tip)
        orientation = bends[k] if orientation is None else orientation @ bends[k]
        p = p + bk.entry(feeds, k) * orientation[:, 2]
        points.append(p)
    return bk.stack_points(points)


def forward_points(phi: Any, theta: Any, feeds: Any) -> Any:
    """The paper's forward model from rolls and bend angles.

    Parameters
    ----------
    phi : (n,) rolls phi_k, rad, segment 1 first
    theta : (n,) bend angles theta_k = m_k theta_star, rad
    feeds : (n,) segment lengths delta_k, mm

    Returns
    -------
    (n+1, 3) polyline, mm, base first. ndarray for numeric input, CasADi matrix if any
    input is a CasADi symbol.
    """
    bk = _backend(phi, theta, feeds)
    phi, theta = _as_column(phi), _as_column(theta)
    n = bk.length(phi)
    if bk.length(theta) != n:
        raise ValueError(f"theta: expected {n} values, got {bk.length(theta)}")
    bends = [bend_matrix(bk.entry(phi, k), bk.entry(theta, k)) for k in range(n)]
    return chain_points(bends, feeds)


def forward_points_bend_vectors(u: Any, theta_per_pinch: Any, feeds: Any) -> Any:
    """Forward model in bend-vector coordinates ``u_k = m_k (cos phi_k, sin phi_k)``.

    Parameters
    ----------
    u : (n, 2) bend vectors, in pinches (dimensionless); row k-1 is segment k
    theta_per_pinch : float, rad per pinch
    feeds : (n,) segment lengths, mm

    Returns
    -------
    (n+1, 3) polyline, mm, base first.
    """
    if not _is_symbolic(u, theta_per_pinch, feeds):
        u = np.asarray(u, dtype=float).reshape(-1, 2)
    bends = [
        bend_matrix_from_vector(theta_per_pinch * u[k, 0], theta_per_pinch * u[k, 1])
        for k in range(u.shape[0])
    ]
    return chain_points(bends, feeds)


def commands_to_bend_vectors(rolls: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """``u_k = m_k (cos phi_k, sin phi_k)``; (n,), (n,) -> (n, 2)."""
    rolls = np.asarray(rolls, dtype=float)
    counts = np.asarray(counts, dtype=float)
    return np.column_stack([counts * np.cos(rolls), counts * np.sin(rolls)])


def bend_vectors_to_commands(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of :func:`commands_to_bend_vectors`: (n, 2) -> rolls (n,) rad, counts (n,).

    Rolls of zero-length bend vectors are 0 (they are undefined).
    """
    u = np.asarray(u, dtype=float).reshape(-1, 2)
    counts = np.hypot(u[:, 0], u[:, 1])
    rolls = np.where(counts > 0, np.arctan2(u[:, 1], u[:, 0]), 0.0)
    return rolls, counts

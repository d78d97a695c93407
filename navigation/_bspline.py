"""Cubic B-spline evaluation of a voxel field with its gradient and Hessian (numba).

The field's samples are used directly as B-spline coefficients (quasi-interpolation, no
prefilter): the result is C2 everywhere, which the Newton solver of the rod needs, and
differs from the sampled function by about ``h^2 / 6`` times its Laplacian (for the signed
distance of a lumen of radius R that is ``h^2 / (6 R)``: 0.004 mm at h = 0.2 mm, R = 1.5 mm;
the lumen appears that much narrower).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _basis(u: float, w: np.ndarray, dw: np.ndarray, ddw: np.ndarray) -> None:
    v = 1.0 - u
    w[0] = v * v * v / 6.0
    w[1] = (3.0 * u * u * u - 6.0 * u * u + 4.0) / 6.0
    w[2] = (-3.0 * u * u * u + 3.0 * u * u + 3.0 * u + 1.0) / 6.0
    w[3] = u * u * u / 6.0
    dw[0] = -0.5 * v * v
    dw[1] = 1.5 * u * u - 2.0 * u
    dw[2] = -1.5 * u * u + u + 0.5
    dw[3] = 0.5 * u * u
    ddw[0] = v
    ddw[1] = 3.0 * u - 2.0
    ddw[2] = -3.0 * u + 1.0
    ddw[3] = u


BLOCK = 4  # voxels per block edge (a power of two: indices split by shifts)
_SHIFT = 2


@njit(cache=True)
def _coef(blocks: np.ndarray, table: np.ndarray, i: int, j: int, k: int,
          outside: float) -> float:
    bi, bj, bk = i >> _SHIFT, j >> _SHIFT, k >> _SHIFT
    b = table[bi, bj, bk]
    if b < 0:
        return outside
    return blocks[b, i & (BLOCK - 1), j & (BLOCK - 1), k & (BLOCK - 1)]


@njit(cache=True)
def evaluate_field(blocks: np.ndarray, table: np.ndarray, origin: np.ndarray, h: float,
                   outside: float, points: np.ndarray, want_hessian: bool):
    """Field value, gradient and Hessian at points, from a block-sparse grid.

    Parameters
    ----------
    blocks : (nb, 4, 4, 4) float64, the samples of the blocks held (B-spline coefficients)
    table : (Bx, By, Bz) int64, block index of each block of the grid, -1 where none is
        held (those samples are ``outside``)
    origin : (3,) float64, mm, position of sample (0, 0, 0)
    h : grid spacing, mm
    outside : value returned (with zero derivatives) where a point's support leaves the grid
    points : (m, 3) float64, mm
    want_hessian : also compute the Hessian

    Returns
    -------
    phi : (m,) float64; grad : (m, 3) float64, per mm; hess : (m, 3, 3) float64, per mm^2
    (zeros unless ``want_hessian``); inside_grid : (m,) bool
    """
    m = points.shape[0]
    nx, ny, nz = (table.shape[0] * BLOCK, table.shape[1] * BLOCK, table.shape[2] * BLOCK)
    phi = np.empty(m)
    grad = np.zeros((m, 3))
    hess = np.zeros((m, 3, 3))
    ok = np.ones(m, dtype=np.bool_)
    wx = np.empty(4); dx = np.empty(4); ddx = np.empty(4)
    wy = np.empty(4); dy = np.empty(4); ddy = np.empty(4)
    wz = np.empty(4); dz = np.empty(4); ddz = np.empty(4)
    inv = 1.0 / h
    for p in range(m):
        fx = (points[p, 0] - origin[0]) * inv
        fy = (points[p, 1] - origin[1]) * inv
        fz = (points[p, 2] - origin[2]) * inv
        ix = int(np.floor(fx)); iy = int(np.floor(fy)); iz = int(np.floor(fz))
        if ix < 1 or iy < 1 or iz < 1 or ix > nx - 3 or iy > ny - 3 or iz > nz - 3:
            phi[p] = outside
            ok[p] = False
            continue
        _basis(fx - ix, wx, dx, ddx)
        _basis(fy - iy, wy, dy, ddy)
        _basis(fz - iz, wz, dz, ddz)
        v = 0.0
        gx = 0.0; gy = 0.0; gz = 0.0
        hxx = 0.0; hyy = 0.0; hzz = 0.0; hxy = 0.0; hxz = 0.0; hyz = 0.0
        for a in range(4):
            for b in range(4):
                for c in range(4):
                    coef = _coef(blocks, table, ix - 1 + a, iy - 1 + b, iz - 1 + c,
                                 outside)
                    v += coef * wx[a] * wy[b] * wz[c]
                    gx += coef * dx[a] * wy[b] * wz[c]
                    gy += coef * wx[a] * dy[b] * wz[c]
                    gz += coef * wx[a] * wy[b] * dz[c]
                    if want_hessian:
                        hxx += coef * ddx[a] * wy[b] * wz[c]
                        hyy += coef * wx[a] * ddy[b] * wz[c]
                        hzz += coef * wx[a] * wy[b] * ddz[c]
                        hxy += coef * dx[a] * dy[b] * wz[c]
                        hxz += coef * dx[a] * wy[b] * dz[c]
                        hyz += coef * wx[a] * dy[b] * dz[c]
        phi[p] = v
        grad[p, 0] = gx * inv; grad[p, 1] = gy * inv; grad[p, 2] = gz * inv
        if want_hessian:
            i2 = inv * inv
            hess[p, 0, 0] = hxx * i2; hess[p, 1, 1] = hyy * i2; hess[p, 2, 2] = hzz * i2
            hess[p, 0, 1] = hess[p, 1, 0] = hxy * i2
            hess[p, 0, 2] = hess[p, 2, 0] = hxz * i2
            hess[p, 1, 2] = hess[p, 2, 1] = hyz * i2
    return phi, grad, hess, ok

"""Compiled CasADi forward model evaluated in batches, and its roll Jacobian.

The rounding, polishing and exact stages evaluate the shape of many count / roll
vectors at once. The forward kernel is built once per segment count n from
:func:`plancore.kinematics.forward_points_bend_vectors` on SX symbols (no second copy of
the kinematics), expanded, and mapped over a batch with the feeds and the bend per pinch
shared. Maps are cached per power-of-two batch size; batches are padded.

The Jacobian in the rolls follows from the geometry of the chain: turning roll phi_k by
eps conjugates B_k by Rz(eps), which turns everything distal of joint p_(k+1) about the
incoming direction d_(k+1) and back about the outgoing direction d_k, so
``d p_j / d phi_k = (d_(k+1) - d_k) x (p_j - p_(k+1))`` for the points distal of the joint
(d_(n+1) is the shaft, +z) and 0 elsewhere. It needs only the points, so one batched
forward evaluation gives residuals and Jacobian (tested against CasADi's AD).

Residual convention (shared with the NLP): ``r = (P - W) / sqrt(n)`` over all n+1
points, so ``|r|^2`` is the mean squared point deviation of model.md (the base term is
zero whenever the target's base sits at the origin, as in ``align="base"``).
"""

from __future__ import annotations

import functools
from typing import Any

import casadi as ca
import numpy as np

from ..kinematics import forward_points_bend_vectors

_MIN_BUCKET = 4
_MAX_BUCKET = 4096


def _bucket(k: int) -> int:
    """Batch size to pad ``k`` to: a multiple of 4 up to 64, then a power of two."""
    if k <= 64:
        return max(_MIN_BUCKET, -(-k // 4) * 4)
    return 1 << (k - 1).bit_length()


class Kernels:
    """Batched shapes, residuals, roll Jacobians and costs for ``n`` segments.

    Per instance: rolls ``phi`` (n,) rad and counts ``m`` (n,) pinches (real valued, so
    relaxed counts work too). Shared: bend per pinch (rad) and feeds (n,) mm.
    """

    def __init__(self, n: int) -> None:
        self.n = n
        phi, m = ca.SX.sym("phi", n), ca.SX.sym("m", n)
        theta, feeds = ca.SX.sym("theta"), ca.SX.sym("feeds", n)
        u = ca.horzcat(m * ca.cos(phi), m * ca.sin(phi))
        points = forward_points_bend_vectors(u, theta, feeds)
        # row-major flattening: [x0, y0, z0, x1, ...] with point 0 the base
        flat = ca.vec(points.T)
        self._points = ca.Function("points", [phi, m, theta, feeds], [flat])
        # one instance: shape with its Jacobians in the rolls and in the counts (AD)
        self._linear = ca.Function("linear", [phi, m, theta, feeds],
                                   [flat, ca.jacobian(flat, phi), ca.jacobian(flat, m)])
        self._maps: dict[int, ca.Function] = {}
        # mask[i, j]: point j (base first) lies distal of joint i (the base of chord i)
        # column c (segment c + 1) moves the points distal of its joint, base-first
        # index n - 1 - c: the points with index > n - 1 - c
        cols = np.arange(n)[:, None]
        self._distal_cols = (np.arange(n + 1)[None, :] > n - 1 - cols).astype(float)[
            None, :, :, None]

    def _mapped(self, size: int) -> ca.Function:
        if size not in self._maps:
            # inputs 2, 3 (theta, feeds) are shared by every instance
            self._maps[size] = self._points.map(f"points_{size}", "serial", size, [2, 3], [])
        return self._maps[size]

    def points(self, phi: np.ndarray, m: np.ndarray, theta: float,
               feeds: np.ndarray) -> np.ndarray:
        """Shapes of a batch.

        Parameters
        ----------
        phi, m : (K, n) float (rad, pinches)
        theta : float, rad per pinch
        feeds : (n,) float, mm

        Returns
        -------
        (K, n+1, 3) float, mm, base first.
        """
        n, k = self.n, phi.shape[0]
        out = np.empty((k, n + 1, 3))
        feeds = np.asarray(feeds, dtype=float)
        for start in range(0, k, _MAX_BUCKET):
            stop = min(k, start + _MAX_BUCKET)
            size = _bucket(stop - start)
            a, b = phi[start:stop], m[start:stop]
            if size != stop - start:
                pad = size - (stop - start)
                a = np.concatenate([a, np.zeros((pad, n))])
                b = np.concatenate([b, np.zeros((pad, n))])
            res = self._mapped(size)(a.T, b.T, theta, feeds).full()
            out[start:stop] = res.T[: stop - start].reshape(-1, n + 1, 3)
        return out

    def linearise(self, phi: np.ndarray, m: np.ndarray, theta: float, feeds: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Shape of one instance and its Jacobians in rolls and counts (CasADi AD).

        Returns
        -------
        points : (3(n+1),) float, mm, row-major (x0, y0, z0, x1, ...)
        d_phi : (3(n+1), n) float, mm / rad
        d_m : (3(n+1), n) float, mm / pinch
        """
        p, jp, jm = self._linear(phi, m, theta, np.asarray(feeds, dtype=float))
        return p.full().ravel(), jp.full(), jm.full()

    def roll_jacobian(self, points: np.ndarray, feeds: np.ndarray) -> np.ndarray:
        """d points / d rolls from the points themselves.

        Parameters
        ----------
        points : (K, n+1, 3) float, mm, base first
        feeds : (n,) float, mm

        Returns
        -------
        (K, n+1, 3, n) float, mm / rad; column k-1 is roll phi_k (segment 1 first).
        """
        n = self.n
        chords = points[:, 1:] - points[:, :-1]  # chord i runs from point i to i + 1
        # chord i is segment n - i; feeds are indexed by segment
        d_out = chords / np.asarray(feeds, dtype=float)[::-1][None, :, None]
        omega = -d_out
        omega[:, 0, 2] += 1.0  # incoming direction of joint 0 is the shaft, +z
        omega[:, 1:] += d_out[:, :-1]
        # columns ordered by segment: joint i is column n - 1 - i
        w = omega[:, ::-1, None, :]  # (K, n cols, 1, 3)
        base = points[:, n - 1::-1, None, :]  # joint point of each column, (K, n, 1, 3)
        rel = points[:, None, :, :] - base  # (K, n cols, n+1, 3)
        jac = np.empty_like(rel)
        jac[..., 0] = w[..., 1] * rel[..., 2] - w[..., 2] * rel[..., 1]
        jac[..., 1] = w[..., 2] * rel[..., 0] - w[..., 0] * rel[..., 2]
        jac[..., 2] = w[..., 0] * rel[..., 1] - w[..., 1] * rel[..., 0]
        jac *= self._distal_cols
        return jac.transpose(0, 2, 3, 1)

    def residual_jacobian(self, phi: np.ndarray, m: np.ndarray, theta: float,
                          feeds: np.ndarray, target: np.ndarray, lumen: Any = None
                          ) -> tuple[np.ndarray, np.ndarray]:
        """Residuals ``(P - W) / sqrt(n)`` and their Jacobian in the rolls.

        With ``lumen`` (a :class:`._lumen.LumenPenalty`) its penalty residuals are
        appended after the point residuals.

        Parameters
        ----------
        phi, m : (K, n) float (rad, pinches)
        theta : float, rad per pinch
        feeds : (n,) float, mm
        target : (n+1, 3) float, mm

        Returns
        -------
        r : (K, 3(n+1)) float, mm
        J : (K, 3(n+1), n) float, mm / rad
        """
        pts = self.points(phi, m, theta, feeds)
        scale = 1.0 / np.sqrt(self.n)
        r = (pts - np.asarray(target)[None]).reshape(pts.shape[0], -1) * scale
        d_pts = self.roll_jacobian(pts, feeds)
        jac = d_pts.reshape(pts.shape[0], -1, self.n) * scale
        if lumen is not None:
            rl, jl = lumen.residual_jacobian(pts, d_pts)
            r, jac = np.concatenate([r, rl], axis=1), np.concatenate([jac, jl], axis=1)
        return r, jac

    def cost(self, phi: np.ndarray, m: np.ndarray, theta: float, feeds: np.ndarray,
             target: np.ndarray, lumen: Any = None) -> np.ndarray:
        """Mean squared point deviation, mm^2, of each instance; (K, n) -> (K,).

        With ``lumen`` (a :class:`._lumen.LumenPenalty`) its penalty is added.
        """
        pts = self.points(phi, m, theta, feeds)
        d = pts - np.asarray(target)[None]
        out = np.einsum("kij,kij->k", d, d) / self.n
        if lumen is not None:
            out = out + lumen.cost(pts)
        return out


@functools.lru_cache(maxsize=32)
def kernels_for(n: int) -> Kernels:
    """The shared, lazily built :class:`Kernels` for ``n`` segments."""
    return Kernels(n)

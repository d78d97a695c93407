"""Batched forward model with Jacobians in the rolls and the (real) counts, in numpy.

The count search evaluates many partial plans at once: some segments with integer
counts and polished rolls, the others still relaxed (a real bend magnitude and a roll).
This module gives, for a batch of (rolls, magnitudes), the points of the chain and the
Jacobian of the points in both, from the chain's geometry (model.md):

- turning roll phi_k by eps turns everything distal of joint p_(k+1) about the incoming
  direction d_(k+1) and back about the outgoing direction d_k, so
  ``d p_j / d phi_k = (d_(k+1) - d_k) x (p_j - p_(k+1))``;
- bending segment k by d theta rotates everything distal of (and including) p_k about
  the world bend axis ``a_k = R_(k+1) (cos phi_k, sin phi_k, 0)`` through p_(k+1), so
  ``d p_j / d m_k = theta (a_k x (p_j - p_(k+1)))``.

Both are tested against finite differences and against the CasADi kernels. One loop
over the n segments of (K, 3, 3) products: cheaper than a mapped CasADi call for the
batch sizes of the search (tens to thousands of instances).
"""

from __future__ import annotations

import numpy as np


def chain(phi: np.ndarray, m: np.ndarray, theta: float, feeds: np.ndarray, *,
          frames: bool = False) -> tuple[np.ndarray, np.ndarray | None]:
    """Points of a batch of chains, optionally with the orientation of every segment.

    Parameters
    ----------
    phi, m : (K, n) float (rad, pinches), index 0 = segment 1 (distal)
    theta : float, rad per pinch
    feeds : (n,) or (K, n) float, mm, per segment
    frames : bool
        Also return the orientations.

    Returns
    -------
    points : (K, n+1, 3) float, mm, base first (row 0 = p_(n+1) = 0, row n = tip)
    rot : (K, n+1, 3, 3) float or None
        ``rot[:, 0]`` is the shaft (identity) and ``rot[:, i]`` the orientation R of the
        i-th segment from the base (the segment from row i - 1 to row i); the bend of
        segment i + 1 from the base is applied in the frame ``rot[:, i]``.
    """
    k, n = phi.shape
    a = m * theta
    c, s = np.cos(phi), np.sin(phi)
    ca, sa = np.cos(a), np.sin(a)
    one = 1.0 - ca
    bend = np.empty((k, n, 3, 3))
    bend[..., 0, 0] = ca + c * c * one
    bend[..., 0, 1] = c * s * one
    bend[..., 0, 2] = s * sa
    bend[..., 1, 0] = c * s * one
    bend[..., 1, 1] = ca + s * s * one
    bend[..., 1, 2] = -c * sa
    bend[..., 2, 0] = -s * sa
    bend[..., 2, 1] = c * sa
    bend[..., 2, 2] = ca
    f = np.broadcast_to(np.asarray(feeds, dtype=float), (k, n))
    pts = np.zeros((k, n + 1, 3))
    rot = np.empty((k, n + 1, 3, 3)) if frames else None
    if frames:
        rot[:, 0] = np.eye(3)
    r = bend[:, n - 1]
    for i in range(n):  # base first: segment n - i, index n - 1 - i
        seg = n - 1 - i
        if i > 0:
            r = np.matmul(r, bend[:, seg])
        if frames:
            rot[:, i + 1] = r
        pts[:, i + 1] = pts[:, i] + f[:, seg, None] * r[:, :, 2]
    return pts, rot


def chain_jacobian(phi: np.ndarray, m: np.ndarray, theta: float, feeds: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points and their Jacobians in the rolls and the magnitudes.

    Parameters
    ----------
    phi, m : (K, n) float (rad, pinches)
    theta : float, rad per pinch
    feeds : (n,) or (K, n) float, mm

    Returns
    -------
    points : (K, n+1, 3) float, mm, base first
    d_phi : (K, n+1, 3, n) float, mm / rad (column k-1 = segment k)
    d_m : (K, n+1, 3, n) float, mm / pinch
    """
    k, n = phi.shape
    pts, rot = chain(phi, m, theta, feeds, frames=True)
    # directions: d_in of the segment at base-first position i is rot[:, i][:, :, 2]
    d = rot[..., 2]  # (K, n+1, 3): row 0 the shaft, row i the i-th segment from the base
    # columns by segment index (0 = distal): base-first position of segment index c is
    # i = n - 1 - c; its joint (proximal end) is row i, its incoming frame rot[:, i]
    pos = np.arange(n)[::-1]  # pos[c] = n - 1 - c
    w_roll = d[:, pos] - d[:, pos + 1]  # (K, n, 3)
    axis_local = np.stack([np.cos(phi), np.sin(phi), np.zeros_like(phi)], axis=-1)
    w_bend = theta * np.matmul(rot[:, pos], axis_local[..., None])[..., 0]
    joint = pts[:, pos]  # (K, n, 3)
    rel = pts[:, None, :, :] - joint[:, :, None, :]  # (K, n cols, n+1, 3)
    distal = (np.arange(n + 1)[None, :] > pos[:, None])[None, :, :, None]
    jp = _cross(w_roll[:, :, None, :], rel) * distal
    jm = _cross(w_bend[:, :, None, :], rel) * distal
    return pts, jp.transpose(0, 2, 3, 1), jm.transpose(0, 2, 3, 1)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product over the last axis (3) with broadcasting, without np.cross's
    axis bookkeeping (it dominates at these sizes)."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out

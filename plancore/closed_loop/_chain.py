"""Batched chain formula that also returns the orientation at the proximal end.

The closed loop splits the tip at the bend point: the distal part (segments already
bent) is a rigid polyline ``D`` in the frame of the still-straight wire, the proximal
part (segments still to bend) is a chain whose orientation ``R_(j+1)`` carries ``D``:
``p_k = p_(j+1) + R_(j+1) D_k`` (model.md: ``R_k = B_n ... B_(j+1) B_j ... B_k``).
"""

from __future__ import annotations

import numpy as np

from ..paper_validation._batch import bend_matrices


def chain_with_orientation(rolls: np.ndarray, bends: np.ndarray,
                           feeds: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Chain formula for a batch, with the orientation after the last (most distal) segment.

    Parameters
    ----------
    rolls, bends : (B, r) float, rad, the most distal of the r segments first
    feeds : (r,) or (B, r) float, mm

    Returns
    -------
    points : (B, r+1, 3) float, mm, base first
    orientation : (B, 3, 3) float, the product of the r bends, proximal first
    """
    rolls = np.asarray(rolls, dtype=float)
    bends = np.asarray(bends, dtype=float)
    n_b, r = bends.shape
    feeds = np.asarray(feeds, dtype=float)
    per_row = feeds.ndim == 2
    points = np.zeros((n_b, r + 1, 3))
    if r == 0:
        return points, np.repeat(np.eye(3)[None], n_b, axis=0)
    mats = bend_matrices(rolls, bends)
    orientation = mats[:, r - 1]
    for row, k in enumerate(range(r - 1, -1, -1), start=1):
        if row > 1:
            orientation = orientation @ mats[:, k]
        step = feeds[:, k, None] if per_row else feeds[k]
        points[:, row] = points[:, row - 1] + step * orientation[:, :, 2]
    return points, orientation


def compose(rolls: np.ndarray, bends: np.ndarray, feeds: np.ndarray,
            distal: np.ndarray) -> np.ndarray:
    """Whole tip: the proximal chain of the remaining segments carrying the bent part.

    Parameters
    ----------
    rolls, bends : (B, r) float, rad, remaining segments j+1..n (segment j+1 first)
    feeds : (r,) float, mm
    distal : (j+1, 3) or (B, j+1, 3) float, mm, the bent part in the straight wire's
        frame, row 0 the bend point (origin), last row the tip

    Returns
    -------
    (B, n+1, 3) float, mm, base first
    """
    prox, orient = chain_with_orientation(rolls, bends, feeds)
    d = np.asarray(distal, dtype=float)
    if d.ndim == 2:
        moved = np.einsum("bij,kj->bki", orient, d[1:])
    else:
        moved = np.einsum("bij,bkj->bki", orient, d[:, 1:])
    return np.concatenate([prox, prox[:, -1:, :] + moved], axis=1)


def rot_z(angle: np.ndarray | float) -> np.ndarray:
    """Rotations about z, (...,) rad -> (..., 3, 3)."""
    a = np.asarray(angle, dtype=float)
    c, s = np.cos(a), np.sin(a)
    out = np.zeros(a.shape + (3, 3))
    out[..., 0, 0], out[..., 0, 1] = c, -s
    out[..., 1, 0], out[..., 1, 1] = s, c
    out[..., 2, 2] = 1.0
    return out

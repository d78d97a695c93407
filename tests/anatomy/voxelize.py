"""Test helper: voxelise a closed surface onto an arbitrary (oblique, anisotropic) grid.

Independent of the code under test: for every voxel column along k the surface's
crossings are found by rasterising each triangle over the integer (i, j) lattice in index
space, and the crossings' orientations are summed along k (a winding number per voxel).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


def oblique_grid(lo: np.ndarray, hi: np.ndarray, spacing_mm: tuple[float, float, float],
                 angles_deg: tuple[float, float, float], margin_mm: float = 1.5
                 ) -> tuple[np.ndarray, tuple[int, int, int]]:
    """``ijk -> world`` (4, 4) of a rotated grid covering the box [lo, hi] (mm), and its shape."""
    R = Rotation.from_euler("xyz", angles_deg, degrees=True).as_matrix()
    corners = np.array([[x, y, z] for x in (lo[0] - margin_mm, hi[0] + margin_mm)
                        for y in (lo[1] - margin_mm, hi[1] + margin_mm)
                        for z in (lo[2] - margin_mm, hi[2] + margin_mm)])
    local = corners @ R  # coordinates along the grid's axes
    o = local.min(axis=0)
    shape = tuple(int(n) for n in np.ceil((local.max(axis=0) - o) / spacing_mm) + 1)
    A = np.eye(4)
    A[:3, :3] = R @ np.diag(spacing_mm)
    A[:3, 3] = R @ o
    return A, shape


def voxelize(vertices: np.ndarray, faces: np.ndarray, ijk_to_world: np.ndarray,
             shape: tuple[int, int, int]) -> np.ndarray:
    """(i, j, k) bool: voxel centres inside the closed, consistently wound surface."""
    inv = np.linalg.inv(ijk_to_world)
    q = vertices @ inv[:3, :3].T + inv[:3, 3]
    tri = q[faces]
    lo = np.ceil(tri[:, :, :2].min(axis=1)).astype(int)
    hi = np.floor(tri[:, :, :2].max(axis=1)).astype(int)
    n = np.clip(hi - lo + 1, 0, None)
    counts = n[:, 0] * n[:, 1]
    t = np.repeat(np.arange(len(faces)), counts)
    local = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
    ii = lo[t, 0] + local // n[t, 1]
    jj = lo[t, 1] + local % n[t, 1]
    a, b, c = tri[t, 0], tri[t, 1], tri[t, 2]

    def edge(p, r):
        return (r[:, 0] - p[:, 0]) * (jj - p[:, 1]) - (r[:, 1] - p[:, 1]) * (ii - p[:, 0])

    w0, w1, w2 = edge(b, c), edge(c, a), edge(a, b)
    inside = ((w0 > 0) & (w1 > 0) & (w2 > 0)) | ((w0 < 0) & (w1 < 0) & (w2 < 0))
    w0, w1, w2 = w0[inside], w1[inside], w2[inside]
    area = w0 + w1 + w2
    k_hit = (w0 * a[inside, 2] + w1 * b[inside, 2] + w2 * c[inside, 2]) / area
    delta = np.zeros(shape, dtype=np.int16)
    kk = np.clip(np.ceil(k_hit).astype(int), 0, shape[2] - 1)
    np.add.at(delta, (ii[inside], jj[inside], kk), np.sign(area).astype(np.int16))
    return np.cumsum(delta, axis=2, dtype=np.int16) != 0

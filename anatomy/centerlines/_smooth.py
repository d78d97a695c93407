"""Resampling, light smoothing, and the inscribed-sphere radius of centerline points."""

from __future__ import annotations

import igl
import numpy as np
from scipy.ndimage import gaussian_filter1d

# fine step used while smoothing, as a fraction of the smoothing width
_FINE_STEP_OF_SIGMA = 0.1


def arc_length(points: np.ndarray) -> np.ndarray:
    """Cumulative arc length, (m, 3) mm -> (m,) mm from 0."""
    if len(points) < 2:
        return np.zeros(len(points))
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])


def drop_repeats(points: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """Remove consecutive points closer than ``tol`` mm (keeps first and last)."""
    if len(points) < 2:
        return points
    keep = np.ones(len(points), dtype=bool)
    keep[1:] = np.linalg.norm(np.diff(points, axis=0), axis=1) > tol
    keep[-1] = True
    out = points[keep]
    if len(out) >= 2 and np.linalg.norm(out[-1] - out[-2]) <= tol:
        out = np.delete(out, -2, axis=0)
    return out


def resample(points: np.ndarray, step: float, values: np.ndarray | None = None
             ) -> tuple[np.ndarray, np.ndarray | None]:
    """Resample a polyline at (nearly) equal steps of at most ``step`` mm, ends kept.

    Returns
    -------
    points : (q, 3) float, mm; values : (q,) linearly interpolated, or None
    """
    s = arc_length(points)
    total = float(s[-1])
    if total <= 0:
        return points[[0, -1]], None if values is None else values[[0, -1]]
    n = max(int(np.ceil(total / step)), 1)
    q = np.linspace(0.0, total, n + 1)
    out = np.stack([np.interp(q, s, points[:, k]) for k in range(3)], axis=1)
    return out, None if values is None else np.interp(q, s, values)


def smooth_pinned(points: np.ndarray, sigma: float) -> np.ndarray:
    """Gaussian smoothing along arc length with both ends kept in place.

    The displacement is blended in over ``3 sigma`` from each end, so that branches
    still meet at their junction nodes. ``sigma`` in mm.
    """
    if sigma <= 0 or len(points) < 3:
        return points.copy()
    fine, _ = resample(points, _FINE_STEP_OF_SIGMA * sigma)
    s = arc_length(fine)
    h = s[1] - s[0] if len(s) > 1 else 1.0
    sm = gaussian_filter1d(fine, sigma / h, axis=0, mode="nearest")
    ramp = np.clip(np.minimum(s, s[-1] - s) / (3.0 * sigma), 0.0, 1.0)[:, None]
    return fine + ramp * (sm - fine)


def surface_distance(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Distance (q,) mm and closest surface point (q, 3) from each point to the triangles."""
    sq, _, closest = igl.point_mesh_squared_distance(
        np.ascontiguousarray(points, dtype=float), np.ascontiguousarray(vertices, dtype=float),
        np.ascontiguousarray(faces, dtype=np.int64))
    return np.sqrt(np.maximum(sq, 0.0)), closest

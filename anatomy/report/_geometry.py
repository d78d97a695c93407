"""Geometry for the 3D report and the 3D Slicer files: a wire as a tube surface, dense
resampling, and a decimated copy of a vessel surface (pure numpy, no plotting)."""

from __future__ import annotations

import numpy as np

# the report's vessel surface is decimated to at most this many triangles (file size)
REPORT_MAX_FACES = 40_000


def resample_polyline(points: np.ndarray, step_mm: float) -> np.ndarray:
    """A polyline (m, 3) mm resampled at equal arc steps of at most ``step_mm``, ends kept."""
    p = np.asarray(points, dtype=float)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    if s[-1] <= 0:
        return p[[0, -1]]
    q = np.linspace(0.0, s[-1], max(int(np.ceil(s[-1] / step_mm)), 1) + 1)
    return np.stack([np.interp(q, s, p[:, k]) for k in range(3)], axis=1)


def tube_surface(points: np.ndarray, radius_mm: float, n_around: int = 16
                 ) -> tuple[np.ndarray, np.ndarray]:
    """A closed tube of constant radius around a polyline, with parallel-transport rings.

    Parameters
    ----------
    points : (m, 3) float, mm, m >= 2 distinct points
    radius_mm : tube radius, mm
    n_around : vertices per ring

    Returns
    -------
    vertices : (m * n_around + 2, 3) float, mm; ring k = rows k*n_around ... (then the two
        end-cap centres)
    faces : (f, 3) int, outward wound
    """
    p = np.asarray(points, dtype=float)
    t = np.gradient(p, axis=0)
    t /= np.maximum(np.linalg.norm(t, axis=1, keepdims=True), 1e-12)
    helper = np.eye(3)[int(np.argmin(np.abs(t[0])))]
    u = np.cross(t[0], helper)
    u /= np.linalg.norm(u)
    us = [u]
    for k in range(1, len(p)):
        # parallel transport: remove the new tangent's component, renormalise
        u = us[-1] - (us[-1] @ t[k]) * t[k]
        u /= max(np.linalg.norm(u), 1e-12)
        us.append(u)
    U = np.array(us)
    V = np.cross(t, U)
    ang = 2.0 * np.pi * np.arange(n_around) / n_around
    ring = (np.cos(ang)[None, :, None] * U[:, None, :] + np.sin(ang)[None, :, None] * V[:, None, :])
    verts = (p[:, None, :] + radius_mm * ring).reshape(-1, 3)
    m = len(p)
    faces = []
    for k in range(m - 1):
        a = k * n_around + np.arange(n_around)
        b = k * n_around + (np.arange(n_around) + 1) % n_around
        faces += [np.stack([a, b, b + n_around], axis=1), np.stack([a, b + n_around, a + n_around],
                                                                   axis=1)]
    c0, c1 = m * n_around, m * n_around + 1
    first = np.arange(n_around)
    last = (m - 1) * n_around + np.arange(n_around)
    faces.append(np.stack([np.full(n_around, c0), np.roll(first, -1), first], axis=1))
    faces.append(np.stack([np.full(n_around, c1), last, np.roll(last, -1)], axis=1))
    verts = np.vstack([verts, p[0], p[-1]])
    return verts, np.vstack(faces).astype(np.int64)


def decimated(vertices: np.ndarray, faces: np.ndarray, max_faces: int = REPORT_MAX_FACES
              ) -> tuple[np.ndarray, np.ndarray]:
    """The surface with at most ``max_faces`` triangles (quadric decimation), else as is."""
    if len(faces) <= max_faces:
        return np.asarray(vertices, dtype=float), np.asarray(faces, dtype=np.int64)
    import fast_simplification  # noqa: PLC0415

    v, f = fast_simplification.simplify(np.ascontiguousarray(vertices, dtype=np.float64),
                                        np.ascontiguousarray(faces, dtype=np.int64),
                                        target_reduction=1.0 - max_faces / len(faces))
    return np.asarray(v, dtype=float), np.asarray(f, dtype=np.int64)

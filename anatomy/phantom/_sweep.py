"""Closed triangle tubes swept along exact curves, and spheres, for the boolean union."""

from __future__ import annotations

import numpy as np

from ._layout import Vessel

# triangle edge around the tube (mm), clipped to the ring counts below
TARGET_EDGE_MM = 0.75
MIN_AROUND, MAX_AROUND = 14, 20
# ring spacing along the tube, as a multiple of the edge around
ASPECT = 1.3


def ring_count(radius: float) -> int:
    """Vertices per cross-section ring for a tube of ``radius`` mm."""
    return int(np.clip(round(2 * np.pi * radius / TARGET_EDGE_MM), MIN_AROUND, MAX_AROUND))


def ring_stations(vessel: Vessel, n_around: int) -> np.ndarray:
    """Arc lengths (k,) mm of the rings: finer where the curve bends (outer wall stretch)."""
    L = vessel.curve.length
    s, out = 0.0, [0.0]
    while s < L:
        r = float(vessel.radius(s))
        h = ASPECT * 2 * np.pi * r / n_around
        h /= 1.0 + r * float(vessel.curve.curvature(s))
        s = min(s + h, L)
        out.append(s)
    st = np.array(out)
    if len(st) > 2 and st[-1] - st[-2] < 0.3 * (st[-2] - st[-3]):
        st = np.delete(st, -2)
    return st


def _frames(tangents: np.ndarray) -> np.ndarray:
    """Rotation-minimizing normals (k, 3) along unit tangents (double reflection)."""
    t0 = tangents[0]
    helper = np.array([0.0, 0.0, 1.0]) if abs(t0[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    n = np.cross(t0, helper)
    n /= np.linalg.norm(n)
    out = [n]
    for t in tangents[1:]:
        # project the previous normal onto the new normal plane (fine stations: accurate)
        m = out[-1] - (out[-1] @ t) * t
        out.append(m / np.linalg.norm(m))
    return np.array(out)


def sweep_tube(vessel: Vessel) -> tuple[np.ndarray, np.ndarray, list[tuple[np.ndarray,
                                                                                np.ndarray,
                                                                                float]]]:
    """Closed tube around ``vessel``: vertices (v, 3) mm, outward faces (f, 3), and its two
    end discs as (centre, outward normal, radius)."""
    r_mid = float(np.median(vessel.radius(np.linspace(0, vessel.curve.length, 50))))
    n_around = ring_count(r_mid)
    st = ring_stations(vessel, n_around)
    c = vessel.curve.point(st)
    t = vessel.curve.tangent(st)
    nrm = _frames(t)
    bin_ = np.cross(t, nrm)
    r = vessel.radius(st)
    k, m = len(st), n_around
    theta = 2 * np.pi * np.arange(m) / m
    verts = np.empty((k * m + 2, 3))
    for i in range(k):
        th = theta + (np.pi / m) * (i % 2)  # staggered rings: better triangles
        verts[i * m:(i + 1) * m] = (c[i] + r[i] * (np.cos(th)[:, None] * nrm[i]
                                                    + np.sin(th)[:, None] * bin_[i]))
    verts[k * m] = c[0]
    verts[k * m + 1] = c[-1]
    faces = []
    j = np.arange(m)
    jn = (j + 1) % m
    for i in range(k - 1):
        a, b = i * m + j, (i + 1) * m + j
        an, bn = i * m + jn, (i + 1) * m + jn
        if i % 2 == 0:  # ring i+1 is rotated forward by half a step
            faces.append(np.stack([a, an, b], axis=1))
            faces.append(np.stack([an, bn, b], axis=1))
        else:
            faces.append(np.stack([a, bn, b], axis=1))
            faces.append(np.stack([a, an, bn], axis=1))
    s0, s1 = k * m, k * m + 1
    faces.append(np.stack([np.full(m, s0), jn, j], axis=1))
    last = (k - 1) * m
    faces.append(np.stack([np.full(m, s1), last + j, last + jn], axis=1))
    ends = [(c[0], -t[0], float(r[0])), (c[-1], t[-1], float(r[-1]))]
    return verts, np.vstack(faces).astype(np.int64), ends


def sphere(centre: np.ndarray, radius: float, subdivisions: int = 3) -> tuple[np.ndarray,
                                                                               np.ndarray]:
    """Icosphere vertices (v, 3) mm and outward faces (f, 3)."""
    import trimesh  # noqa: PLC0415

    s = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    return np.asarray(s.vertices) + np.asarray(centre), np.asarray(s.faces, dtype=np.int64)

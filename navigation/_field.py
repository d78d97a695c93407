"""The vessel as a signed distance field on a voxel grid, cropped to where the wire can go.

Sign convention: ``phi > 0`` inside the lumen (the distance to the wall), ``phi < 0`` in the
wall. Two sources:

- :func:`field_from_mesh`: the distance to the vessel surface, signed by the generalized
  (fast) winding number (libigl), which is robust on meshes with open vessel ends, holes and
  non-manifold edges, where a ray or pseudonormal sign is not;
- :func:`field_from_tubes`: the union of the inscribed spheres along centerlines
  (``max_i r_i - |x - c_i|``), exact inside a tube of that radius, cheap; the screening model.

Only voxels within the band ``1.5 r + 1 mm`` of a reachable centerline sample are computed;
the others hold ``-OUTSIDE_MM`` (deep in the wall), as do values clamped below it, so the
field is continuous where the wire can be.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from ._bspline import evaluate_field

DEFAULT_SPACING_MM = 0.2
OUTSIDE_MM = 1.0
_BAND_RADIUS_FACTOR = 1.5
_BAND_MARGIN_MM = 1.0
_MAX_VOXELS = 60_000_000
_MASK_STEP_MM = 0.5


@dataclass(frozen=True)
class FieldSample:
    """The field at points: ``phi`` (m,) mm, ``grad`` (m, 3), ``hess`` (m, 3, 3) per mm,
    ``in_grid`` (m,) bool (False: outside the cropped region)."""

    phi: np.ndarray
    grad: np.ndarray
    hess: np.ndarray
    in_grid: np.ndarray


@dataclass(frozen=True)
class DistanceField:
    """Signed distance to the vessel wall on a regular grid (positive inside the lumen).

    Attributes
    ----------
    values : (nx, ny, nz) float64, mm
    origin : (3,) float64, mm, position of ``values[0, 0, 0]``
    spacing_mm : grid step, mm
    source : "mesh" or "centerlines"
    stats : build statistics (voxels computed, CPU and wall seconds)
    """

    values: np.ndarray
    origin: np.ndarray
    spacing_mm: float
    source: str
    stats: dict = field(default_factory=dict)
    outside_mm: float = -OUTSIDE_MM

    @classmethod
    def free_space(cls) -> DistanceField:
        """A field with no wall anywhere (for tests of the rod alone)."""
        return cls(np.full((4, 4, 4), 1e6), np.zeros(3), 1.0, "free space", {}, 1e6)

    def sample(self, points: np.ndarray, hessian: bool = True) -> FieldSample:
        """The field at ``points`` (m, 3) mm (C2 cubic B-spline)."""
        pts = np.ascontiguousarray(np.asarray(points, dtype=float).reshape(-1, 3))
        phi, grad, hess, ok = evaluate_field(self.values, self.origin, self.spacing_mm,
                                             self.outside_mm, pts, hessian)
        return FieldSample(phi, grad, hess, ok)

    def phi(self, points: np.ndarray) -> np.ndarray:
        """Signed distance (m,) mm at ``points`` (m, 3)."""
        return self.sample(points, hessian=False).phi


def _band_grid(centres: np.ndarray, radii: np.ndarray, spacing: float
               ) -> tuple[np.ndarray, tuple[int, int, int], np.ndarray]:
    """Grid origin and shape around the samples' bands, and the band mask."""
    reach = _BAND_RADIUS_FACTOR * radii + _BAND_MARGIN_MM
    lo = (centres - reach[:, None]).min(axis=0) - 3 * spacing
    hi = (centres + reach[:, None]).max(axis=0) + 3 * spacing
    shape = tuple(int(np.ceil((hi[k] - lo[k]) / spacing)) + 1 for k in range(3))
    if np.prod(shape, dtype=float) > _MAX_VOXELS:
        raise ValueError(f"the reachable region needs a {shape} voxel grid at {spacing} mm; "
                         "use a coarser spacing or a shorter reach")
    mask = np.zeros(shape, dtype=bool)
    for c, r in zip(centres, reach, strict=True):
        i0 = np.maximum(np.floor((c - r - lo) / spacing).astype(int), 0)
        i1 = np.minimum(np.ceil((c + r - lo) / spacing).astype(int) + 1, shape)
        gx, gy, gz = (lo[k] + spacing * np.arange(i0[k], i1[k]) for k in range(3))
        d2 = ((gx[:, None, None] - c[0]) ** 2 + (gy[None, :, None] - c[1]) ** 2
              + (gz[None, None, :] - c[2]) ** 2)
        mask[i0[0]:i1[0], i0[1]:i1[1], i0[2]:i1[2]] |= d2 <= r * r
    return lo, shape, mask


def _densify(centres: np.ndarray, radii: np.ndarray, lines: list[np.ndarray] | None,
             step: float) -> tuple[np.ndarray, np.ndarray]:
    """Centerline samples at most ``step`` apart along each line (index arrays)."""
    if lines is None:
        return centres, radii
    out_c, out_r = [], []
    for idx in lines:
        c, r = centres[idx], radii[idx]
        for a in range(len(idx) - 1):
            n = max(int(np.ceil(np.linalg.norm(c[a + 1] - c[a]) / step)), 1)
            t = np.arange(n)[:, None] / n
            out_c.append(c[a] + t * (c[a + 1] - c[a]))
            out_r.append(r[a] + t[:, 0] * (r[a + 1] - r[a]))
        out_c.append(c[-1:]), out_r.append(r[-1:])
    return np.vstack(out_c), np.concatenate(out_r)


def _finish(values: np.ndarray, lo: np.ndarray, spacing: float, source: str,
            t0: tuple[float, float], n_band: int) -> DistanceField:
    np.maximum(values, -OUTSIDE_MM, out=values)
    stats = {"voxels": int(values.size), "voxels_computed": int(n_band),
             "cpu_s": round(time.process_time() - t0[0], 3),
             "wall_s": round(time.perf_counter() - t0[1], 3), "spacing_mm": spacing}
    return DistanceField(values, lo.astype(float), float(spacing), source, stats)


def field_from_tubes(centres: np.ndarray, radii: np.ndarray,
                     lines: list[np.ndarray] | None = None,
                     spacing_mm: float = DEFAULT_SPACING_MM) -> DistanceField:
    """The union-of-inscribed-spheres field of centerline samples.

    Parameters
    ----------
    centres : (m, 3) float, mm, centerline samples; radii : (m,) float, mm
    lines : index arrays into ``centres`` of consecutive samples (each a polyline): the
        samples are densified to ``spacing_mm / 2`` along them so the tube is smooth
    spacing_mm : voxel size, mm
    """
    t0 = (time.process_time(), time.perf_counter())
    c, r = _densify(np.asarray(centres, float), np.asarray(radii, float), lines,
                    0.5 * spacing_mm)
    lo, shape, mask = _band_grid(*_densify(np.asarray(centres, float), np.asarray(radii, float),
                                           lines, _MASK_STEP_MM), spacing_mm)
    idx = np.argwhere(mask)
    pts = lo + spacing_mm * idx
    tree = cKDTree(c)
    k = min(16, len(c))
    d, j = tree.query(pts, k=k)
    d, j = d.reshape(len(pts), k), j.reshape(len(pts), k)
    vals = np.full(shape, -OUTSIDE_MM)
    vals[tuple(idx.T)] = np.max(r[j] - d, axis=1)
    return _finish(vals, lo, spacing_mm, "centerlines", t0, len(pts))


def field_from_mesh(vertices: np.ndarray, faces: np.ndarray, centres: np.ndarray,
                    radii: np.ndarray, lines: list[np.ndarray] | None = None,
                    spacing_mm: float = DEFAULT_SPACING_MM) -> DistanceField:
    """The signed distance to a vessel surface, in the band around the given centerlines.

    Parameters
    ----------
    vertices : (v, 3) float, mm; faces : (f, 3) int, the vessel surface (need not be closed)
    centres, radii, lines : the reachable centerline samples (as :func:`field_from_tubes`)
    spacing_mm : voxel size, mm

    The sign comes from the fast winding number; it is flipped as a whole when the surface's
    faces point into the lumen (the centerline samples must come out inside).
    """
    import igl  # noqa: PLC0415

    t0 = (time.process_time(), time.perf_counter())
    c, r = _densify(np.asarray(centres, float), np.asarray(radii, float), lines,
                    0.5 * spacing_mm)
    lo, shape, mask = _band_grid(*_densify(np.asarray(centres, float), np.asarray(radii, float),
                                           lines, _MASK_STEP_MM), spacing_mm)
    idx = np.argwhere(mask)
    pts = np.ascontiguousarray(lo + spacing_mm * idx)
    V = np.ascontiguousarray(vertices, dtype=float)
    F = np.ascontiguousarray(faces, dtype=np.int64)
    kind = igl.SIGNED_DISTANCE_TYPE_FAST_WINDING_NUMBER
    s, *_ = igl.signed_distance(pts, V, F, sign_type=kind)
    probe, *_ = igl.signed_distance(np.ascontiguousarray(c[:: max(len(c) // 200, 1)]), V, F,
                                    sign_type=kind)
    # igl: negative inside an outward-facing surface; phi is positive inside
    sign = -1.0 if np.median(probe) < 0 else 1.0
    vals = np.full(shape, -OUTSIDE_MM)
    vals[tuple(idx.T)] = sign * s
    return _finish(vals, lo, spacing_mm, "mesh", t0, len(pts))

"""The vessel as a signed distance field on a voxel grid, cropped to where the wire can go.

Sign convention: ``phi > 0`` inside the lumen (the distance to the wall), ``phi < 0`` in the
wall. Two sources:

- :func:`field_from_mesh`: the distance to the vessel surface, signed by the generalized
  (fast) winding number (libigl), which is robust on meshes with open vessel ends, holes and
  non-manifold edges, where a ray or pseudonormal sign is not;
- :func:`field_from_tubes`: the union of the inscribed spheres along centerlines
  (``max_i r_i - |x - c_i|``), exact inside a tube of that radius, cheap; the screening model.

The grid is block-sparse: only blocks of 4^3 voxels within ``1.3 r + 0.8 mm`` of a reachable
centerline sample are held and computed; elsewhere the field is ``-OUTSIDE_MM`` (deep in
the wall), as are values clamped below it, so the field is continuous where the wire can be.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from ._bspline import BLOCK, evaluate_field

DEFAULT_SPACING_MM = 0.25
OUTSIDE_MM = 1.0
_BAND_RADIUS_FACTOR = 1.3
_BAND_MARGIN_MM = 0.8
_MAX_VOXELS = 40_000_000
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
    """Signed distance to the vessel wall on a block-sparse regular grid (positive inside).

    Attributes
    ----------
    blocks : (nb, 4, 4, 4) float64, mm, the samples of the blocks near the reachable lumen
    table : (Bx, By, Bz) int64, block index per grid block, -1 where none is held
    origin : (3,) float64, mm, position of sample (0, 0, 0)
    spacing_mm : grid step, mm
    source : "mesh", "centerlines" or "free space"
    stats : build statistics (voxels computed, memory, CPU and wall seconds)
    outside_mm : the value where no block is held
    """

    blocks: np.ndarray
    table: np.ndarray
    origin: np.ndarray
    spacing_mm: float
    source: str
    stats: dict = field(default_factory=dict)
    outside_mm: float = -OUTSIDE_MM

    @classmethod
    def free_space(cls) -> DistanceField:
        """A field with no wall anywhere (for the rod alone)."""
        return cls(np.full((1, BLOCK, BLOCK, BLOCK), 1e6), np.zeros((1, 1, 1), np.int64),
                   np.zeros(3), 1.0, "free space", {}, 1e6)

    def sample(self, points: np.ndarray, hessian: bool = True) -> FieldSample:
        """The field at ``points`` (m, 3) mm (C2 cubic B-spline)."""
        pts = np.ascontiguousarray(np.asarray(points, dtype=float).reshape(-1, 3))
        phi, grad, hess, ok = evaluate_field(self.blocks, self.table, self.origin,
                                             self.spacing_mm, self.outside_mm, pts, hessian)
        return FieldSample(phi, grad, hess, ok)

    def phi(self, points: np.ndarray) -> np.ndarray:
        """Signed distance (m,) mm at ``points`` (m, 3)."""
        return self.sample(points, hessian=False).phi


def _band_blocks(centres: np.ndarray, radii: np.ndarray, spacing: float
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Grid origin, block table and the voxel indices (v, 3) of the blocks in the band."""
    reach = _BAND_RADIUS_FACTOR * radii + _BAND_MARGIN_MM
    lo = (centres - reach[:, None]).min(axis=0) - 3 * spacing
    hi = (centres + reach[:, None]).max(axis=0) + 3 * spacing
    edge = BLOCK * spacing
    nblk = np.ceil((hi - lo) / edge).astype(int) + 1
    mark = np.zeros(nblk, dtype=bool)
    b0 = np.maximum(np.floor((centres - reach[:, None] - lo) / edge).astype(int), 0)
    b1 = np.minimum(np.floor((centres + reach[:, None] - lo) / edge).astype(int) + 1, nblk)
    for a, b in zip(b0, b1, strict=True):
        mark[a[0]:b[0], a[1]:b[1], a[2]:b[2]] = True
    ids = np.argwhere(mark)
    if len(ids) * BLOCK ** 3 > _MAX_VOXELS:
        raise ValueError(f"the reachable lumen needs {len(ids) * BLOCK ** 3} voxels at "
                         f"{spacing} mm; use a coarser spacing or a shorter reach")
    table = np.full(nblk, -1, dtype=np.int64)
    table[tuple(ids.T)] = np.arange(len(ids))
    local = np.stack(np.meshgrid(*(np.arange(BLOCK),) * 3, indexing="ij"), -1).reshape(-1, 3)
    voxels = (ids[:, None, :] * BLOCK + local[None]).reshape(-1, 3)
    return lo, table, voxels


def _densify(centres: np.ndarray, radii: np.ndarray, lines: list[np.ndarray] | None,
             step: float) -> tuple[np.ndarray, np.ndarray]:
    """Centerline samples at most ``step`` apart along each line (index arrays)."""
    centres, radii = np.asarray(centres, float), np.asarray(radii, float)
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
        out_c.append(c[-1:])
        out_r.append(r[-1:])
    return np.vstack(out_c), np.concatenate(out_r)


def _finish(phi: np.ndarray, table: np.ndarray, lo: np.ndarray, spacing: float,
            source: str, t0: tuple[float, float]) -> DistanceField:
    blocks = np.maximum(phi, -OUTSIDE_MM).reshape(-1, BLOCK, BLOCK, BLOCK)
    stats = {"voxels_computed": int(phi.size), "blocks": int(len(blocks)),
             "megabytes": round(blocks.nbytes / 2 ** 20, 1),
             "cpu_s": round(time.process_time() - t0[0], 3),
             "wall_s": round(time.perf_counter() - t0[1], 3), "spacing_mm": spacing}
    return DistanceField(np.ascontiguousarray(blocks), table, lo.astype(float),
                         float(spacing), source, stats)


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
    c, r = _densify(centres, radii, lines, 0.5 * spacing_mm)
    lo, table, voxels = _band_blocks(*_densify(centres, radii, lines, _MASK_STEP_MM),
                                     spacing_mm)
    pts = lo + spacing_mm * voxels
    k = min(16, len(c))
    d, j = cKDTree(c).query(pts, k=k, distance_upper_bound=float(r.max()) + 4.0)
    d, j = d.reshape(len(pts), k), j.reshape(len(pts), k)
    rr = np.where(j < len(c), r[np.minimum(j, len(c) - 1)], -np.inf)
    phi = np.max(rr - d, axis=1)
    phi[~np.isfinite(phi)] = -OUTSIDE_MM
    return _finish(phi, table, lo, spacing_mm, "centerlines", t0)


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
    lo, table, voxels = _band_blocks(*_densify(centres, radii, lines, _MASK_STEP_MM),
                                     spacing_mm)
    pts = np.ascontiguousarray(lo + spacing_mm * voxels)
    V = np.ascontiguousarray(vertices, dtype=float)
    F = np.ascontiguousarray(faces, dtype=np.int64)
    kind = igl.SIGNED_DISTANCE_TYPE_FAST_WINDING_NUMBER
    # no search bounds: libigl's bounded query returns NaN for some points well inside them
    s, *_ = igl.signed_distance(pts, V, F, sign_type=kind)
    if not np.all(np.isfinite(s)):
        raise ValueError("the signed distance to the mesh is not finite at "
                         f"{int(np.sum(~np.isfinite(s)))} voxels; is the mesh degenerate?")
    probe = np.ascontiguousarray(np.asarray(centres, float)[:: max(len(centres) // 200, 1)])
    sp, *_ = igl.signed_distance(probe, V, F, sign_type=kind)
    # igl: negative inside an outward-facing surface; phi is positive inside
    sign = -1.0 if np.median(sp) < 0 else 1.0
    return _finish(sign * s, table, lo, spacing_mm, "mesh", t0)

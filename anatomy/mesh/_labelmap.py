"""Vessel surfaces from label maps (segmentations): marching cubes in voxel space, light
smoothing, then the image's index-to-world transform.

The format readers (:mod:`._nifti_reader`, :mod:`._nrrd_reader`) hand over the voxel array,
the 4x4 ``ijk -> world`` matrix in mm and the world's axes (RAS or LPS); this module picks
the label, extracts and smooths the surface, and maps it into world coordinates, so that
the surface lands where 3D Slicer shows the image.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._errors import MeshFileError

# Taubin (lambda|mu) smoothing: removes the voxel staircase without shrinking the lumen
SMOOTHING_ITERATIONS = 10
_TAUBIN_LAMBDA, _TAUBIN_NU = 0.5, -0.53
# marching cubes makes ~2 triangles per boundary voxel face; quadric decimation to a quarter
# keeps the surface within a fraction of a voxel and makes centerlines 4x faster
DECIMATE_TO = 0.25
_DECIMATE_ABOVE_FACES = 40_000


@dataclass(frozen=True)
class LabelVolume:
    """A label map as read from a file.

    Attributes
    ----------
    labels : (i, j, k) int array, 0 = background
    ijk_to_world : (4, 4) float, mm: ``world = ijk_to_world @ [i, j, k, 1]``
    space : "RAS" or "LPS", the world's axes
    names : label value -> segment name (3D Slicer .seg.nrrd), if known
    """

    labels: np.ndarray
    ijk_to_world: np.ndarray
    space: str
    names: dict[int, str] = field(default_factory=dict)

    @property
    def spacing_mm(self) -> np.ndarray:
        """(3,) float, mm: voxel size along i, j, k."""
        return np.linalg.norm(self.ijk_to_world[:3, :3], axis=0)


def _label_listing(values: np.ndarray, counts: np.ndarray, names: dict[int, str]) -> str:
    parts = []
    for v, c in zip(values.tolist(), counts.tolist(), strict=True):
        name = f" ({names[v]})" if v in names else ""
        parts.append(f"{v}{name}: {c} voxels")
    return ", ".join(parts)


def choose_label(volume: LabelVolume, label: int | None, source: str) -> tuple[int, np.ndarray]:
    """The label to mesh and its mask; errors name the labels present and the fix."""
    values, counts = np.unique(volume.labels[volume.labels != 0], return_counts=True)
    if len(values) == 0:
        raise MeshFileError(f"label map {source}: every voxel is 0 (background); nothing to "
                            "mesh (is it the right file?)")
    listing = _label_listing(values, counts, volume.names)
    if label is None:
        if len(values) > 1:
            raise MeshFileError(f"label map {source} has {len(values)} labels ({listing}); "
                                "pick the vessel's with --label N")
        label = int(values[0])
    elif label not in values.tolist():
        raise MeshFileError(f"label map {source}: no voxel has label {label}; labels present: "
                            f"{listing}")
    return int(label), volume.labels == label


def surface_from_mask(mask: np.ndarray, ijk_to_world: np.ndarray, *,
                      smoothing_iterations: int = SMOOTHING_ITERATIONS
                      ) -> tuple[np.ndarray, np.ndarray]:
    """Closed surface of a binary mask, in world coordinates.

    Marching cubes (scikit-image) at level 0.5 on the mask cropped to its bounding box
    and padded with background, so the surface is closed where the segmentation stops
    (also at the image's border); then Taubin smoothing in voxel units, quadric
    decimation to ``DECIMATE_TO`` of the faces (fast-simplification) above 40k faces, then
    ``ijk_to_world``. Vertex (i, j, k) = voxel centre (i, j, k), as in NIfTI and NRRD.

    Parameters
    ----------
    mask : (i, j, k) bool
    ijk_to_world : (4, 4) float, mm

    Returns
    -------
    vertices : (v, 3) float, mm, world axes
    faces : (f, 3) int
    """
    import trimesh  # noqa: PLC0415
    from skimage.measure import marching_cubes  # noqa: PLC0415 - only for label maps

    idx = np.argwhere(mask)
    lo, hi = idx.min(axis=0), idx.max(axis=0) + 1
    sub = np.pad(mask[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]], 1).astype(np.float32)
    verts, faces, _n, _v = marching_cubes(sub, level=0.5, allow_degenerate=False)
    verts = verts + (lo - 1)
    if smoothing_iterations > 0:
        tm = trimesh.Trimesh(verts, faces, process=False)
        trimesh.smoothing.filter_taubin(tm, lamb=_TAUBIN_LAMBDA, nu=_TAUBIN_NU,
                                        iterations=smoothing_iterations)
        verts = np.asarray(tm.vertices)
    if len(faces) > _DECIMATE_ABOVE_FACES:
        import fast_simplification  # noqa: PLC0415

        verts, faces = fast_simplification.simplify(
            np.ascontiguousarray(verts, dtype=np.float64), np.ascontiguousarray(faces),
            target_reduction=1.0 - DECIMATE_TO)
    A = np.asarray(ijk_to_world, dtype=float)
    world = verts @ A[:3, :3].T + A[:3, 3]
    faces = np.asarray(faces, dtype=np.int64)
    a, b, c = world[faces[:, 0]], world[faces[:, 1]], world[faces[:, 2]]
    if np.einsum("ij,ij->i", a, np.cross(b, c)).sum() < 0:
        faces = faces[:, ::-1].copy()  # outward normals (a mirroring affine flips them)
    return world, faces


def check_affine(ijk_to_world: np.ndarray, source: str) -> np.ndarray:
    """The 4x4 matrix, refused when singular or not finite."""
    A = np.asarray(ijk_to_world, dtype=float)
    if A.shape != (4, 4) or not np.all(np.isfinite(A)) or abs(np.linalg.det(A[:3, :3])) < 1e-12:
        raise MeshFileError(f"label map {source}: its voxel-to-world transform is missing or "
                            "singular (check the file's spacing and directions)")
    return A

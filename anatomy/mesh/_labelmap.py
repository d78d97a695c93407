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

# Gaussian width (voxels) of the mask's anti-aliasing before marching cubes: removes the
# voxel staircase; the 0.5 level of a blurred tube of radius r moves in by ~ sigma^2 / 2r
SMOOTHING_VOXELS = 0.6
_PAD = 3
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


# label values must fit a 32-bit integer (3D Slicer's label values do)
_MAX_LABEL = 2**31 - 1
# a large CT angiogram is 512 x 512 x 1024 voxels; a header claiming more is refused
# before the voxels are allocated (a damaged header, or a memory bomb: they are held as
# 8-byte labels)
MAX_VOXELS = 512 * 512 * 1024


def check_voxel_count(shape: tuple[int, ...], itemsize: int, source: str,
                      available_bytes: int | None = None) -> None:
    """Refuse, before reading, a header whose voxels cannot be meant or are not there.

    Parameters
    ----------
    shape : the voxel grid the header states
    itemsize : bytes per voxel
    available_bytes : bytes of voxel data the file holds (uncompressed files), if known
    """
    count = 1
    for n in shape:
        count *= max(int(n), 0)
    if count > MAX_VOXELS:
        raise MeshFileError(f"label map {source}: the header states {count:,} voxels "
                            f"({' x '.join(str(int(n)) for n in shape)}), more than a label "
                            f"map holds (at most {MAX_VOXELS:,}); is the file damaged?")
    if available_bytes is not None and count * itemsize > available_bytes:
        raise MeshFileError(f"label map {source}: the header states {count * itemsize:,} "
                            f"bytes of voxels, the file holds {max(available_bytes, 0):,}; "
                            "is the file complete?")


def whole_number_labels(data: np.ndarray, source: str) -> np.ndarray:
    """The voxels as int64 labels, refused (naming the file) when they cannot be labels.

    A label map has one whole number per voxel; colour (RGB, 24-bit) or complex voxels,
    fractions, NaN and values beyond a 32-bit integer are refused with the fix.
    """
    dtype = np.asarray(data).dtype
    if dtype.names is not None or dtype.kind in "cOSUVMm":
        kind = ("colour (RGB) voxels" if dtype.names is not None
                else f"voxels of type {dtype}")
        raise MeshFileError(f"label map {source}: {kind}, not one label number per voxel; "
                            "export the segmentation as a label map (integer voxels)")
    if dtype.kind in "iub":
        values = np.asarray(data)
    else:
        values = np.asarray(data, dtype=float)
        rounded = np.rint(values)
        if not np.all(np.isfinite(values)) or not np.allclose(rounded, values):
            raise MeshFileError(f"label map {source}: voxels are not whole numbers (an "
                                "intensity image, not a segmentation?); export the "
                                "segmentation as a label map")
        values = rounded
    if values.size and (values.max() > _MAX_LABEL or values.min() < -_MAX_LABEL):
        raise MeshFileError(f"label map {source}: label values beyond +/-{_MAX_LABEL} (an "
                            "intensity image, not a segmentation?); export the "
                            "segmentation as a label map")
    return values.astype(np.int64)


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
                      smoothing_voxels: float = SMOOTHING_VOXELS, source: str = "label map"
                      ) -> tuple[np.ndarray, np.ndarray]:
    """Closed surface of a binary mask, in world coordinates.

    The mask, cropped to its bounding box and padded with background (so the surface is
    closed where the segmentation stops, also at the image's border), is smoothed with a
    Gaussian of ``smoothing_voxels`` (scipy) and cut at level 0.5 by marching cubes
    (scikit-image); quadric decimation to ``DECIMATE_TO`` of the faces
    (fast-simplification) above 40k faces; then ``ijk_to_world``. On the phantom
    voxelised at 0.2 mm this places the tip target within 0.03 mm (mean) of the mesh's,
    where a binary mask with Taubin smoothing gave 0.12 mm. Vertex (i, j, k) = voxel
    centre (i, j, k), as in NIfTI and NRRD.

    Parameters
    ----------
    mask : (i, j, k) bool
    ijk_to_world : (4, 4) float, mm
    source : what the mask is, for the error (e.g. ``"label map seg.nii label 1"``)

    Returns
    -------
    vertices : (v, 3) float, mm, world axes
    faces : (f, 3) int

    Raises
    ------
    MeshFileError
        When the mask is empty or too thin to have a surface (a voxel, a line of voxels).
    """
    from scipy.ndimage import gaussian_filter  # noqa: PLC0415
    from skimage.measure import marching_cubes  # noqa: PLC0415 - only for label maps

    idx = np.argwhere(mask)
    if len(idx) == 0:
        raise MeshFileError(f"{source}: no voxel is set; nothing to mesh")
    lo, hi = idx.min(axis=0), idx.max(axis=0) + 1
    sub = np.pad(mask[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]], _PAD).astype(np.float32)
    if smoothing_voxels > 0:
        sub = gaussian_filter(sub, smoothing_voxels, mode="constant")
    if not sub.max() > 0.5:  # the surface is the 0.5 level of the smoothed mask
        raise MeshFileError(f"{source}: {len(idx)} voxel(s), too small or too thin to have a "
                            "surface (a vessel is at least 2 voxels across); is it the "
                            "vessel's label, and the full segmentation?")
    verts, faces, _n, _v = marching_cubes(sub, level=0.5, allow_degenerate=False)
    verts = np.asarray(verts, dtype=np.float64) + (lo - _PAD)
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

"""Label-map readers in the mesh registry: NIfTI and NRRD segmentations -> surfaces."""

from __future__ import annotations

from pathlib import Path

from ._labelmap import LabelVolume, choose_label, surface_from_mask
from ._registry import RawMesh, register_reader


def _raw(volume: LabelVolume, path: Path, label: int | None, reader: str) -> RawMesh:
    value, mask = choose_label(volume, label, str(path))
    vertices, faces = surface_from_mask(mask, volume.ijk_to_world,
                                        source=f"label map {path}, label {value}")
    sp = volume.spacing_mm
    name = f" ({volume.names[value]})" if volume.names.get(value) else ""
    note = (f"surface of label {value}{name}: {int(mask.sum())} voxels of "
            f"{sp[0]:.3g} x {sp[1]:.3g} x {sp[2]:.3g} mm, smoothed, marching cubes, decimated, "
            f"in the image's {volume.space} world (as 3D Slicer shows it)")
    return RawMesh(vertices, faces, volume.space, reader, True, (note,))


@register_reader((".nii", ".nii.gz"), "nifti", options=("label",))
def read_nifti(path: Path, label: int | None = None) -> RawMesh:
    """The vessel surface of a NIfTI label map (world RAS)."""
    from ._nifti_reader import read_nifti_labels  # noqa: PLC0415

    return _raw(read_nifti_labels(path), path, label, "nifti")


@register_reader((".nrrd", ".seg.nrrd", ".nhdr"), "nrrd", options=("label",))
def read_nrrd(path: Path, label: int | None = None) -> RawMesh:
    """The vessel surface of a NRRD label map or 3D Slicer segmentation (its space)."""
    from ._nrrd_reader import read_nrrd_labels  # noqa: PLC0415

    return _raw(read_nrrd_labels(path, label), path, label, "nrrd")

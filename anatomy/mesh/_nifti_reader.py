"""NIfTI label maps (``.nii``, ``.nii.gz``) through nibabel: world = RAS, as 3D Slicer
shows a NIfTI image (its sform, else its qform)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .._errors import MeshFileError
from ._labelmap import LabelVolume, check_affine, check_voxel_count, whole_number_labels

# NIfTI xyzt_units -> mm
_UNIT_MM = {"mm": 1.0, "meter": 1000.0, "micron": 1e-3, "unknown": 1.0}


def read_nifti_labels(path: Path) -> LabelVolume:
    """Read a 3D NIfTI label map: integer voxels, ``ijk -> RAS`` mm."""
    import nibabel as nib  # noqa: PLC0415 - only for label maps

    try:
        img = nib.load(str(path))
        hdr = img.header
        compressed = str(path).lower().endswith(".gz")
        check_voxel_count(hdr.get_data_shape(), hdr.get_data_dtype().itemsize, str(path),
                          None if compressed else
                          Path(path).stat().st_size - int(getattr(img.dataobj, "offset", 0)))
        data = np.asanyarray(img.dataobj)
    except MeshFileError:
        raise
    except Exception as exc:  # noqa: BLE001 - nibabel raises many types on bad bytes
        raise MeshFileError(f"label map {path}: cannot be read as NIfTI ({type(exc).__name__}: "
                            f"{' '.join(str(exc).split())[:120]}); is the file complete?") from None
    data = np.squeeze(data)
    if data.ndim != 3:
        raise MeshFileError(f"label map {path}: {data.ndim}-D image; a label map is 3-D")
    unit = img.header.get_xyzt_units()[0] or "unknown"
    scale = _UNIT_MM.get(unit, 1.0)
    A = np.array(img.affine, dtype=float)
    A[:3, :] *= scale
    return LabelVolume(whole_number_labels(data, str(path)), check_affine(A, str(path)), "RAS")

"""NRRD label maps (``.nrrd``, ``.seg.nrrd``, ``.nhdr``) through pynrrd, including 3D
Slicer's segmentation files (segment names, label values, several layers)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from .._errors import MeshFileError
from ._labelmap import LabelVolume, check_affine, check_voxel_count, whole_number_labels

_SPACES = {"left-posterior-superior": "LPS", "lps": "LPS",
           "right-anterior-superior": "RAS", "ras": "RAS"}
_SEGMENT_RE = re.compile(r"^Segment(\d+)_(\w+)$")
_UNIT_MM = {"mm": 1.0, "m": 1000.0, "cm": 10.0, "um": 1e-3, "": 1.0}


def _segments(header: dict) -> dict[int, dict[str, str]]:
    segs: dict[int, dict[str, str]] = {}
    for key, value in header.items():
        m = _SEGMENT_RE.match(str(key))
        if m:
            segs.setdefault(int(m.group(1)), {})[m.group(2)] = str(value)
    return segs


def read_nrrd_labels(path: Path, label: int | None = None) -> LabelVolume:
    """Read a NRRD label map: integer voxels, ``ijk -> world`` mm in its stated space.

    A 4-D 3D Slicer segmentation (one layer per group of overlapping segments) is reduced
    to the layer holding ``label`` (or the only layer).
    """
    import nrrd  # noqa: PLC0415 - only for label maps

    try:
        head = nrrd.read_header(str(path))
        check_voxel_count(tuple(head.get("sizes", ())), 1, str(path))
        data, header = nrrd.read(str(path))
    except MeshFileError:
        raise
    except Exception as exc:  # noqa: BLE001 - pynrrd raises several types on bad bytes
        raise MeshFileError(f"label map {path}: cannot be read as NRRD ({type(exc).__name__}: "
                            f"{' '.join(str(exc).split())[:120]}); is the file complete?") from None
    space_name = str(header.get("space", "")).strip().lower()
    if space_name not in _SPACES:
        raise MeshFileError(f"label map {path}: space {header.get('space')!r} is not a patient "
                            "space (left-posterior-superior or right-anterior-superior); "
                            "save it from 3D Slicer or set the NRRD 'space' field")
    dirs = np.asarray(header.get("space directions"), dtype=object)
    segs = _segments(header)
    names = {int(s["LabelValue"]): s.get("Name", "") for s in segs.values() if "LabelValue" in s}
    if data.ndim == 4:
        # the list axis (layers) has no space direction
        spatial = [i for i in range(4) if dirs[i] is not None
                   and np.all(np.isfinite(np.asarray(dirs[i], dtype=float)))]
        layer_axis = next(i for i in range(4) if i not in spatial)
        layers = {int(s.get("Layer", 0)) for s in segs.values()}
        want = None
        if label is not None:
            want = next((int(s.get("Layer", 0)) for s in segs.values()
                         if s.get("LabelValue") == str(label)), None)
        if want is None and len(layers) == 1:
            want = layers.pop()
        if want is None:
            raise MeshFileError(f"label map {path}: a segmentation with "
                                f"{data.shape[layer_axis]} layers; pick a segment with "
                                f"--label N (label values: {sorted(names)})")
        data = np.take(data, want, axis=layer_axis)
        dirs = np.array([np.asarray(dirs[i], dtype=float) for i in spatial])
    elif data.ndim == 3:
        dirs = np.array([np.asarray(d, dtype=float) for d in dirs])
    else:
        raise MeshFileError(f"label map {path}: {data.ndim}-D image; a label map is 3-D")
    units = header.get("space units") or ["mm"] * 3
    scale = _UNIT_MM.get(str(units[0]).strip().lower(), 1.0)
    A = np.eye(4)
    A[:3, :3] = dirs.T * scale  # column i: the step along axis i
    A[:3, 3] = np.asarray(header.get("space origin", np.zeros(3)), dtype=float) * scale
    return LabelVolume(whole_number_labels(data, str(path)), check_affine(A, str(path)),
                       _SPACES[space_name], names)

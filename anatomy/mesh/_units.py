"""Length units of mesh files, and the check that catches a mesh in metres read as mm."""

from __future__ import annotations

import numpy as np

from .._errors import AnatomyError, UnitsError

UNIT_TO_MM = {"mm": 1.0, "cm": 10.0, "m": 1000.0}

# a vessel tree smaller than this (mm, largest bounding-box side) is no vessel tree:
# it is almost surely a file in metres (or cm) read as mm
MIN_PLAUSIBLE_EXTENT_MM = 1.0


def unit_scale(units: str) -> float:
    """Factor from ``units`` to mm; ``units`` is one of m, cm, mm (case-insensitive)."""
    key = str(units).strip().lower()
    if key not in UNIT_TO_MM:
        raise AnatomyError(f"units = {units!r} is invalid; allowed: m, cm, mm")
    return UNIT_TO_MM[key]


# a whole-body arterial tree is under a metre and a half; larger means units misread
MAX_PLAUSIBLE_EXTENT_MM = 1500.0


def check_extent(vertices_mm: np.ndarray, units: str, source: str) -> None:
    """Stop on a mesh whose size shows that its units were misread.

    Parameters
    ----------
    vertices_mm : (v, 3) float, mm (already scaled from ``units``)
    units : str, the units the file was read in
    source : str, file name for the message
    """
    ext = np.ptp(vertices_mm, axis=0)
    if float(ext.max()) < MIN_PLAUSIBLE_EXTENT_MM:
        in_file = ext / unit_scale(units)
        dims = " x ".join(f"{e:.3g}" for e in in_file)
        guess = "m" if float(in_file.max()) < 1.0 else "cm"
        raise UnitsError(f"{source}: bounding box {dims} {units} is too small for a vessel "
                         f"tree; the file is almost surely in metres: rerun with "
                         f"--units {guess}")
    if float(ext.max()) > MAX_PLAUSIBLE_EXTENT_MM:
        in_file = ext / unit_scale(units)
        dims = " x ".join(f"{e:.3g}" for e in in_file)
        raise UnitsError(f"{source}: bounding box {dims} {units} is {float(ext.max()):.0f} mm "
                         f"across, too large for a vessel tree (> {MAX_PLAUSIBLE_EXTENT_MM:g} "
                         "mm); the file is probably in mm: rerun with --units mm")

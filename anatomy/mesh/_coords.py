"""Patient coordinate systems: RAS (3D Slicer's world) and LPS (DICOM, ITK, Slicer files).

LPS = (-x, -y, z) of RAS, so converting either way negates x and y.
"""

from __future__ import annotations

import numpy as np

from .._errors import CoordinateSystemError

SYSTEMS = ("RAS", "LPS")
# what 3D Slicer (>= 4.11) assumes for a model file that does not state its system
DEFAULT_UNSTATED = "LPS"


def normalize_system(name: str) -> str:
    """``'ras'``/``'lps'`` (any case) -> ``'RAS'``/``'LPS'``; anything else is an error."""
    key = str(name).strip().upper()
    if key not in SYSTEMS:
        raise CoordinateSystemError(f"coordinate system {name!r} is invalid; allowed: ras, lps")
    return key


def convert_points(points: np.ndarray, source: str, target: str) -> np.ndarray:
    """Express ``points`` (m, 3) given in ``source`` axes in ``target`` axes (a copy)."""
    out = np.array(points, dtype=float, copy=True)
    if normalize_system(source) != normalize_system(target):
        out[..., 0] *= -1.0
        out[..., 1] *= -1.0
    return out

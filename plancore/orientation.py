"""Anatomical directions of patient axes (RAS or LPS) for figures and reports.

Letters R/L, A/P, S/I and their words; the letters of an oblique direction (as
radiology viewers print them, largest component first); the three named views in the
radiological convention, the same on screen whatever the mesh's axes:

- axial, seen from the feet: the patient's right on the viewer's left, anterior up;
- coronal, seen from the front: the patient's right on the viewer's left, superior up;
- sagittal, seen from the patient's left: anterior on the viewer's left, superior up.

Plain strings and numpy only (no plotting); the figure modules and the 3D report use it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._errors import InvalidValueError

# letter of each axis' positive direction
_POSITIVE = {"RAS": ("R", "A", "S"), "LPS": ("L", "P", "S")}
OPPOSITE = {"R": "L", "L": "R", "A": "P", "P": "A", "S": "I", "I": "S"}
WORDS = {"R": "right", "L": "left", "A": "anterior", "P": "posterior", "S": "superior",
         "I": "inferior"}
# a direction's component (of a unit vector) that earns its letter in an oblique label
OBLIQUE_THRESHOLD = 0.35


def _system(system: str) -> str:
    key = str(system).strip().upper()
    if key not in _POSITIVE:
        raise InvalidValueError(f"coordinate system {system!r} is invalid; allowed: RAS, LPS")
    return key


def axis_letters(system: str) -> tuple[str, str, str]:
    """Letters of the +x, +y, +z directions: ``("R", "A", "S")`` for RAS."""
    return _POSITIVE[_system(system)]


def letter_axis(letter: str, system: str) -> tuple[int, int]:
    """Axis index (0..2) and sign (+1 / -1) of an anatomical direction letter."""
    pos = axis_letters(system)
    for k, p in enumerate(pos):
        if letter == p:
            return k, 1
        if letter == OPPOSITE[p]:
            return k, -1
    raise InvalidValueError(f"direction {letter!r} is invalid; allowed: R, L, A, P, S, I")


def direction_letters(vector: np.ndarray, system: str) -> str:
    """Letters of a direction in patient axes, largest component first (``"SA"``).

    Every component of the unit vector of at least :data:`OBLIQUE_THRESHOLD` earns its
    letter; the largest always does.

    Parameters
    ----------
    vector : (3,) float, any length > 0, in ``system`` axes
    system : "RAS" or "LPS"
    """
    v = np.asarray(vector, dtype=float)
    v = v / max(float(np.linalg.norm(v)), 1e-300)
    pos = axis_letters(system)
    order = np.argsort(-np.abs(v), kind="stable")
    out = []
    for rank, k in enumerate(order):
        if rank == 0 or abs(v[k]) >= OBLIQUE_THRESHOLD:
            out.append(pos[k] if v[k] >= 0 else OPPOSITE[pos[k]])
    return "".join(out)


def direction_words(vector: np.ndarray, system: str) -> str:
    """The same direction in words: ``"superior and anterior"``, ``"left"``."""
    return " and ".join(WORDS[c] for c in direction_letters(vector, system))


@dataclass(frozen=True)
class AnatomicalView:
    """One named view of patient axes, as drawn: which axes, which way round.

    Attributes
    ----------
    name : e.g. ``"coronal, seen from the front"``
    horizontal, vertical : axis indices (0..2) drawn across and up the image
    flip_horizontal, flip_vertical : the axis values decrease to the right / upwards
    left, right, bottom, top : the anatomical letters at the image's edges
    """

    name: str
    horizontal: int
    vertical: int
    flip_horizontal: bool
    flip_vertical: bool
    left: str
    right: str
    bottom: str
    top: str


# (name, letter at the image's right, letter at its top)
_RADIOLOGICAL = (("axial, seen from the feet", "L", "A"),
                 ("coronal, seen from the front", "L", "S"),
                 ("sagittal, seen from the patient's left", "P", "S"))


def radiological_views(system: str) -> tuple[AnatomicalView, AnatomicalView, AnatomicalView]:
    """The axial, coronal and sagittal views of ``system`` axes, radiological convention."""
    views = []
    for name, right, top in _RADIOLOGICAL:
        h, hs = letter_axis(right, system)
        v, vs = letter_axis(top, system)
        views.append(AnatomicalView(name, h, v, hs < 0, vs < 0, OPPOSITE[right], right,
                                    OPPOSITE[top], top))
    return tuple(views)


def frame_edges(rotation_to_patient: np.ndarray, system: str, horizontal: int,
                vertical: int) -> tuple[str, str, str, str]:
    """Edge letters (left, right, bottom, top) of a view of a local frame's axes.

    Parameters
    ----------
    rotation_to_patient : (3, 3) float, columns: the local frame's axes in patient axes
    system : "RAS" or "LPS"
    horizontal, vertical : local axes drawn across (increasing to the right) and up
    """
    r = np.asarray(rotation_to_patient, dtype=float)
    right = direction_letters(r[:, horizontal], system)
    top = direction_letters(r[:, vertical], system)
    left = direction_letters(-r[:, horizontal], system)
    bottom = direction_letters(-r[:, vertical], system)
    return left, right, bottom, top


def shaft_turn_text(global_roll_deg: float) -> str:
    """Which way the operator turns the shaft after loading, in words.

    The plan's global roll gamma rotates the planned shape about +z (the shaft, pointing
    to the tip) by the right-hand rule; seen from the operator's end, looking along the
    wire towards the tip, a positive turn is clockwise.
    """
    g = float(global_roll_deg)
    if not math.isfinite(g):
        raise InvalidValueError(f"global roll {global_roll_deg!r} is not a number")
    if abs(g) < 0.05:
        return "no turn of the shaft is needed (global roll 0.0 deg)"
    way = "clockwise" if g > 0 else "counterclockwise"
    return (f"turn the shaft {abs(g):.1f} deg {way}, seen from the operator's end looking "
            f"along the wire towards the tip (global roll {g:+.1f} deg)")

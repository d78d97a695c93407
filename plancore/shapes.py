"""The paper's shape set as named command sequences: C, S, Angled, Hook and the helix.

Set sizes the paper leaves open are fixed here (n = 10 in brackets):

- ``C``: every segment at phi = 0 with ``pinches`` each (the calibration arc).
- ``S``: distal half (k <= n // 2) at phi = 0, proximal half at phi = 180 deg [5 + 5].
- ``Angled``: the distal ``n // 2`` segments bent at phi = 0, the rest straight [5 bent].
- ``Hook``: the distal ``n // 5`` segments straight, the next ``n // 2`` at phi = 0,
  the remaining proximal segments at phi = 180 deg [2 straight, 5 bent, 3 counter-bent].
- ``Helix``: phi_k = (k - 1) * step, one pinch each, step = +45 deg by default.
  Handedness: under model.md's conventions (k counted from the tip) a step of +45 deg
  gives negative discrete torsion, a LEFT-handed helix; ``step_deg=-45`` is its
  right-handed mirror image (see ``tests/plancore/test_shapes.py``).

Each function returns a :class:`~plancore.types.CommandSequence` with feeds equal to
``segment_length_mm``.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from ._errors import check_finite_scalar, check_int, fail
from .types import CommandSequence

SHAPE_NAMES = ("C", "S", "Angled", "Hook", "Helix")


def _build(rolls: np.ndarray, counts: np.ndarray, segment_length_mm: float) -> CommandSequence:
    check_finite_scalar("segment_length_mm", segment_length_mm, low=0, low_open=True)
    return CommandSequence.uniform(rolls, counts, segment_length_mm)


def _check(n: int, pinches: int, min_n: int = 1) -> tuple[int, int]:
    return check_int("n", n, low=min_n), check_int("pinches", pinches, low=1)


def c_shape(n: int = 10, pinches: int = 1, segment_length_mm: float = 2.0) -> CommandSequence:
    """Planar constant-curvature arc: all phi = 0, ``pinches`` per segment."""
    n, pinches = _check(n, pinches)
    return _build(np.zeros(n), np.full(n, pinches), segment_length_mm)


def s_shape(n: int = 10, pinches: int = 1, segment_length_mm: float = 2.0) -> CommandSequence:
    """Planar S: distal half at phi = 0, proximal half at phi = pi."""
    n, pinches = _check(n, pinches, min_n=2)
    rolls = np.where(np.arange(1, n + 1) > n // 2, math.pi, 0.0)
    return _build(rolls, np.full(n, pinches), segment_length_mm)


def angled_shape(n: int = 10, pinches: int = 1,
                 segment_length_mm: float = 2.0) -> CommandSequence:
    """Angled tip: the distal n // 2 segments bent in one plane, the rest straight."""
    n, pinches = _check(n, pinches, min_n=2)
    counts = np.where(np.arange(1, n + 1) <= n // 2, pinches, 0)
    return _build(np.zeros(n), counts, segment_length_mm)


def hook_shape(n: int = 10, pinches: int = 1, segment_length_mm: float = 2.0) -> CommandSequence:
    """Hook: distal n // 5 straight, next n // 2 at phi = 0, the rest at phi = pi."""
    n, pinches = _check(n, pinches, min_n=5)
    k = np.arange(1, n + 1)
    straight, central = n // 5, n // 2
    counts = np.where(k <= straight, 0, pinches)
    rolls = np.where(k > straight + central, math.pi, 0.0)
    return _build(rolls, counts, segment_length_mm)


def helix_shape(n: int = 10, pinches: int = 1, segment_length_mm: float = 2.0,
                step_deg: float = 45.0) -> CommandSequence:
    """Helix: constant roll step phi_k - phi_(k-1) = ``step_deg`` (degrees, at the edge).

    +45 deg (the default) is LEFT-handed under model.md's conventions; -45 deg is
    right-handed.
    """
    n, pinches = _check(n, pinches, min_n=2)
    step = math.radians(check_finite_scalar("step_deg", step_deg, low=-180, high=180))
    return _build(np.arange(n) * step, np.full(n, pinches), segment_length_mm)


_BUILDERS: dict[str, Callable[..., CommandSequence]] = {
    "c": c_shape, "s": s_shape, "angled": angled_shape, "hook": hook_shape,
    "helix": helix_shape,
}


def paper_shape(name: str, n: int = 10, pinches: int = 1,
                segment_length_mm: float = 2.0) -> CommandSequence:
    """One of :data:`SHAPE_NAMES` by name (case-insensitive)."""
    builder = _BUILDERS.get(str(name).lower())
    if builder is None:
        raise fail("shape", name, f"one of {', '.join(SHAPE_NAMES)}")
    return builder(n=n, pinches=pinches, segment_length_mm=segment_length_mm)

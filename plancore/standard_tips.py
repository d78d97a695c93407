"""The standard tips a surgeon picks from the tray or bends by hand, and how one is placed.

Catalogue (:func:`standard_catalogue`), every tip over the wire's shaped length, in the
base frame (origin at the base, +z along the shaft, bends towards -y as a positive
pinch at roll 0 does, see ``docs/conventions.md``):

- the paper's ``C``, ``S``, ``Angled`` and ``Hook`` (:mod:`plancore.shapes`) made by the
  robot's forward model with 1 to ``max_pinches`` pinches per bent segment (the size);
- hand bends: ``45deg`` and ``90deg`` angles with 2, 3, 5 or 8 mm of straight wire beyond
  a 1 mm bend radius, and ``J`` tips (a 180 deg curve ending at the tip) of radius 1, 1.5,
  2 and 3 mm.

A standard tip is placed as a surgeon uses it: the base on the path, the shaft along the
vessel (the target's base frame), turned about the shaft by the best torque. Points
are compared at equal arc length (the planner's error measure), so the best torque is the
2D Procrustes rotation about z in closed form (:func:`best_torque`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .metrics import arc_length, resample_at_arc_length, shape_errors
from .shapes import paper_shape
from .types import Calibration, CommandSequence, HardwareLimits, Wire

PAPER_FAMILIES = ("C", "S", "Angled", "Hook")
HAND_FAMILIES = ("45deg", "90deg", "J")
FAMILIES = PAPER_FAMILIES + HAND_FAMILIES
# hand-bent angles: straight wire beyond the bend (mm) and the bend radius (mm)
ANGLE_DISTAL_MM = (2.0, 3.0, 5.0, 8.0)
HAND_BEND_RADIUS_MM = 1.0
J_RADII_MM = (1.0, 1.5, 2.0, 3.0)
DENSE_SPACING_MM = 0.5


@dataclass(frozen=True)
class StandardTip:
    """One catalogue entry.

    family : one of :data:`FAMILIES`; size : label (``"2 pinches"``, ``"L 5 mm"``, ``"R 2 mm"``)
    points : (n+1, 3) float, mm, base frame, at the wire's joint arc lengths (base first)
    dense : (m, 3) float, mm, the same curve every ``DENSE_SPACING_MM`` (for clearance)
    commands : the robot's command sequence for paper shapes, None for hand bends
    """

    family: str
    size: str
    points: np.ndarray
    dense: np.ndarray
    commands: CommandSequence | None = None

    @property
    def name(self) -> str:
        return f"{self.family} {self.size}"


def planar_bend_curve(length_mm: float, pieces: list[tuple[float, float]],
                      s_mm: np.ndarray) -> np.ndarray:
    """Points of a planar wire made of constant-curvature pieces, at arc lengths ``s_mm``.

    Parameters
    ----------
    length_mm : total length, mm; the straight shaft fills what ``pieces`` leave
    pieces : (length mm, curvature 1/mm) from the proximal end of the bent part to the
        tip; curvature > 0 turns towards -y
    s_mm : (k,) arc lengths from the base, mm

    Returns
    -------
    (k, 3) float, mm, in the y-z plane, base at the origin, shaft along +z.
    """
    bent = sum(p[0] for p in pieces)
    if bent > length_mm + 1e-9:
        raise ValueError(f"the bent part ({bent:.2f} mm) is longer than the wire "
                         f"({length_mm:.2f} mm)")
    segs = [(length_mm - bent, 0.0), *pieces]
    # state at each piece start: position (y, z) and heading angle from +z towards -y
    starts, y, z, a, s0 = [], 0.0, 0.0, 0.0, 0.0
    for L, k in segs:
        starts.append((s0, y, z, a, k))
        if k == 0.0:
            y, z = y - L * math.sin(a), z + L * math.cos(a)
        else:
            y, z = (y - (math.cos(a) - math.cos(a + k * L)) / k,
                    z + (math.sin(a + k * L) - math.sin(a)) / k)
        a += k * L
        s0 += L
    s = np.clip(np.asarray(s_mm, dtype=float), 0.0, length_mm)
    out = np.zeros((len(s), 3))
    for i, si in enumerate(s):
        j = max(jj for jj, st in enumerate(starts) if st[0] <= si + 1e-12)
        s_start, y0, z0, a0, k = starts[j]
        u = si - s_start
        if k == 0.0:
            out[i, 1], out[i, 2] = y0 - u * math.sin(a0), z0 + u * math.cos(a0)
        else:
            out[i, 1] = y0 - (math.cos(a0) - math.cos(a0 + k * u)) / k
            out[i, 2] = z0 + (math.sin(a0 + k * u) - math.sin(a0)) / k
    return out


def _dense_s(length_mm: float) -> np.ndarray:
    m = max(int(math.ceil(length_mm / DENSE_SPACING_MM)), 1)
    return np.linspace(0.0, length_mm, m + 1)


def standard_catalogue(wire: Wire, calibration: Calibration,
                       limits: HardwareLimits) -> list[StandardTip]:
    """Every standard tip, sized for ``wire`` (its n segments of length l).

    Paper shapes use the robot's forward model with ``calibration``, 1 to
    ``limits.max_pinches`` pinches per bent segment; hand bends are exact planar curves.
    """
    from . import predict_shape  # noqa: PLC0415 - the package's forward model entry

    n, l = wire.n_segments, wire.segment_length_mm
    length = n * l
    s_joints = np.arange(n + 1) * l
    s_dense = _dense_s(length)
    out: list[StandardTip] = []
    for fam in PAPER_FAMILIES:
        for m in range(1, limits.max_pinches + 1):
            cmd = paper_shape(fam, n=n, pinches=m, segment_length_mm=l)
            pts = predict_shape(cmd, calibration)
            out.append(StandardTip(fam, f"{m} pinch{'es' if m > 1 else ''}", pts,
                                   resample_at_arc_length(pts, s_dense), cmd))
    k_hand = 1.0 / HAND_BEND_RADIUS_MM
    for fam, angle in (("45deg", math.pi / 4), ("90deg", math.pi / 2)):
        for L in ANGLE_DISTAL_MM:
            pieces = [(angle / k_hand, k_hand), (L, 0.0)]
            out.append(StandardTip(fam, f"L {L:g} mm",
                                   planar_bend_curve(length, pieces, s_joints),
                                   planar_bend_curve(length, pieces, s_dense)))
    for R in J_RADII_MM:
        pieces = [(math.pi * R, 1.0 / R)]
        out.append(StandardTip("J", f"R {R:g} mm", planar_bend_curve(length, pieces, s_joints),
                               planar_bend_curve(length, pieces, s_dense)))
    return out


def rotate_about_shaft(points: np.ndarray, torque_rad: float) -> np.ndarray:
    """Rotate (k, 3) base-frame points by ``torque_rad`` about +z (the shaft)."""
    c, s = math.cos(torque_rad), math.sin(torque_rad)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return np.asarray(points, dtype=float) @ R.T


def best_torque(points: np.ndarray, reference: np.ndarray) -> float:
    """The rotation about +z (rad) that brings ``points`` closest to ``reference``.

    Minimises sum_k |Rz(g) p_k - q_k|^2 over the joints (base left out), q resampled
    at the points' arc lengths as :func:`plancore.metrics.shape_errors` does: the 2D
    Procrustes angle ``atan2(sum p x q, sum p . q)`` on the x-y components.
    """
    p = np.asarray(points, dtype=float)
    q = np.asarray(reference, dtype=float)
    if q.shape != p.shape:
        q = resample_at_arc_length(q, arc_length(p))
    p, q = p[1:], q[1:]
    cross = float(np.sum(p[:, 0] * q[:, 1] - p[:, 1] * q[:, 0]))
    dot = float(np.sum(p[:, 0] * q[:, 0] + p[:, 1] * q[:, 1]))
    return math.atan2(cross, dot) if (cross or dot) else 0.0


@dataclass(frozen=True)
class PlacedTip:
    """A standard tip on a target: its torque and shape error (mm)."""

    tip: StandardTip
    torque_rad: float
    rms_mm: float
    max_mm: float
    points: np.ndarray
    dense: np.ndarray


def place_tip(tip: StandardTip, target_base: np.ndarray) -> PlacedTip:
    """Place ``tip`` on a target (base-frame points (m, 3) mm, base first) at its best
    torque; error = RMS at equal arc length over the joints (base left out)."""
    g = best_torque(tip.points, target_base)
    pts = rotate_about_shaft(tip.points, g)
    e = shape_errors(pts, target_base)
    return PlacedTip(tip, g, e.rms, e.max, pts, rotate_about_shaft(tip.dense, g))


def place_catalogue(catalogue: list[StandardTip], target_base: np.ndarray
                    ) -> list[PlacedTip]:
    """Every catalogue tip at its best torque, best (lowest RMS) first."""
    placed = [place_tip(t, target_base) for t in catalogue]
    return sorted(placed, key=lambda p: p.rms_mm)

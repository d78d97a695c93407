"""The tips the navigation study compares, as rest shapes with their own variability.

Every tip is a :class:`StudyTip`: a rest shape in the base frame (base at the origin, shaft
along +z, mm) that :meth:`StudyTip.realise` turns into one physical wire:

- robot-shaped (the RMS-planned tip, the paper's C, S, Angled and Hook, the helix): the
  command sequence executed with the execution noise fitted to the paper's Table I
  (:func:`plancore.execution.execute`, the source ``plan-tip bench`` uses);
- hand-shaped (J, free one- and two-bend shapes): the bends with the hand-shaping scatter
  :data:`HAND_SCATTER` (an ASSUMPTION: no published measurement of hand-shaping
  reproducibility was found);
- the straight wire: exactly straight.

Families and their free parameters (all chosen per case by the navigation endpoint, see
:mod:`cohort._navigate`):

- ``C``, ``S``, ``Angled``, ``Hook``: 1 to M pinches per bent segment (size) and the
  number of distal segments the shape occupies, the rest of the tip straight (placement);
- ``J``: radius 1 to 3 mm (a 180 deg curve ending at the tip);
- ``hand1``: one bend of 15 to 150 deg (1 mm bend radius) with 0.5 to 10 mm of straight
  wire beyond it, which generalises the catalogue's 45 and 90 deg bends;
- ``hand2``: two bends, in the same or the opposite direction, with the straight lengths
  between and beyond them;
- ``straight``; ``helix`` (the paper's +45 deg roll step, one pinch per segment).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from plancore import Calibration, CommandSequence, HardwareLimits, Wire, predict_shape
from plancore.execution import ExecutionNoise, execute
from plancore.shapes import helix_shape, paper_shape

ROBOT_FAMILIES = ("C", "S", "Angled", "Hook")
HAND_FAMILIES = ("J", "hand1", "hand2")
STANDARD_FAMILIES = ROBOT_FAMILIES + ("J",)
# the shortest stretch (segments) each paper shape can be made over
MIN_SEGMENTS = {"C": 2, "S": 2, "Angled": 2, "Hook": 5}
HAND_BEND_RADIUS_MM = 1.0
HAND_STEP_MM = 0.5
# hand-shaping scatter per bend: ASSUMED (no published measurement found); a bend's angle
# (deg, SD), where it sits along the wire (mm, SD), the plane of a second bend relative to
# the first (deg, SD) and a J's radius (relative SD)
HAND_SCATTER = {"angle_deg": 10.0, "position_mm": 0.5, "plane_deg": 10.0,
                "j_radius_rel": 0.15}


@dataclass(frozen=True)
class StudyTip:
    """A tip of the study.

    family : see the module docstring; label : its size for people
    points : (m, 3) mm, the nominal rest shape in the base frame
    commands : the robot's command sequence (robot-shaped tips), else None
    pieces : hand-shaped tips: (length mm, curvature 1/mm, plane rad) from the base, the
        straight shaft first (see :func:`bend_chain`)
    params : the free parameters' values (for the table)
    """

    family: str
    label: str
    points: np.ndarray
    commands: CommandSequence | None = None
    pieces: tuple[tuple[float, float, float], ...] = ()
    params: dict[str, Any] = field(default_factory=dict)

    @property
    def shaped_by(self) -> str:
        """"robot", "hand" or "none" (the straight wire)."""
        if self.commands is not None:
            return "robot"
        return "hand" if self.pieces else "none"

    def realise(self, calibration: Calibration, noise: ExecutionNoise,
                rng: np.random.Generator) -> np.ndarray:
        """One physical wire's rest shape (m, 3) mm: executed, hand-bent with scatter, or
        the nominal shape (straight)."""
        if self.commands is not None:
            return execute(self.commands, calibration, noise, rng).points
        if self.pieces:
            return bend_chain(scatter_pieces(self.pieces, rng, self.family == "J"))
        return self.points


def bend_chain(pieces: tuple[tuple[float, float, float], ...] | list,
               step_mm: float = HAND_STEP_MM) -> np.ndarray:
    """A wire of constant-curvature pieces, sampled every ``step_mm`` (ends kept).

    Parameters
    ----------
    pieces : (length mm, curvature 1/mm, plane rad) from the base; a piece of curvature
        k > 0 in plane 0 turns towards -y (as a positive pinch at roll 0), plane phi turns
        that direction by phi about the local tangent; a plane is relative to the
        previous bent piece's (0 = the same plane and direction)

    Returns
    -------
    (m, 3) float, mm: base at the origin, shaft along +z.
    """
    pts = [np.zeros(3)]
    pos, R = np.zeros(3), np.eye(3)
    ez = np.array([0.0, 0.0, 1.0])
    for length, k, plane in pieces:
        if length <= 0:
            continue
        n = max(int(math.ceil(length / step_mm - 1e-9)), 1)
        ds = length / n
        axis = np.array([math.cos(plane), math.sin(plane), 0.0])
        towards = np.array([math.sin(plane), -math.cos(plane), 0.0])  # axis x z
        for _ in range(n):
            if k == 0.0:
                pos = pos + ds * R[:, 2]
            else:  # the exact arc of angle k ds about the local axis
                a = k * ds
                pos = pos + R @ ((1.0 - math.cos(a)) / k * towards + math.sin(a) / k * ez)
                R = R @ _axis_rotation(axis, a)
            pts.append(pos.copy())
        if k != 0.0:  # later planes are relative to this piece's
            R = R @ _axis_rotation(ez, plane)
    return np.array(pts)


def _axis_rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    x, y, z = axis
    K = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + math.sin(angle) * K + (1.0 - math.cos(angle)) * (K @ K)


def _arc(angle_deg: float, radius_mm: float, plane_rad: float = 0.0
         ) -> tuple[float, float, float]:
    a = math.radians(abs(angle_deg))
    plane = plane_rad + (math.pi if angle_deg < 0 else 0.0)
    return (a * radius_mm, 1.0 / radius_mm, plane)


def _hand_tip(family: str, label: str, bent: list[tuple[float, float, float]],
              length_mm: float, params: dict[str, Any]) -> StudyTip:
    used = sum(p[0] for p in bent)
    if used > length_mm + 1e-9:
        raise ValueError(f"{label}: the bent part ({used:.2f} mm) is longer than the tip")
    pieces = ((length_mm - used, 0.0, 0.0), *bent)
    return StudyTip(family, label, bend_chain(pieces), pieces=pieces, params=params)


def j_tip(radius_mm: float, length_mm: float) -> StudyTip:
    """A J: a 180 deg curve of ``radius_mm`` ending at the tip."""
    return _hand_tip("J", f"R {radius_mm:.2f} mm", [_arc(180.0, radius_mm)], length_mm,
                     {"radius_mm": radius_mm})


def one_bend_tip(angle_deg: float, distal_mm: float, length_mm: float) -> StudyTip:
    """One hand bend of ``angle_deg`` (1 mm bend radius), ``distal_mm`` of straight wire
    beyond it."""
    return _hand_tip("hand1", f"{angle_deg:.0f} deg, L {distal_mm:.1f} mm",
                     [_arc(angle_deg, HAND_BEND_RADIUS_MM), (distal_mm, 0.0, 0.0)],
                     length_mm, {"angle_deg": angle_deg, "distal_mm": distal_mm})


def two_bend_tip(angle1_deg: float, between_mm: float, angle2_deg: float, distal_mm: float,
                 length_mm: float) -> StudyTip:
    """Two hand bends: ``angle1_deg`` (proximal), ``between_mm`` of straight wire, then
    ``angle2_deg`` (negative: the opposite direction, an S) and ``distal_mm`` beyond."""
    label = (f"{angle1_deg:.0f} deg, {between_mm:.1f} mm, {angle2_deg:+.0f} deg, "
             f"L {distal_mm:.1f} mm")
    return _hand_tip("hand2", label, [_arc(angle1_deg, HAND_BEND_RADIUS_MM),
                                      (between_mm, 0.0, 0.0),
                                      _arc(angle2_deg, HAND_BEND_RADIUS_MM),
                                      (distal_mm, 0.0, 0.0)], length_mm,
                     {"angle1_deg": angle1_deg, "between_mm": between_mm,
                      "angle2_deg": angle2_deg, "distal_mm": distal_mm})


def scatter_pieces(pieces: tuple[tuple[float, float, float], ...], rng: np.random.Generator,
                   is_j: bool = False) -> list[tuple[float, float, float]]:
    """A hand-bent copy of ``pieces`` with the :data:`HAND_SCATTER` (seeded).

    Every bend's angle and plane are perturbed (a J's radius instead of its angle) and
    every straight piece between or beyond bends moves its bend by the position scatter;
    the total length is kept by the proximal straight shaft.
    """
    sc = HAND_SCATTER
    out = []
    for i, (length, k, plane) in enumerate(pieces):
        if i == 0:
            out.append([length, k, plane])
            continue
        if k == 0.0:
            out.append([max(length + sc["position_mm"] * rng.standard_normal(), 0.0), k,
                        plane])
        elif is_j:
            r = (1.0 / k) * max(1.0 + sc["j_radius_rel"] * rng.standard_normal(), 0.3)
            out.append([math.pi * r, 1.0 / r, plane])
        else:
            angle = max(length * k + math.radians(sc["angle_deg"]) * rng.standard_normal(),
                        0.0)
            d_plane = math.radians(sc["plane_deg"]) * rng.standard_normal() if i > 1 else 0.0
            out.append([angle / k, k, plane + d_plane])
    total = sum(p[0] for p in pieces)
    out[0][0] = max(total - sum(p[0] for p in out[1:]), 0.0)
    return [tuple(p) for p in out]


def robot_tip(family: str, pinches: int, segments: int, wire: Wire,
              calibration: Calibration) -> StudyTip:
    """The paper's ``family`` over the distal ``segments`` segments, ``pinches`` each, the
    rest of the tip straight."""
    n, l = wire.n_segments, wire.segment_length_mm
    if family == "helix":
        cmd = helix_shape(n=segments, pinches=pinches, segment_length_mm=l)
    else:
        cmd = paper_shape(family, n=segments, pinches=pinches, segment_length_mm=l)
    rest = n - segments
    full = CommandSequence.uniform(np.r_[cmd.rolls_rad, np.zeros(rest)],
                                   np.r_[cmd.counts, np.zeros(rest, dtype=int)], l)
    label = f"{pinches} pinch{'es' if pinches > 1 else ''}" + (
        f", distal {segments * l:g} mm" if rest else "")
    return StudyTip(family, label, predict_shape(full, calibration), commands=full,
                    params={"pinches": pinches, "segments": segments})


def robot_candidates(family: str, wire: Wire, calibration: Calibration,
                     limits: HardwareLimits) -> list[StudyTip]:
    """Every size (1..M pinches) and placement (distal segments) of a paper family."""
    lo = MIN_SEGMENTS[family]
    return [robot_tip(family, m, k, wire, calibration)
            for m in range(1, limits.max_pinches + 1)
            for k in range(lo, wire.n_segments + 1)]


def helix_tip(wire: Wire, calibration: Calibration) -> StudyTip:
    """The paper's in-vitro helix: one pinch per segment, roll step +45 deg."""
    return robot_tip("helix", 1, wire.n_segments, wire, calibration)


def straight_tip(length_mm: float) -> StudyTip:
    return StudyTip("straight", "straight", np.array([[0.0, 0.0, 0.0], [0.0, 0.0, length_mm]]))


def planned_study_tip(commands: CommandSequence, calibration: Calibration, label: str,
                      family: str = "planned") -> StudyTip:
    """A planned tip (its commands through the forward model, material frame)."""
    return StudyTip(family, label, predict_shape(commands, calibration), commands=commands)

"""The tips a navigation study compares, as rest shapes in the base frame.

- the planned tip (its forward model), at its nominal roll (the plan's shaft torque);
- the paper's helix (roll step +45 deg, one pinch per segment: the in-vitro demonstration);
- a straight wire;
- the best size of each standard family (C, S, Angled, Hook of 1..M pinches; the J
  of radius 1..3 mm), sized as a surgeon sizes it: the size closest to the target window
  at its best torque (:func:`plancore.standard_tips.place_catalogue`). Every tip is then
  swept over the same proximal rolls, so the torque a surgeon would choose is not given
  to any of them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from plancore import Calibration, HardwareLimits, Wire, predict_shape
from plancore.shapes import helix_shape
from plancore.standard_tips import place_catalogue, standard_catalogue

STANDARD_FAMILIES = ("C", "S", "Angled", "Hook", "J")


@dataclass(frozen=True)
class CandidateTip:
    """A tip to navigate: name, rest shape (m, 3) mm in the base frame, its family, the
    roll it is meant to be pushed at (rad, None: any) and where it came from."""

    name: str
    points: np.ndarray
    family: str
    nominal_roll_rad: float | None = None
    meta: dict = field(default_factory=dict)


def straight_tip(length_mm: float) -> CandidateTip:
    return CandidateTip("straight", np.array([[0.0, 0.0, 0.0], [0.0, 0.0, length_mm]]),
                        "straight")


def helix_tip(wire: Wire, calibration: Calibration, step_deg: float = 45.0) -> CandidateTip:
    cmd = helix_shape(n=wire.n_segments, pinches=1, segment_length_mm=wire.segment_length_mm,
                      step_deg=step_deg)
    return CandidateTip(f"helix {step_deg:+g} deg", predict_shape(cmd, calibration), "helix",
                        meta={"rolls_deg": np.rad2deg(cmd.rolls_rad).round(2).tolist()})


def standard_tips(target_base: np.ndarray, wire: Wire, calibration: Calibration,
                  limits: HardwareLimits,
                  families: tuple[str, ...] = STANDARD_FAMILIES) -> list[CandidateTip]:
    """The best-fitting size of each family (surgeon's sizing by eye), one tip each."""
    placed = place_catalogue(standard_catalogue(wire, calibration, limits), target_base)
    out: list[CandidateTip] = []
    for fam in families:
        best = next((p for p in placed if p.tip.family == fam), None)
        if best is None:
            continue
        pts = best.tip.points if best.tip.commands is not None else best.tip.dense
        out.append(CandidateTip(f"{fam} ({best.tip.size})", np.asarray(pts, float), fam,
                                best.torque_rad, {"size": best.tip.size,
                                                  "rms_mm": round(best.rms_mm, 4)}))
    return out


def planned_tip(points: np.ndarray, nominal_roll_rad: float, rms_mm: float) -> CandidateTip:
    return CandidateTip("planned", np.asarray(points, float), "planned", nominal_roll_rad,
                        {"rms_mm": round(float(rms_mm), 4)})

"""Rigid alignment (for measured targets of unknown pose) and the shaft rotation Rz."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np


def rz(angle: float) -> np.ndarray:
    """Rotation about the shaft (+z) by ``angle`` rad; (3, 3)."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def kabsch(source: np.ndarray, destination: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Proper rigid transform minimising ``sum_j |R s_j + t - d_j|^2`` (Kabsch).

    Parameters
    ----------
    source, destination : (m, 3) float, mm

    Returns
    -------
    rotation : (3, 3) float, det +1
    translation : (3,) float, mm
    """
    cs, cd = source.mean(axis=0), destination.mean(axis=0)
    h = (source - cs).T @ (destination - cd)
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(vt.T @ u.T)) or 1.0
    rot = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
    return rot, cd - rot @ cs


@dataclass(frozen=True)
class Alignment:
    """How the target was put into the plan's frame: ``plan = rotation @ x + translation``.

    ``x`` is a point of the input target (its own frame); the plan frame is the wire's
    material frame at the shaft (model.md). For ``align="base"`` the rotation is a
    rotation about the shaft by ``-global_roll_rad`` (times the shaft rotation if a
    shaft direction was given) and the translation moves the target's first point to
    the origin. For ``align="rigid"`` it is the fitted rigid transform.

    Attributes
    ----------
    mode : str
        ``"base"`` or ``"rigid"``.
    rotation : (3, 3) float
    translation_mm : (3,) float, mm
    global_roll_rad : float, rad
        The roll gamma about the shaft that maps the plan's frame onto the target's
        (operator's shaft torque, never sent to the robot). 0 for ``"rigid"``, whose
        rotation contains it.
    base_offset_mm : float, mm
        Distance of the aligned target's first point from the base (0 for ``"base"``;
        the rigid fit includes the base point, the reported errors leave it out).
    """

    mode: str
    rotation: np.ndarray
    translation_mm: np.ndarray
    global_roll_rad: float
    base_offset_mm: float = 0.0

    def apply(self, points: np.ndarray) -> np.ndarray:
        """Input-frame points (m, 3) mm -> plan frame (m, 3) mm."""
        return np.asarray(points, dtype=float) @ self.rotation.T + self.translation_mm

    def to_input_frame(self, points: np.ndarray) -> np.ndarray:
        """Plan-frame points (m, 3) mm -> the input target's frame (inverse of ``apply``)."""
        return (np.asarray(points, dtype=float) - self.translation_mm) @ self.rotation

    def to_dict(self) -> dict[str, Any]:
        return {
            "mode": self.mode,
            "rotation": self.rotation.tolist(),
            "translation_mm": self.translation_mm.tolist(),
            "global_roll_rad": self.global_roll_rad,
            "global_roll_deg": math.degrees(self.global_roll_rad),
            "base_offset_mm": self.base_offset_mm,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Alignment:
        return cls(str(d["mode"]), np.array(d["rotation"], dtype=float),
                   np.array(d["translation_mm"], dtype=float), float(d["global_roll_rad"]),
                   float(d.get("base_offset_mm", 0.0)))

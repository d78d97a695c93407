"""What a camera measures of the shaped part, and its noise model.

After the pinches of segment j the bent part (segments j..1) protrudes past the bend
point, held by the Stabilizer. A measurement is the positions of its joints
``p_j, ..., p_1`` (tip last) in the robot's **lab frame**: origin at the bend point (the
Stabilizer edge), +z along the shaft towards the tip, x the pinch axis (a pinch bends
about lab +x, so the latest bend lies in the lab y-z plane). The nozzle sits at its
commanded roll; the lab frame is the wire's material frame turned by minus the roll
the nozzle really has (``plancore.process``), which the host does not know exactly.

Two modes:

- ``"3d"``: x, y, z of each joint (a stereo pair or two orthogonal views);
- ``"plane"``: one camera looking along lab x onto the y-z plane (the paper measured in
  a plane): y, z of each joint.

Noise: independent Gaussian, ``sigma_mm`` per point and axis.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .._errors import InvalidValueError, check_finite_scalar, check_int

MODES = ("3d", "plane")
#: the lab axes a mode measures (indices into x, y, z)
MODE_AXES = {"3d": (0, 1, 2), "plane": (1, 2)}


def check_mode(mode: str) -> str:
    if mode not in MODES:
        raise InvalidValueError(f"camera mode = {mode!r} is invalid; allowed: one of {MODES}")
    return mode


def project(points_lab_mm: np.ndarray, mode: str) -> np.ndarray:
    """(..., 3) lab points -> (..., d) measured coordinates, d = 3 or 2."""
    return np.asarray(points_lab_mm, dtype=float)[..., list(MODE_AXES[check_mode(mode)])]


@dataclass(frozen=True)
class Measurement:
    """One camera frame of the bent part.

    Attributes
    ----------
    segments_bent : int, j (the joints p_j .. p_1 are measured)
    points_mm : (j, d) float, mm, lab frame, joint p_j first, tip p_1 last; d = 3 for
        ``"3d"`` (x, y, z), 2 for ``"plane"`` (y, z)
    sigma_mm : float, mm, standard deviation per point and axis
    mode : ``"3d"`` or ``"plane"``
    """

    segments_bent: int
    points_mm: np.ndarray
    sigma_mm: float
    mode: str = "3d"

    def __post_init__(self) -> None:
        j = check_int("measurement.segments_bent", self.segments_bent, low=1)
        mode = check_mode(self.mode)
        d = len(MODE_AXES[mode])
        try:
            pts = np.array(self.points_mm, dtype=float)
        except (TypeError, ValueError):
            raise InvalidValueError("measurement.points_mm: expected numbers") from None
        if pts.shape != (j, d):
            raise InvalidValueError(
                f"measurement.points_mm: expected {j} row{'s' if j > 1 else ''} (one per "
                f"joint, p_{j} first, the tip last) of {d} coordinates "
                f"({'x y z' if d == 3 else 'y z'}, mm) after {j} bent segment"
                f"{'s' if j > 1 else ''}, got shape {pts.shape}")
        if not np.all(np.isfinite(pts)):
            raise InvalidValueError("measurement.points_mm: contains NaN or infinity")
        sigma = check_finite_scalar("measurement.sigma_mm", self.sigma_mm, low=0,
                                    low_open=True)
        pts.setflags(write=False)
        object.__setattr__(self, "points_mm", pts)
        object.__setattr__(self, "sigma_mm", sigma)
        object.__setattr__(self, "segments_bent", j)

    def to_dict(self) -> dict[str, Any]:
        return {"segments_bent": self.segments_bent, "mode": self.mode,
                "sigma_mm": self.sigma_mm, "points_mm": self.points_mm.tolist()}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Measurement:
        try:
            return cls(int(d["segments_bent"]), np.asarray(d["points_mm"], dtype=float),
                       float(d["sigma_mm"]), str(d.get("mode", "3d")))
        except (KeyError, TypeError, ValueError) as exc:
            raise InvalidValueError(f"measurement: {exc}") from None


def simulate_measurement(lab_points_mm: np.ndarray, sigma_mm: float, mode: str,
                         rng: np.random.Generator) -> Measurement:
    """A noisy camera frame of a known wire.

    Parameters
    ----------
    lab_points_mm : (j+1, 3) float, mm, the protruding wire in the lab frame, row 0 the
        bend point, last row the tip (``WireProcessState.points``)
    sigma_mm : float, mm, noise per point and axis
    mode : ``"3d"`` or ``"plane"``
    rng : numpy Generator
    """
    pts = np.asarray(lab_points_mm, dtype=float)[1:]
    meas = project(pts, mode)
    meas = meas + sigma_mm * rng.standard_normal(meas.shape)
    return Measurement(pts.shape[0], meas, sigma_mm, mode)

"""The planner's base frame for a tip window (model.md): origin at the window's proximal
end (the Stabilizer), +z along the shaft, i.e. the path's tangent just proximal to the
window. The in-plane axes are a gauge choice: +y points away from the tip's sideways
displacement, so that a planar bend appears as a positive bend at roll 0 (which turns
the tip towards -y); the operator's roll gamma absorbs any other choice.
"""

from __future__ import annotations

import numpy as np

# the shaft direction is the chord over this length just proximal to the window
SHAFT_TANGENT_MM = 3.0
# when the window starts at the path's start, the tangent is taken over its first mm
START_TANGENT_MM = 1.0


def _at(points: np.ndarray, s: np.ndarray, q: float) -> np.ndarray:
    return np.array([np.interp(q, s, points[:, k]) for k in range(3)])


def shaft_direction(points: np.ndarray, s: np.ndarray, s_start: float) -> np.ndarray:
    """Unit shaft direction (3,) at arc length ``s_start`` of a path (points (m, 3) mm)."""
    back = min(SHAFT_TANGENT_MM, s_start)
    if back >= 0.25:
        d = _at(points, s, s_start) - _at(points, s, s_start - back)
    else:
        d = _at(points, s, min(s_start + START_TANGENT_MM, s[-1])) - _at(points, s, s_start)
    return d / np.linalg.norm(d)


def base_frame(origin: np.ndarray, shaft: np.ndarray, tip: np.ndarray) -> np.ndarray:
    """4x4 transform ``T`` with ``p_patient = T @ [p_base, 1]`` (rotation columns x, y, z)."""
    z = shaft / np.linalg.norm(shaft)
    side = (tip - origin) - ((tip - origin) @ z) * z
    if np.linalg.norm(side) < 1e-9:
        helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        side = helper - (helper @ z) * z
    y = -side / np.linalg.norm(side)
    x = np.cross(y, z)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, y, z, origin
    return T


def to_base(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Patient points (m, 3) -> base frame (m, 3)."""
    return (np.asarray(points, dtype=float) - T[:3, 3]) @ T[:3, :3]


def to_patient(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Base-frame points (m, 3) -> patient coordinates (m, 3)."""
    return np.asarray(points, dtype=float) @ T[:3, :3].T + T[:3, 3]

"""The tube-bending industry's XYZ -> LRA conversion, the planner's analytic start.

At each joint of the resampled target, the turning angle between consecutive chords is
the bend theta_k and the dihedral angle of the new chord about the incoming one, read in
the frame transported along the chain, is the roll phi_k. For a target that the model can
reach exactly (a polyline with chords equal to the feeds) this inverts the forward model.
Rounding theta_k / theta_star to the nearest count gives baseline (a) of the benchmark.
"""

from __future__ import annotations

import numpy as np

from ..kinematics import bend_matrix


def _direction_in_frame(frame: np.ndarray, chord: np.ndarray) -> tuple[float, float]:
    """Roll (rad) and bend (rad) that turn the frame's +z onto ``chord``."""
    norm = float(np.linalg.norm(chord))
    v = frame.T @ (chord / norm) if norm > 0 else np.array([0.0, 0.0, 1.0])
    lateral = float(np.hypot(v[0], v[1]))
    theta = float(np.arctan2(lateral, v[2]))  # accurate for small bends, unlike arccos
    # B(phi, theta) e3 = (sin theta sin phi, -sin theta cos phi, cos theta)
    phi = float(np.arctan2(v[0], -v[1])) if lateral > 1e-14 else 0.0
    return phi, theta


def lra_conversion(points_mm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Continuous rolls and bend angles that reproduce the target's chord directions.

    Parameters
    ----------
    points_mm : (n+1, 3) float, mm, base first, in the base frame (shaft along +z)

    Returns
    -------
    rolls : (n,) float, rad, segment 1 (tip) first
    bends : (n,) float, rad, segment 1 first
    """
    pts = np.asarray(points_mm, dtype=float)
    n = pts.shape[0] - 1
    rolls, bends = np.zeros(n), np.zeros(n)
    frame = np.eye(3)
    prev_roll = 0.0
    for i in range(n):  # base to tip: segment k = n - i
        phi, theta = _direction_in_frame(frame, pts[i + 1] - pts[i])
        if theta < 1e-12:
            phi = prev_roll  # straight: the roll is undefined, keep the nozzle still
        rolls[n - 1 - i], bends[n - 1 - i] = phi, theta
        frame = frame @ bend_matrix(phi, theta)
        prev_roll = phi
    return rolls, bends


def lra_bend_vectors(points_mm: np.ndarray, theta_per_pinch_rad: float,
                     max_pinches: float) -> np.ndarray:
    """The LRA conversion as bend vectors in pinches, clipped to ``|u_k| <= max_pinches``.

    Returns
    -------
    (n, 2) float, pinches
    """
    rolls, bends = lra_conversion(points_mm)
    counts = np.minimum(bends / theta_per_pinch_rad, max_pinches)
    return np.column_stack([counts * np.cos(rolls), counts * np.sin(rolls)])


def lra_commands(points_mm: np.ndarray, theta_per_pinch_rad: float, max_pinches: int, *,
                 rederive: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Baseline (a): the LRA conversion with counts rounded to the nearest pinch.

    Parameters
    ----------
    points_mm : (n+1, 3) float, mm, base first, base frame
    theta_per_pinch_rad : float, rad
    max_pinches : int
    rederive : bool
        False: the plain conversion (angles from the target alone). True: walk the chain
        with the bends actually executed (rounded counts) and re-derive each roll and
        count from the frame reached so far, a stronger variant.

    Returns
    -------
    rolls : (n,) float, rad, segment 1 first (continuous; quantise for the hardware)
    counts : (n,) int, segment 1 first
    """
    pts = np.asarray(points_mm, dtype=float)
    n = pts.shape[0] - 1
    if not rederive:
        rolls, bends = lra_conversion(pts)
        counts = np.clip(np.rint(bends / theta_per_pinch_rad), 0, max_pinches).astype(int)
        return rolls, counts
    rolls, counts = np.zeros(n), np.zeros(n, dtype=int)
    frame = np.eye(3)
    prev_roll = 0.0
    for i in range(n):
        phi, theta = _direction_in_frame(frame, pts[i + 1] - pts[i])
        m = int(np.clip(np.rint(theta / theta_per_pinch_rad), 0, max_pinches))
        phi = phi if m > 0 else prev_roll
        rolls[n - 1 - i], counts[n - 1 - i] = phi, m
        frame = frame @ bend_matrix(phi, m * theta_per_pinch_rad)
        prev_roll = phi
    return rolls, counts

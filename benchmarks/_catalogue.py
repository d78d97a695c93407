"""Seeded catalogue of smooth tip targets the model cannot hit exactly (mm, base first).

Every curve starts at the origin tangent to the shaft (+z), is sampled densely (0.05 mm)
and has the requested arc length. Used by ``bench_planner.py``.
"""

from __future__ import annotations

import math

import numpy as np

from plancore.planner._target import rotation_to_z

_DS = 0.05  # sampling step along the curve, mm


def _integrate(curvature: np.ndarray, torsion: np.ndarray, ds: float) -> np.ndarray:
    """Frenet-Serret integration (exact rotation per step) from tangent +z, normal -y."""
    frame = np.array([[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [-1.0, 0.0, 0.0]])  # T, N, B rows
    frame[2] = np.cross(frame[0], frame[1])
    pts = [np.zeros(3)]
    for k, t in zip(curvature, torsion, strict=True):
        # Darboux vector w = t T + k B; rotate the frame by |w| ds about it
        w = t * frame[0] + k * frame[2]
        a = float(np.linalg.norm(w)) * ds
        mid = frame[0]
        if a > 0:
            axis = w / np.linalg.norm(w)
            # midpoint tangent for second-order position accuracy
            half = _rotate(frame, axis, a / 2)[0]
            frame = _rotate(frame, axis, a)
            mid = half
        pts.append(pts[-1] + ds * mid)
    return np.array(pts)


def _rotate(frame: np.ndarray, axis: np.ndarray, angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return frame * c + np.cross(axis, frame) * s + np.outer(frame @ axis, axis) * (1 - c)


def _piecewise(pieces: list[tuple[float, float, float]]) -> np.ndarray:
    """Curve from (length mm, curvature 1/mm, torsion 1/mm) pieces."""
    k, t = [], []
    for length, kappa, tau in pieces:
        steps = max(1, round(length / _DS))
        k += [kappa] * steps
        t += [tau] * steps
    return _integrate(np.array(k), np.array(t), _DS)


def arc(radius: float, length: float) -> np.ndarray:
    return _piecewise([(length, 1.0 / radius, 0.0)])


def j_tip(straight: float, angle_deg: float, length: float) -> np.ndarray:
    rest = length - straight
    return _piecewise([(straight, 0.0, 0.0), (rest, math.radians(angle_deg) / rest, 0.0)])


def s_curve(radius: float, length: float) -> np.ndarray:
    half = length / 2
    # proximal arc one way; a torsion spike would be needed to flip the plane, so the
    # flip is a curvature sign change in the same plane
    return _piecewise([(half, 1.0 / radius, 0.0), (half, -1.0 / radius, 0.0)])


def shepherds_hook(straight: float, angle_deg: float, length: float) -> np.ndarray:
    return j_tip(straight, angle_deg, length)


def helix(radius: float, pitch: float, length: float) -> np.ndarray:
    """Helix of the given radius and pitch (mm), right-handed, turned to start along +z."""
    b = pitch / (2 * math.pi)
    speed = math.hypot(radius, b)
    t = np.arange(0.0, length / speed + 1e-12, _DS / speed)
    t = np.append(t[t < length / speed], length / speed)
    p = np.column_stack([radius * np.cos(t) - radius, radius * np.sin(t), b * t])
    tangent0 = np.array([0.0, radius, b]) / speed
    return p @ rotation_to_z(tangent0).T


def random_smooth(rng: np.random.Generator, length: float, max_curvature: float = 0.28
                  ) -> np.ndarray:
    """Smooth random 3D curve: curvature and torsion as random low-order Fourier series."""
    steps = round(length / _DS)
    s = np.arange(steps) * _DS / length
    def series(scale: float) -> np.ndarray:
        a = rng.normal(0, 1, 4)
        ph = rng.uniform(0, 2 * math.pi, 4)
        return scale * sum(a[i] * np.cos((i + 1) * math.pi * s + ph[i]) for i in range(4)) / 2
    kappa = np.clip(0.12 + series(0.08), 0.0, max_curvature)
    tau = series(0.15)
    return _integrate(kappa, tau, _DS)


def catalogue(length: float, rng: np.random.Generator, n_random: int = 8
              ) -> list[tuple[str, np.ndarray]]:
    """The named targets of the benchmark for one tip length (mm)."""
    s = length / 20.0  # scale lengths from the 20 mm design
    out: list[tuple[str, np.ndarray]] = []
    for r in (4, 6, 8, 12, 20):
        out.append((f"arc R{r}", arc(r * s, length)))
    for a in (45, 90, 135):
        out.append((f"J {a}deg", j_tip(8 * s, a, length)))
    for r in (8, 12):
        out.append((f"S R{r}", s_curve(r * s, length)))
    for a, st in ((180, 8), (200, 6)):
        out.append((f"hook {a}deg", shepherds_hook(st * s, a, length)))
    for r, c in ((2, 10), (3, 15), (4, 20), (5, 30)):
        out.append((f"helix r{r} p{c}", helix(r * s, c * s, length)))
    for i in range(n_random):
        out.append((f"random {i}", random_smooth(rng, length)))
    return out

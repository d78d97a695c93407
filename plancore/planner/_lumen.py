"""The vessel lumen as a constraint on the whole wire: description, model, clearance.

A :class:`Lumen` is what a caller (``anatomy``) hands to the planner, in the frame of the
target points it plans: the local centerline of the path window with its radius (a tube),
the wire radius and the clearance margin, and optionally the exact signed distance to the
vessel wall (a callable, e.g. against the mesh). plancore knows nothing of meshes.

Clearance of a point of the wire axis = distance to the wall - wire radius (mm, < 0: the
wire cuts the wall). The constraint is ``clearance >= margin`` everywhere along the wire,
checked at sample points along every straight segment (a corner of the vessel can leave
the lumen between two joints that are inside), not only at the joints.

The smooth model used by the NLP and the roll polish (:class:`LumenModel`): a sample point
p with centerline foot point c, unit tangent t and effective radius r_eff keeps

    clearance(p) = r_eff - |(I - t t^T)(p - c)| - wire_radius   >= margin,

the distance to the local tangent line of the centerline. The foot points and the mesh
correction ``r_eff = r(c) - (tube clearance - wall clearance)`` are refreshed at the
current shape between solves (:meth:`LumenModel.refresh`), so that at a converged plan
the model agrees with the wall distance (the mesh) at every sample point.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .._errors import InvalidValueError, check_finite_scalar, check_points

WallDistance = Callable[[np.ndarray], np.ndarray]

# sample points per straight segment (fractions j / SAMPLES_PER_SEGMENT, j = 1..q)
SAMPLES_PER_SEGMENT = 6
# the model's bound sits this far inside the margin: between its samples (a segment may be
# 5 mm long) the clearance of a straight segment in a curved vessel dips a little, mm
MODEL_BUFFER_MM = 0.005
# spacing of the reported clearance profile along the wire, mm
PROFILE_SPACING_MM = 0.05
# smoothing of the tube distance at the centerline (mm): sqrt(d^2 + eps^2)
_EPS_MM = 1e-4
# a constraint is reported active when its clearance is within this of the margin, mm
ACTIVE_TOLERANCE_MM = 0.01
# feasibility tolerance on the clearance, mm
FEASIBILITY_TOLERANCE_MM = 1e-3


@dataclass(frozen=True)
class Lumen:
    """The lumen around a tip target, in the frame of the target points.

    Parameters
    ----------
    centerline_mm : (N, 3) float, mm
        Centerline of the path through the window (base first), a little beyond it on
        both ends; the same frame as the target points given to the planner.
    radius_mm : (N,) float, mm
        Lumen radius at each centerline point (maximal inscribed sphere).
    wire_radius_mm : float, mm
        Half the wire's diameter.
    margin_mm : float, mm
        Clearance the wire keeps from the wall beyond its radius (>= 0).
    wall_distance : callable, optional
        ``wall_distance(points (m, 3) mm) -> (m,) mm``: signed distance from the wire
        axis to the vessel wall, > 0 inside the lumen, in the same frame. When given, the
        tube model is refined against it and the reported clearance comes from it.
    source : str
        What it was built from (for the plan document).
    """

    centerline_mm: np.ndarray
    radius_mm: np.ndarray
    wire_radius_mm: float
    margin_mm: float = 0.0
    wall_distance: WallDistance | None = field(default=None, compare=False, repr=False)
    source: str = ""

    def __post_init__(self) -> None:
        c = check_points("lumen.centerline_mm", self.centerline_mm)
        r = np.asarray(self.radius_mm, dtype=float).reshape(-1)
        if r.shape[0] != c.shape[0] or not np.all(np.isfinite(r)) or np.any(r <= 0):
            raise InvalidValueError(f"lumen.radius_mm: expected {c.shape[0]} finite radii "
                                    "> 0 mm, one per centerline point")
        object.__setattr__(self, "centerline_mm", c)
        object.__setattr__(self, "radius_mm", r)
        object.__setattr__(self, "wire_radius_mm", check_finite_scalar(
            "lumen.wire_radius_mm", self.wire_radius_mm, low=0, low_open=True))
        object.__setattr__(self, "margin_mm", check_finite_scalar(
            "lumen.margin_mm", self.margin_mm, low=0))
        if self.wall_distance is not None and not callable(self.wall_distance):
            raise InvalidValueError("lumen.wall_distance: expected a callable "
                                    "points (m, 3) -> signed distances (m,)")

    @property
    def required_distance_mm(self) -> float:
        """Distance the wire axis keeps from the wall: wire radius + margin, mm."""
        return self.wire_radius_mm + self.margin_mm

    def transformed(self, rotation: np.ndarray, origin: np.ndarray) -> Lumen:
        """The same lumen in the frame ``x' = rotation @ (x - origin)``."""
        rot = np.asarray(rotation, dtype=float)
        org = np.asarray(origin, dtype=float)
        wall = self.wall_distance
        moved = None
        if wall is not None:
            def moved(points: np.ndarray) -> np.ndarray:
                return np.asarray(wall(np.asarray(points) @ rot + org), dtype=float)
        return Lumen((self.centerline_mm - org) @ rot.T, self.radius_mm, self.wire_radius_mm,
                     self.margin_mm, moved, self.source)

    def wall_clearance(self, points: np.ndarray) -> np.ndarray:
        """Clearance (wall distance - wire radius) of points (m, 3): from ``wall_distance``
        when given, else from the tube (closest centerline point). (m,) mm."""
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        if self.wall_distance is not None:
            return np.asarray(self.wall_distance(pts), dtype=float) - self.wire_radius_mm
        foot = closest_on_polyline(self.centerline_mm, pts)
        return (foot.radius(self.radius_mm) - foot.distance) - self.wire_radius_mm

    def to_dict(self) -> dict:
        return {"source": self.source, "wire_radius_mm": self.wire_radius_mm,
                "margin_mm": self.margin_mm,
                "required_clearance_mm": self.margin_mm,
                "refined_against_wall": self.wall_distance is not None,
                "n_centerline_points": int(self.centerline_mm.shape[0]),
                "min_radius_mm": float(self.radius_mm.min())}


@dataclass(frozen=True)
class _Foot:
    """Closest points on a polyline: segment index, fraction, point, tangent, distance."""

    seg: np.ndarray
    frac: np.ndarray
    point: np.ndarray
    tangent: np.ndarray
    distance: np.ndarray

    def radius(self, radii: np.ndarray) -> np.ndarray:
        return (1 - self.frac) * radii[self.seg] + self.frac * radii[self.seg + 1]


def closest_on_polyline(line: np.ndarray, points: np.ndarray) -> _Foot:
    """Closest point of a polyline (N, 3) to each of points (m, 3), brute force."""
    a, b = line[:-1], line[1:]
    ab = b - a
    ll = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300)
    ap = points[:, None, :] - a[None]
    t = np.clip(np.einsum("mij,ij->mi", ap, ab) / ll, 0.0, 1.0)
    proj = a[None] + t[..., None] * ab[None]
    d2 = np.einsum("mij,mij->mi", points[:, None] - proj, points[:, None] - proj)
    seg = np.argmin(d2, axis=1)
    rows = np.arange(points.shape[0])
    tan = ab[seg] / np.sqrt(ll[seg])[:, None]
    return _Foot(seg, t[rows, seg], proj[rows, seg], tan, np.sqrt(d2[rows, seg]))


def sample_matrix(n: int, per_segment: int = SAMPLES_PER_SEGMENT) -> tuple[np.ndarray,
                                                                             np.ndarray]:
    """Sample points along the n straight segments as linear maps of the joints.

    Points are base first (row 0 = base, row n = tip); chord i runs from row i to i + 1
    (segment n - i). Samples at fractions j / q, j = 1..q of every chord, so the joints
    p_n..p_1 are included and the base (fixed on the centerline) is not.

    Returns
    -------
    A : (n q, n + 1) float, samples = A @ points
    where : (n q, 2) float, (chord index i, fraction) of each sample
    """
    q = int(per_segment)
    a = np.zeros((n * q, n + 1))
    where = np.zeros((n * q, 2))
    for i in range(n):
        for j in range(1, q + 1):
            f = j / q
            row = i * q + j - 1
            a[row, i] = 1 - f
            a[row, i + 1] = f
            where[row] = (i, f)
    return a, where


def along_wire(chord_lengths_mm: np.ndarray, spacing_mm: float = PROFILE_SPACING_MM
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points every ``spacing_mm`` (at most) along the n straight chords of a wire, as
    linear maps of its joints: the clearance profile's sampling (:func:`lumen_report`, and
    the executed wires of :mod:`plancore.robust`, many shapes at once).

    Chord i runs from base-first joint i to i + 1 (segment n - i); a chord of length L
    gets ``max(2, ceil(L / spacing) + 1)`` evenly spaced points, its first point left out
    after chord 0 (the joints are shared), so the base and every joint are included.

    Parameters
    ----------
    chord_lengths_mm : (n,) float, mm, base-first chord lengths (the feeds, tip last)
    spacing_mm : float, mm

    Returns
    -------
    A : (m, n + 1) float, points = A @ joints (joints base first)
    chord : (m,) int, the chord of each point
    frac : (m,) float, its fraction along the chord
    """
    rows_c, rows_t = [], []
    for i, length in enumerate(np.asarray(chord_lengths_mm, dtype=float)):
        k = max(2, math.ceil(float(length) / spacing_mm) + 1)
        t = np.linspace(0.0, 1.0, k)[(0 if i == 0 else 1):]
        rows_c.append(np.full(t.size, i))
        rows_t.append(t)
    chord = np.concatenate(rows_c)
    frac = np.concatenate(rows_t)
    a = np.zeros((chord.size, len(chord_lengths_mm) + 1))
    idx = np.arange(chord.size)
    a[idx, chord] = 1 - frac
    a[idx, chord + 1] += frac
    return a, chord, frac


class LumenModel:
    """The smooth lumen constraint for one plan's sample layout (n segments).

    Holds, per sample point, the centerline foot point ``c`` (S, 3), unit tangent ``t``
    (S, 3) and the bound ``b = r_eff - wire radius - margin`` (S,) on the distance to the
    tangent line; :meth:`refresh` recomputes them at a shape. Everything in the planner's
    working frame.

    Parameters
    ----------
    lumen : Lumen, in the working frame
    n : int
    """

    def __init__(self, lumen: Lumen, n: int, per_segment: int = SAMPLES_PER_SEGMENT) -> None:
        self.lumen = lumen
        self.n = n
        self.a, self.where = sample_matrix(n, per_segment)
        s = self.a.shape[0]
        self.foot = np.zeros((s, 3))
        self.tangent = np.tile([0.0, 0.0, 1.0], (s, 1))
        self.bound = np.full(s, np.inf)
        self.correction = np.zeros(s)

    @property
    def n_samples(self) -> int:
        return self.a.shape[0]

    def samples(self, points: np.ndarray) -> np.ndarray:
        """(..., n+1, 3) joints -> (..., S, 3) sample points."""
        return np.einsum("sj,...jk->...sk", self.a, points)

    def refresh(self, points: np.ndarray) -> float:
        """Foot points and mesh correction at the shape ``points`` (n+1, 3).

        Returns the largest change of the model's clearance at the samples (mm), a
        measure of how far the model had moved from the wall at this shape.
        """
        lum = self.lumen
        x = self.samples(np.asarray(points, dtype=float))
        old = self.clearance(points[None])[0] if np.all(np.isfinite(self.bound)) else None
        foot = closest_on_polyline(lum.centerline_mm, x)
        self.foot, self.tangent = foot.point, foot.tangent
        radius = foot.radius(lum.radius_mm)
        tube = radius - self._line_distance(x) - lum.wire_radius_mm
        if lum.wall_distance is not None:
            wall = np.asarray(lum.wall_distance(x), dtype=float) - lum.wire_radius_mm
            self.correction = tube - wall
        else:
            self.correction = np.zeros_like(tube)
        self.bound = radius - self.correction - lum.required_distance_mm - MODEL_BUFFER_MM
        new = self.clearance(points[None])[0]
        return math.inf if old is None else float(np.max(np.abs(new - old)))

    def _line_distance(self, x: np.ndarray) -> np.ndarray:
        d = x - self.foot
        along = np.einsum("...sk,sk->...s", d, self.tangent)
        perp = d - along[..., None] * self.tangent
        return np.sqrt(np.einsum("...sk,...sk->...s", perp, perp) + _EPS_MM**2)

    def clearance(self, points: np.ndarray) -> np.ndarray:
        """Model clearance minus the margin (and MODEL_BUFFER_MM) at the samples:
        (K, n+1, 3) -> (K, S) mm; >= 0 where the constraint holds.
        """
        return self.bound - self._line_distance(self.samples(points))

    def violation(self, points: np.ndarray) -> np.ndarray:
        """Largest constraint violation of each shape (K, n+1, 3) -> (K,) mm (0 = inside)."""
        return np.maximum(0.0, -self.clearance(points).min(axis=1))

    def penalty(self, points: np.ndarray, d_points: np.ndarray, weight: float,
                buffer_mm: float) -> tuple[np.ndarray, np.ndarray]:
        """Least-squares penalty residuals ``sqrt(w) max(0, buffer - clearance)`` and their
        Jacobian.

        Parameters
        ----------
        points : (K, n+1, 3) float, mm
        d_points : (K, n+1, 3, nv) float, d points / d variables
        weight : float, 1 / mm^2 scale of the penalty (relative to the mean squared error)
        buffer_mm : float, the penalty starts this far inside the constraint

        Returns
        -------
        r : (K, S) float
        J : (K, S, nv) float
        """
        x = self.samples(points)
        dx = np.einsum("sj,kjcv->kscv", self.a, d_points)
        d = x - self.foot[None]
        along = np.einsum("ksc,sc->ks", d, self.tangent)
        perp = d - along[..., None] * self.tangent[None]
        dist = np.sqrt(np.einsum("ksc,ksc->ks", perp, perp) + _EPS_MM**2)
        short = buffer_mm - (self.bound[None] - dist)  # > 0: inside the buffer zone
        active = short > 0
        sw = math.sqrt(weight)
        r = np.where(active, sw * short, 0.0)
        # d dist / d x = perp / dist (perp is already orthogonal to t)
        grad = perp / dist[..., None]
        jac = np.einsum("ksc,kscv->ksv", grad, dx) * sw
        jac = np.where(active[..., None], jac, 0.0)
        return r, jac


# penalty of the discrete stage: weight (1/mm^2 against the mean squared error in mm^2)
# and how far inside the constraint it starts (mm), so that penalised optima stay feasible
PENALTY_WEIGHT = 1e4
PENALTY_BUFFER_MM = 0.01


@dataclass(frozen=True)
class LumenPenalty:
    """The lumen constraint as least-squares penalty residuals for the discrete stage.

    The rounding, local search and roll polish rank plans by ``cost + penalty``: a plan
    that gains RMS by cutting into the wall loses far more in penalty (the search never
    trades clearance for RMS), and the penalty is zero for every plan that keeps the
    clearance plus ``buffer_mm``.

    Attributes
    ----------
    model : LumenModel
    weight : float, 1/mm^2
    buffer_mm : float, mm
    """

    model: LumenModel
    weight: float = PENALTY_WEIGHT
    buffer_mm: float = PENALTY_BUFFER_MM

    def residual_jacobian(self, points: np.ndarray, d_points: np.ndarray
                          ) -> tuple[np.ndarray, np.ndarray]:
        """(K, n+1, 3), (K, n+1, 3, nv) -> residuals (K, S), Jacobian (K, S, nv)."""
        return self.model.penalty(points, d_points, self.weight, self.buffer_mm)

    def cost(self, points: np.ndarray) -> np.ndarray:
        """Penalty of each shape (K, n+1, 3) -> (K,), in the units of the cost (mm^2)."""
        short = self.buffer_mm - self.model.clearance(points)
        return self.weight * np.sum(np.maximum(short, 0.0) ** 2, axis=1)

    def violation(self, points: np.ndarray) -> np.ndarray:
        """Largest violation of the clearance margin, (K, n+1, 3) -> (K,) mm."""
        return self.model.violation(points)

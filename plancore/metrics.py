"""Error measures of model.md: per-point errors at equal arc length, min, max, mean, RMS."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ._errors import InvalidValueError, check_points


@dataclass(frozen=True)
class ShapeErrors:
    """Point-by-point deviation of a predicted shape from a reference, mm.

    Attributes
    ----------
    per_point : (n,) float, mm
        ``e_k`` for the joints p_n .. p_1, ordered base to tip (the base is left out).
    min, max, mean, rms : float, mm
    """

    per_point: np.ndarray
    min: float
    max: float
    mean: float
    rms: float

    @classmethod
    def from_per_point(cls, e: np.ndarray) -> ShapeErrors:
        e = np.asarray(e, dtype=float)
        return cls(e, float(e.min()), float(e.max()), float(e.mean()),
                   float(np.sqrt(np.mean(e**2))))

    def to_dict(self) -> dict[str, Any]:
        return {"per_point_mm": self.per_point.tolist(), "min_mm": self.min,
                "max_mm": self.max, "mean_mm": self.mean, "rms_mm": self.rms}


def arc_length(points: np.ndarray) -> np.ndarray:
    """Cumulative arc length along a polyline; (m, 3) mm -> (m,) mm, starting at 0."""
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(seg)])


def resample_at_arc_length(points: np.ndarray, s_query: np.ndarray) -> np.ndarray:
    """Linear interpolation of a polyline at arc lengths ``s_query``.

    Parameters
    ----------
    points : (m, 3) float, mm
    s_query : (q,) float, mm, inside [0, total length] (clipped)

    Returns
    -------
    (q, 3) float, mm
    """
    pts = check_points("points", points)
    s = arc_length(pts)
    if s[-1] <= 0:
        raise InvalidValueError("points: polyline has zero length")
    keep = np.concatenate([[True], np.diff(s) > 0])  # drop repeated points
    s, pts = s[keep], pts[keep]
    q = np.clip(np.asarray(s_query, dtype=float), 0.0, s[-1])
    return np.column_stack([np.interp(q, s, pts[:, j]) for j in range(3)])


def project_to_plane(points: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """Remove the component along ``normal`` (for planar, camera-plane errors)."""
    nrm = np.asarray(normal, dtype=float)
    nrm = nrm / np.linalg.norm(nrm)
    return points - np.outer(points @ nrm, nrm)


def shape_errors(
    predicted: np.ndarray,
    reference: np.ndarray,
    *,
    plane_normal: np.ndarray | None = None,
) -> ShapeErrors:
    """Compare two shapes point by point at equal arc length, base left out.

    Parameters
    ----------
    predicted : (n+1, 3) float, mm, base first
    reference : (m, 3) float, mm, base first, in the same base frame. With ``m == n+1``
        its rows are taken as its own joints (joint k of each wire sits at the same arc
        length along that wire); otherwise it is resampled by its own arc length at the
        predicted shape's joint arc lengths.
    plane_normal : (3,) float, optional
        Measure errors in the plane perpendicular to this vector (the paper's
        photographs), instead of in 3D.

    Returns
    -------
    ShapeErrors with n per-point errors, base to tip.
    """
    pred = check_points("predicted", predicted)
    ref = check_points("reference", reference)
    if ref.shape != pred.shape:
        ref = resample_at_arc_length(ref, arc_length(pred))
    diff = pred[1:] - ref[1:]
    if plane_normal is not None:
        diff = project_to_plane(diff, plane_normal)
    return ShapeErrors.from_per_point(np.linalg.norm(diff, axis=1))

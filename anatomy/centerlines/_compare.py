"""Distances between centerlines, for validation against a reference (VMTK, exact)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._network import CenterlineNetwork
from ._smooth import arc_length


def point_to_polyline(points: np.ndarray, polyline: np.ndarray, chunk: int = 1024) -> np.ndarray:
    """Distance (q,) mm from each point (q, 3) to the segments of a polyline (m, 3)."""
    a = polyline[:-1]
    ab = polyline[1:] - a
    ab2 = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300)
    out = np.full(len(points), np.inf)
    for s in range(0, len(a), chunk):
        aa, bb, nn = a[s:s + chunk], ab[s:s + chunk], ab2[s:s + chunk]
        rel = points[:, None, :] - aa[None]
        t = np.clip(np.einsum("qmj,mj->qm", rel, bb) / nn[None], 0.0, 1.0)
        d = np.linalg.norm(rel - t[..., None] * bb[None], axis=2).min(axis=1)
        out = np.minimum(out, d)
    return out


@dataclass(frozen=True)
class LineComparison:
    """One reference line against the matching path of a network (distances in mm)."""

    mean: float
    p95: float
    max: float
    within_tolerance: float  # fraction of points within max(abs_tol, rel_tol * radius)
    length_ref: float
    length: float

    @property
    def length_error(self) -> float:
        """Relative length difference (ours / reference - 1)."""
        return self.length / self.length_ref - 1.0

    def to_dict(self) -> dict:
        return {"mean_mm": self.mean, "p95_mm": self.p95, "max_mm": self.max,
                "within_tolerance": self.within_tolerance, "length_ref_mm": self.length_ref,
                "length_mm": self.length, "length_error": self.length_error}


def compare_line(ref_points: np.ndarray, ref_radii: np.ndarray, ours: np.ndarray, *,
                 abs_tol: float = 0.15, rel_tol: float = 0.25) -> LineComparison:
    """Distances from a reference line's points to our polyline; lengths of both."""
    d = point_to_polyline(ref_points, ours)
    tol = np.maximum(abs_tol, rel_tol * ref_radii)
    return LineComparison(float(d.mean()), float(np.percentile(d, 95)), float(d.max()),
                          float(np.mean(d <= tol)), float(arc_length(ref_points)[-1]),
                          float(arc_length(ours)[-1]))


def port_path(network: CenterlineNetwork, port_a: int, port_b: int) -> np.ndarray:
    """Points of the network path between two ports' end nodes (m, 3) mm."""
    na, nb = network.port_node(port_a), network.port_node(port_b)
    if na is None or nb is None:
        missing = port_a if na is None else port_b
        raise ValueError(f"port{missing} has no end node in the network")
    return network.path(network.node_location(na), network.node_location(nb)).points

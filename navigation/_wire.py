"""The wire's material model: where its joints are, their rest bends and their stiffness.

Material positions ``sigma`` are measured from the distal end (0) towards the shaft. The
shapeable tip's rest shape comes from any tip polyline in the base frame (base first,
shaft along +z, as plancore's forward model, the standard tips and a measured frame give
it); each edge is split into pieces of at most ``tip_piece_mm``, a rest bend sits at each
vertex (the rotation between parallel-transported frames, so no rest twist), and the shaft
beyond the base is straight, in pieces of ``shaft_piece_mm``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from plancore.mechanics import WireMechanics

DEFAULT_TIP_PIECE_MM = 0.5
DEFAULT_SHAFT_PIECE_MM = 1.0


def check_tip_points(points: np.ndarray) -> np.ndarray:
    """A tip polyline (m, 3) mm with at least two distinct points, base at the origin.

    Raises
    ------
    ValueError
        Naming the bad shape or value.
    """
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 2:
        raise ValueError(f"tip points must be an (m, 3) array with m >= 2, got {pts.shape}")
    if not np.all(np.isfinite(pts)):
        raise ValueError("tip points must be finite")
    pts = pts - pts[0]
    keep = np.r_[True, np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-9]
    pts = pts[keep]
    if len(pts) < 2:
        raise ValueError("tip points have zero length")
    return pts


def _transport(frame: np.ndarray, t0: np.ndarray, t1: np.ndarray) -> np.ndarray:
    """Rotate ``frame`` (3, 3) by the minimal rotation taking unit ``t0`` to ``t1``."""
    axis = np.cross(t0, t1)
    s, c = np.linalg.norm(axis), float(np.clip(t0 @ t1, -1.0, 1.0))
    if s < 1e-12:
        return frame.copy()
    k = axis / s
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    Rm = np.eye(3) + s * K + (1 - c) * K @ K
    return Rm @ frame


def _resample_smooth(pts: np.ndarray, step: float) -> np.ndarray:
    """Resample a finely sampled curve at ``step`` of arc length (ends kept)."""
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))]
    n = max(int(np.ceil(s[-1] / step)), 1)
    si = np.linspace(0.0, s[-1], n + 1)
    return np.stack([np.interp(si, s, pts[:, k]) for k in range(3)], axis=1)


@dataclass(frozen=True)
class WireModel:
    """The wire's material discretisation.

    Attributes
    ----------
    node_sigma : (N,) float, mm, material positions of the nodes from the distal end
        (node 0 = the distal end, increasing towards the shaft; the last node is the most
        proximal one the model has)
    rest : (N, 3, 3) float, rest rotation at each node, from the piece proximal to it to
        the piece distal to it (identity at node 0, unused)
    ei, gj : (N,) float, N mm^2, stiffness at each node
    mechanics : the wire's properties; tip_points : (m, 3) the rest shape given, mm
    """

    node_sigma: np.ndarray
    rest: np.ndarray
    ei: np.ndarray
    gj: np.ndarray
    mechanics: WireMechanics
    tip_points: np.ndarray
    shaft_piece_mm: float

    @property
    def tip_length_mm(self) -> float:
        return float(np.sum(np.linalg.norm(np.diff(self.tip_points, axis=0), axis=1)))

    def extend(self, total_mm: float) -> WireModel:
        """The same wire with straight shaft nodes out to ``total_mm`` from the distal end."""
        last = float(self.node_sigma[-1])
        if last >= total_mm:
            return self
        extra = last + self.shaft_piece_mm * np.arange(
            1, int(np.ceil((total_mm - last) / self.shaft_piece_mm)) + 1)
        n = len(extra)
        return WireModel(np.r_[self.node_sigma, extra],
                         np.concatenate([self.rest, np.broadcast_to(np.eye(3), (n, 3, 3))]),
                         np.r_[self.ei, np.full(n, self.mechanics.ei_shaft_n_mm2)],
                         np.r_[self.gj, np.full(n, self.mechanics.gj_shaft_n_mm2)],
                         self.mechanics, self.tip_points, self.shaft_piece_mm)


def wire_model(tip_points: np.ndarray, mechanics: WireMechanics,
               tip_piece_mm: float = DEFAULT_TIP_PIECE_MM,
               shaft_piece_mm: float = DEFAULT_SHAFT_PIECE_MM,
               length_mm: float = 100.0) -> WireModel:
    """The wire model of a tip shape.

    Parameters
    ----------
    tip_points : (m, 3) float, mm, the tip's rest shape in the base frame (base first,
        shaft along +z, distal end last)
    mechanics : stiffness of shaft and tip (the tip is the distal ``mechanics.tip_length_mm``)
    tip_piece_mm, shaft_piece_mm : largest piece length in the tip and in the shaft, mm
    length_mm : how much wire the model holds from the distal end, mm (extend later)
    """
    pts = check_tip_points(tip_points)
    edges = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    if len(edges) > 2 and np.median(edges) < 0.4 * tip_piece_mm:
        pts = _resample_smooth(pts, tip_piece_mm)
        edges = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    tangents = np.diff(pts, axis=0) / edges[:, None]
    # frames along the tip, base to distal, parallel transported from the shaft (+z)
    frames, prev_t, prev_f = [], np.array([0.0, 0.0, 1.0]), np.eye(3)
    vertex_rest = []
    for t in tangents:
        f = _transport(prev_f, prev_t, t)
        vertex_rest.append(prev_f.T @ f)
        frames.append(f)
        prev_t, prev_f = t, f
    # nodes from the base (arc 0) to the distal end, subdividing every edge
    arc_nodes, rests = [0.0], [vertex_rest[0]]
    arc = 0.0
    for e, length in enumerate(edges):
        k = max(int(np.ceil(length / tip_piece_mm - 1e-9)), 1)
        for i in range(1, k + 1):
            arc_nodes.append(arc + length * i / k)
            last = i == k
            rests.append(vertex_rest[e + 1] if (last and e + 1 < len(edges)) else np.eye(3))
        arc += length
    total = arc
    sigma = total - np.asarray(arc_nodes)  # base node has sigma = tip length
    order = np.argsort(sigma)
    sigma, rest = sigma[order], np.asarray(rests)[order]
    rest[0] = np.eye(3)
    tip_len = mechanics.tip_length_mm
    ei = np.where(sigma <= tip_len + 1e-9, mechanics.ei_tip_n_mm2, mechanics.ei_shaft_n_mm2)
    gj = np.where(sigma <= tip_len + 1e-9, mechanics.gj_tip_n_mm2, mechanics.gj_shaft_n_mm2)
    model = WireModel(sigma, rest, ei.astype(float), gj.astype(float), mechanics, pts,
                      float(shaft_piece_mm))
    return model.extend(length_mm)

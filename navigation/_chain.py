"""The part of the wire out of the catheter at insertion ``s``: joints, pieces, samples.

Node m of the wire (material position ``sigma_m`` from the distal end) becomes a joint
once it is half its proximal piece out of the clamp; the clamp joint (at the catheter exit)
always exists, and the first piece (clamp to the most proximal joint) grows from half a
piece to one and a half as the wire is fed. Contact is sampled at material positions that
do not move with the insertion, so friction can follow each point from step to step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._wire import WireModel

TIP_SAMPLE_MM = 0.25
SHAFT_SAMPLE_MM = 0.5
_CLAMP_GAP_MM = 0.1


@dataclass(frozen=True)
class ChainLayout:
    """Joint and sample layout at one insertion length (arrays in chain order, clamp first).

    nodes : (K,) model node index of each joint after the clamp, proximal first
    lengths : (K+1,) piece lengths, mm; rest : (K+1, 3, 3); kb, kt : (K+1,) N mm / rad
    sample_index : (P,) indices into the wire's sample grid; piece, offset : where each
    sample sits (piece index, mm from that piece's proximal joint)
    """

    s: float
    nodes: np.ndarray
    lengths: np.ndarray
    rest: np.ndarray
    kb: np.ndarray
    kt: np.ndarray
    sample_index: np.ndarray
    piece: np.ndarray
    offset: np.ndarray


def sample_grid(model: WireModel) -> np.ndarray:
    """Material positions (mm from the distal end) where contact is evaluated."""
    tip = model.tip_length_mm
    top = float(model.node_sigma[-1])
    a = np.arange(0.0, tip + 1e-9, TIP_SAMPLE_MM)
    b = np.arange(a[-1] + SHAFT_SAMPLE_MM, top + 1e-9, SHAFT_SAMPLE_MM)
    return np.r_[a, b]


def top_joint(model: WireModel, s: float) -> int:
    """The most proximal model node that is a joint at insertion ``s`` (0: none)."""
    sig = model.node_sigma
    nxt = np.r_[np.diff(sig), model.shaft_piece_mm]
    ok = np.nonzero(sig[1:] <= s - 0.5 * nxt[1:])[0]
    return int(ok[-1] + 1) if len(ok) else 0


def layout(model: WireModel, s: float, grid: np.ndarray) -> ChainLayout:
    """The chain at insertion ``s`` mm (``model`` must reach beyond ``s``)."""
    sig = model.node_sigma
    m_top = top_joint(model, s)
    nodes = np.arange(m_top, 0, -1)  # proximal first
    bounds = np.r_[s, sig[nodes], 0.0]  # proximal end of each piece, then the distal end
    lengths = bounds[:-1] - bounds[1:]
    rest = np.concatenate([np.eye(3)[None], model.rest[nodes]])
    # stiffness over each joint's Voronoi length (material, so it does not jump with s)
    vor = np.empty(len(nodes) + 1)
    vor[0] = max(0.5 * lengths[0], 0.05)
    for i, m in enumerate(nodes):
        above = sig[m + 1] if m + 1 < len(sig) else sig[m] + model.shaft_piece_mm
        vor[i + 1] = 0.5 * (above - sig[m - 1])
    clamp_node = min(m_top + 1, len(sig) - 1)
    ei = np.r_[model.ei[clamp_node], model.ei[nodes]]
    gj = np.r_[model.gj[clamp_node], model.gj[nodes]]
    # samples out of the catheter; each on the piece that holds it
    idx = np.nonzero(grid <= s - _CLAMP_GAP_MM)[0]
    sg = grid[idx]
    piece = np.searchsorted(-bounds[1:], -sg, side="left")
    piece = np.minimum(piece, len(lengths) - 1)
    offset = bounds[piece] - sg
    return ChainLayout(float(s), nodes, lengths, rest, ei / vor, gj / vor, idx,
                       piece.astype(np.int64), offset)


def euler_xyz(M: np.ndarray) -> np.ndarray:
    """Angles (a, b, c) with ``M = Rx(a) Ry(b) Rz(c)``."""
    b = np.arcsin(np.clip(M[0, 2], -1.0, 1.0))
    a = np.arctan2(-M[1, 2], M[2, 2])
    c = np.arctan2(-M[0, 1], M[0, 0])
    return np.array([a, b, c])


def rot_xyz(q3: np.ndarray) -> np.ndarray:
    """``Rx(a) Ry(b) Rz(c)`` for angles (3,)."""
    a, b, c = q3
    ca, sa, cb, sb, cc, sc = np.cos(a), np.sin(a), np.cos(b), np.sin(b), np.cos(c), np.sin(c)
    Rx = np.array([[1, 0, 0], [0, ca, -sa], [0, sa, ca]])
    Ry = np.array([[cb, 0, sb], [0, 1, 0], [-sb, 0, cb]])
    Rz = np.array([[cc, -sc, 0], [sc, cc, 0], [0, 0, 1]])
    return Rx @ Ry @ Rz


def carry_state(q: np.ndarray, old: ChainLayout, new: ChainLayout,
                model: WireModel) -> np.ndarray:
    """Angles for ``new`` that keep the wire where it was in ``old`` (joints appear with the
    rotation that cancels their rest bend, disappear into the clamp joint)."""
    old_nodes, new_nodes = list(old.nodes), list(new.nodes)
    if old_nodes == new_nodes:
        return q.copy()
    qs = {int(m): q[3 * (i + 1):3 * (i + 2)] for i, m in enumerate(old_nodes)}
    clamp = rot_xyz(q[:3])
    # nodes that went back into the catheter: fold their rotation into the clamp's
    for i, m in enumerate(old_nodes):
        if m not in new_nodes:
            clamp = clamp @ model.rest[m] @ rot_xyz(q[3 * (i + 1):3 * (i + 2)])
    out = [euler_xyz(clamp)]
    for m in new_nodes:
        out.append(qs[m] if m in qs else euler_xyz(model.rest[m].T))
    return np.concatenate(out)

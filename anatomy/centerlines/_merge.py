"""A branch network from overlapping polylines (VMTK output, user centerline files).

VMTK writes one line from the inlet to each outlet; the lines overlap along their
common part. Lines are added one at a time: a point closer than a quarter of the local
radius to the network built so far is shared; each run of points that is not becomes a
new branch, attached where the line comes closest to the network at either end of the
run. A run that leaves the network and joins it again closes a ring.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from ..mesh import Port
from ._network import Branch, CenterlineNetwork, Node

SHARED_FRACTION_OF_RADIUS = 0.25
# a run of unshared points shorter than this many local radii is noise, not a branch
MIN_RUN_RADII = 1.0
# where a run leaves the network, attach at the last point this close (fraction of r)
ON_NETWORK_FRACTION = 0.05


class _Builder:
    def __init__(self) -> None:
        self.nodes: list[np.ndarray] = []
        self.branches: list[list] = []  # [start, end, points, radii]

    def node(self, p: np.ndarray) -> int:
        self.nodes.append(np.asarray(p, dtype=float))
        return len(self.nodes) - 1

    def index(self) -> tuple[cKDTree, np.ndarray, np.ndarray]:
        pts = np.vstack([b[2] for b in self.branches])
        own = np.concatenate([np.stack([np.full(len(b[2]), i), np.arange(len(b[2]))], axis=1)
                              for i, b in enumerate(self.branches)])
        rad = np.concatenate([b[3] for b in self.branches])
        return cKDTree(pts), own, rad

    def split_at(self, bi: int, k: int) -> int:
        """Node at point ``k`` of branch ``bi``, splitting the branch there if inside."""
        start, end, pts, rad = self.branches[bi]
        if k <= 0:
            return start
        if k >= len(pts) - 1:
            return end
        nid = self.node(pts[k])
        self.branches[bi] = [start, nid, pts[:k + 1], rad[:k + 1]]
        self.branches.append([nid, end, pts[k:], rad[k:]])
        return nid

    def attach(self, point: np.ndarray) -> tuple[int, np.ndarray]:
        tree, own, _ = self.index()
        _, i = tree.query(point)
        bi, k = own[int(i)]
        pos = self.branches[int(bi)][2][int(k)].copy()
        return self.split_at(int(bi), int(k)), pos


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    out, i, n = [], 0, len(mask)
    while i < n:
        if mask[i]:
            j = i
            while j + 1 < n and mask[j + 1]:
                j += 1
            out.append((i, j))
            i = j + 1
        else:
            i += 1
    return out


def network_from_polylines(lines: list[tuple[np.ndarray, np.ndarray]], *,
                           ports: list[Port] | None = None, backend: str = "",
                           inlet: int | None = None) -> CenterlineNetwork:
    """Merge polylines (points (m, 3) mm, radii (m,) mm) into a branch network.

    Ends within two port radii of a port centre are labelled with that port.
    """
    bld = _Builder()
    for pts, rad in lines:
        pts = np.asarray(pts, dtype=float)
        rad = np.asarray(rad, dtype=float)
        if len(pts) < 2:
            continue
        if not bld.branches:
            bld.branches.append([bld.node(pts[0]), bld.node(pts[-1]), pts, rad])
            continue
        tree, own, net_rad = bld.index()
        d, idx = tree.query(pts)
        tol = np.maximum(SHARED_FRACTION_OF_RADIUS * net_rad[idx], 1e-9)
        free = d > tol
        s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
        runs = []
        for i0, i1 in _runs(free):
            at_end = i0 == 0 or i1 == len(pts) - 1
            if not at_end and s[i1] - s[i0] < MIN_RUN_RADII * float(np.median(rad[i0:i1 + 1])):
                continue
            runs.append((i0, i1))
        for i0, i1 in runs:
            j0 = i0
            if i0 > 0:
                # walk back over the shared part to where the line is on the network
                j0 = i0 - 1
                while j0 > 0 and not free[j0 - 1] and d[j0] > ON_NETWORK_FRACTION * rad[j0]:
                    j0 -= 1
            j1 = i1
            if i1 < len(pts) - 1:
                j1 = i1 + 1
                while (j1 < len(pts) - 1 and not free[j1 + 1]
                       and d[j1] > ON_NETWORK_FRACTION * rad[j1]):
                    j1 += 1
            head_p: list[np.ndarray] = []
            head_r: list[float] = []
            if i0 > 0:
                a, pa = bld.attach(pts[j0])
                head_p, head_r, lo = [pa], [float(rad[j0])], j0 + 1
            else:
                a, lo = bld.node(pts[0]), 0
            tail_p: list[np.ndarray] = []
            tail_r: list[float] = []
            if i1 < len(pts) - 1:
                b, pb = bld.attach(pts[j1])
                tail_p, tail_r, hi = [pb], [float(rad[j1])], j1
            else:
                b, hi = bld.node(pts[-1]), len(pts)
            seg = np.vstack([*(p[None] for p in head_p), pts[lo:hi], *(p[None] for p in tail_p)])
            seg_r = np.concatenate([head_r, rad[lo:hi], tail_r])
            if len(seg) >= 2:
                bld.branches.append([a, b, seg, seg_r])
    used = sorted({b[0] for b in bld.branches} | {b[1] for b in bld.branches})
    remap = {old: new for new, old in enumerate(used)}
    nodes = [Node(remap[o], bld.nodes[o]) for o in used]
    branches = [Branch(i, remap[b[0]], remap[b[1]], b[2], b[3])
                for i, b in enumerate(bld.branches)]
    net = CenterlineNetwork(nodes, branches, list(ports or []), inlet, backend)
    if ports:
        label_port_ends(net, ports)
    return net


def label_port_ends(net: CenterlineNetwork, ports: list[Port]) -> None:
    """Give each port the nearest degree-1 node within two port radii of its centre."""
    ends = [n for n in net.nodes if net.degree(n.id) == 1]
    for p in ports:
        best, best_d = None, np.inf
        for n in ends:
            d = float(np.linalg.norm(n.position - p.centre))
            if d < best_d and n.port is None:
                best, best_d = n, d
        if best is not None and best_d <= 2.0 * p.radius + 1e-9:
            best.port = p.index


# endpoints closer than this (mm) are the same node in a branch-structured file
_SAME_NODE_MM = 1e-3
# a line whose interior runs within SHARED_FRACTION_OF_RADIUS * r of another line over more
# than this fraction of its points overlaps it: the file is VMTK-style, not split
_OVERLAP_FRACTION = 0.2


def is_branch_structured(lines: list[tuple[np.ndarray, np.ndarray]]) -> bool:
    """Whether the lines are already branches (meeting only at their end points)."""
    if len(lines) < 2:
        return True
    for i, (pts, rad) in enumerate(lines):
        others = np.vstack([p for j, (p, _r) in enumerate(lines) if j != i])
        d, _ = cKDTree(others).query(pts)
        s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
        # leave out two radii at each end, where branches meet
        inner = (s > 2 * rad[0]) & (s < s[-1] - 2 * rad[-1])
        if inner.any() and np.mean(d[inner] < SHARED_FRACTION_OF_RADIUS * rad[inner]) \
                > _OVERLAP_FRACTION:
            return False
    return True


def network_from_branches(lines: list[tuple[np.ndarray, np.ndarray]], *,
                          ports: list[Port] | None = None, backend: str = "",
                          inlet: int | None = None) -> CenterlineNetwork:
    """A network from lines that are branches: coincident end points are one node."""
    ends = np.vstack([np.stack([p[0], p[-1]]) for p, _ in lines])
    tree = cKDTree(ends)
    label = -np.ones(len(ends), dtype=np.int64)
    nodes: list[Node] = []
    for i in range(len(ends)):
        if label[i] >= 0:
            continue
        group = tree.query_ball_point(ends[i], _SAME_NODE_MM)
        label[group] = len(nodes)
        nodes.append(Node(len(nodes), ends[i].copy()))
    branches = [Branch(k, int(label[2 * k]), int(label[2 * k + 1]), p, r)
                for k, (p, r) in enumerate(lines)]
    net = CenterlineNetwork(nodes, branches, list(ports or []), inlet, backend)
    if ports:
        label_port_ends(net, ports)
    return net

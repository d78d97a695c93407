"""The branch network: nodes (ports, junctions, ends), branches with radius along each,
and minimal paths along it (cost: integral of ds / r^2, as for the extraction).

The network may contain rings (the Circle of Willis is one): paths are found with
Dijkstra over the nodes, never by walking a tree.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from .._errors import NoPathError
from ..mesh import Port
from ._smooth import arc_length


@dataclass
class Node:
    """A branch end: an open vessel end (``port`` set), a junction, or a free end.

    position : (3,) float, mm
    """

    id: int
    position: np.ndarray
    port: int | None = None


@dataclass
class Branch:
    """A centerline piece between two nodes.

    points : (m, 3) float, mm, from node ``start`` to node ``end``
    radii : (m,) float, mm, maximum inscribed sphere radius at each point
    """

    id: int
    start: int
    end: int
    points: np.ndarray
    radii: np.ndarray
    s: np.ndarray = field(init=False, repr=False)
    cum_cost: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self.points = np.asarray(self.points, dtype=float)
        self.radii = np.asarray(self.radii, dtype=float)
        self.s = arc_length(self.points)
        w = 1.0 / np.maximum(self.radii, 1e-6) ** 2
        self.cum_cost = np.concatenate([[0.0], np.cumsum(np.diff(self.s) * 0.5 *
                                                         (w[1:] + w[:-1]))])

    @property
    def length(self) -> float:
        return float(self.s[-1])

    def cost_between(self, s0: float, s1: float) -> float:
        a, b = sorted((s0, s1))
        return float(np.interp(b, self.s, self.cum_cost) - np.interp(a, self.s, self.cum_cost))

    def piece(self, s0: float, s1: float) -> tuple[np.ndarray, np.ndarray]:
        """Points (q, 3) and radii (q,) from arc length ``s0`` to ``s1`` (either order)."""
        a, b = sorted((float(s0), float(s1)))
        inner = (self.s > a) & (self.s < b)
        s_all = np.concatenate([[a], self.s[inner], [b]])
        pts = np.stack([np.interp(s_all, self.s, self.points[:, k]) for k in range(3)], axis=1)
        rad = np.interp(s_all, self.s, self.radii)
        if s0 > s1:
            pts, rad = pts[::-1], rad[::-1]
        return pts, rad


@dataclass(frozen=True)
class Location:
    """A point of the network: branch id and arc length along it (mm)."""

    branch: int
    s: float
    distance: float = 0.0  # from the query point, mm
    radius: float = 0.0  # inscribed radius there, mm


@dataclass
class NetworkPath:
    """A path along the network.

    points : (m, 3) float, mm, start to end; radii : (m,) float, mm; s : (m,) mm
    pieces : (branch id, s_from, s_to) in order
    junctions : (s along the path mm, node id, degree) of the nodes passed
    """

    points: np.ndarray
    radii: np.ndarray
    s: np.ndarray
    pieces: list[tuple[int, float, float]]
    junctions: list[tuple[float, int, int]]
    cost: float

    @property
    def length(self) -> float:
        return float(self.s[-1])


@dataclass
class CenterlineNetwork:
    """Centerline branches joined at nodes.

    Attributes
    ----------
    nodes, branches : lists indexed by id
    ports : the vessel's ports (empty for centerlines read from a file without a mesh)
    inlet : index of the port the extraction started from, if any
    backend : what made it ("voronoi", "vmtk", "file:...")
    """

    nodes: list[Node]
    branches: list[Branch]
    ports: list[Port] = field(default_factory=list)
    inlet: int | None = None
    backend: str = ""
    _tree: cKDTree | None = field(default=None, init=False, repr=False)
    _owner: np.ndarray | None = field(default=None, init=False, repr=False)

    # ----- structure
    def degree(self, node_id: int) -> int:
        return sum((b.start == node_id) + (b.end == node_id) for b in self.branches)

    def junction_ids(self) -> list[int]:
        return [n.id for n in self.nodes if self.degree(n.id) >= 3]

    def n_components(self) -> int:
        parent = list(range(len(self.nodes)))

        def find(x: int) -> int:
            while parent[x] != x:
                parent[x] = parent[parent[x]]
                x = parent[x]
            return x

        for b in self.branches:
            parent[find(b.start)] = find(b.end)
        used = {b.start for b in self.branches} | {b.end for b in self.branches}
        return len({find(i) for i in used})

    def n_rings(self) -> int:
        """Independent cycles: branches - nodes + components (0 for a tree)."""
        used = {b.start for b in self.branches} | {b.end for b in self.branches}
        return len(self.branches) - len(used) + self.n_components()

    def port_node(self, port_index: int) -> int | None:
        for n in self.nodes:
            if n.port == port_index:
                return n.id
        return None

    # ----- locating points
    def _index(self) -> tuple[cKDTree, np.ndarray]:
        if self._tree is None:
            pts = np.vstack([b.points for b in self.branches])
            owner = np.concatenate([np.stack([np.full(len(b.points), b.id),
                                              np.arange(len(b.points))], axis=1)
                                    for b in self.branches])
            self._tree, self._owner = cKDTree(pts), owner
        return self._tree, self._owner

    def locate(self, point: np.ndarray) -> Location:
        """The network point nearest to ``point`` (3,) mm."""
        tree, owner = self._index()
        d, i = tree.query(np.asarray(point, dtype=float))
        b, k = owner[int(i)]
        br = self.branches[int(b)]
        return Location(int(b), float(br.s[int(k)]), float(d), float(br.radii[int(k)]))

    def distance_to(self, points: np.ndarray) -> np.ndarray:
        """Distance (q,) mm from each point to the nearest network point."""
        tree, _ = self._index()
        return tree.query(np.asarray(points, dtype=float))[0]

    def node_location(self, node_id: int) -> Location:
        for b in self.branches:
            if b.start == node_id:
                return Location(b.id, 0.0, 0.0, float(b.radii[0]))
            if b.end == node_id:
                return Location(b.id, b.length, 0.0, float(b.radii[-1]))
        raise NoPathError(f"node {node_id} is not on any branch")

    # ----- minimal paths
    def path(self, a: Location, b: Location, names: tuple[str, str] = ("start", "end")
             ) -> NetworkPath:
        """Minimal-cost path from ``a`` to ``b`` along the branches.

        Raises
        ------
        NoPathError
            When ``a`` and ``b`` lie in separate pieces of the network.
        """
        A, B = -1, -2
        edges: dict[int, list[tuple[int, float, int, float, float]]] = {}

        def add(u: int, v: int, br: Branch, s0: float, s1: float) -> None:
            c = br.cost_between(s0, s1)
            edges.setdefault(u, []).append((v, c, br.id, s0, s1))
            edges.setdefault(v, []).append((u, c, br.id, s1, s0))

        for br in self.branches:
            cuts = []
            if a.branch == br.id:
                cuts.append((a.s, A))
            if b.branch == br.id:
                cuts.append((b.s, B))
            cuts.sort()
            seq = [(0.0, br.start), *cuts, (br.length, br.end)]
            for (s0, u), (s1, v) in zip(seq[:-1], seq[1:], strict=True):
                add(u, v, br, s0, s1)
        best = {A: 0.0}
        back: dict[int, tuple[int, int, float, float]] = {}
        heap = [(0.0, A)]
        while heap:
            c, u = heapq.heappop(heap)
            if u == B:
                break
            if c > best.get(u, np.inf):
                continue
            for v, w, bid, s0, s1 in edges.get(u, []):
                nc = c + w
                if nc < best.get(v, np.inf):
                    best[v] = nc
                    back[v] = (u, bid, s0, s1)
                    heapq.heappush(heap, (nc, v))
        if B not in best:
            raise NoPathError(f"no path along the vessel from {names[0]!r} to {names[1]!r}: "
                              "they lie in separate pieces of the centerline network "
                              "(is the lumen pinched off between them?)")
        steps = []
        v = B
        while v != A:
            u, bid, s0, s1 = back[v]
            steps.append((u, v, bid, s0, s1))
            v = u
        steps.reverse()
        pts_l, rad_l, pieces, junctions = [], [], [], []
        s_acc = 0.0
        for k, (_u, v, bid, s0, s1) in enumerate(steps):
            br = self.branches[bid]
            p, r = br.piece(s0, s1)
            if pts_l:
                p, r = p[1:], r[1:]
            pts_l.append(p)
            rad_l.append(r)
            pieces.append((bid, float(s0), float(s1)))
            s_acc += abs(s1 - s0)
            if k < len(steps) - 1 and v >= 0:
                junctions.append((s_acc, int(v), self.degree(int(v))))
        pts = np.vstack(pts_l)
        rad = np.concatenate(rad_l)
        return NetworkPath(pts, rad, arc_length(pts), pieces, junctions, float(best[B]))

    def summary(self) -> dict:
        return {"backend": self.backend, "n_branches": len(self.branches),
                "n_nodes": len({b.start for b in self.branches} | {b.end for b in self.branches}),
                "n_junctions": len(self.junction_ids()), "n_rings": self.n_rings(),
                "total_length_mm": round(sum(b.length for b in self.branches), 3),
                "inlet_port": self.inlet}

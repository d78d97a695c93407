"""Where the wire is in the vessel tree: the route to the target and which branch a point is in.

A :class:`Route` is the centerline network seen from the insertion point: the path to the
target (insertion point first), where the target branch leaves its parent, the lumen's
radius along the path, the other branches' names, and the geodesic distance from the
insertion point to every node (for progress along any branch, the wrong ones included).
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass, field

import numpy as np

from anatomy.centerlines import CenterlineNetwork, NetworkPath

SUCCESS_DEPTH_MM = 5.0
WRONG_BRANCH_DEPTH_MM = 2.0


@dataclass
class Route:
    """The path from the insertion point to the target, and the network around it.

    Attributes
    ----------
    network : the centerlines (all branches)
    path : insertion point (s = 0) to the target's end
    origin_s : arc length on ``path`` (mm) where the target branch leaves its parent
    target_name : name of the target branch (``"pcom"``); branch_names : id -> name
    success_depth_mm : how far past ``origin_s`` the distal end must get
    """

    network: CenterlineNetwork
    path: NetworkPath
    origin_s: float
    target_name: str
    branch_names: dict[int, str] = field(default_factory=dict)
    success_depth_mm: float = SUCCESS_DEPTH_MM
    _node_dist: dict[int, float] = field(default_factory=dict, init=False, repr=False)

    def __post_init__(self) -> None:
        self._path_branches = {b for b, _s0, _s1 in self.path.pieces}
        first_b, first_s, _ = self.path.pieces[0]
        self._start = (first_b, first_s)
        self._node_dist = self._dijkstra()

    @property
    def success_s(self) -> float:
        return self.origin_s + self.success_depth_mm

    def _dijkstra(self) -> dict[int, float]:
        b0, s0 = self._start
        br = self.network.branches[b0]
        dist: dict[int, float] = {br.start: s0, br.end: br.length - s0}
        heap = [(d, n) for n, d in dist.items()]
        heapq.heapify(heap)
        adj: dict[int, list[tuple[int, float]]] = {}
        for b in self.network.branches:
            adj.setdefault(b.start, []).append((b.end, b.length))
            adj.setdefault(b.end, []).append((b.start, b.length))
        done: set[int] = set()
        while heap:
            d, n = heapq.heappop(heap)
            if n in done:
                continue
            done.add(n)
            for m, w in adj.get(n, []):
                if d + w < dist.get(m, np.inf):
                    dist[m] = d + w
                    heapq.heappush(heap, (d + w, m))
        return dist

    def locate(self, point: np.ndarray) -> dict:
        """Where ``point`` (3,) mm is: nearest branch, arc along the path, off-path depth.

        Returns a dict: branch (id), branch_name, on_path (bool), path_s (mm along the
        path of the foot point), path_offset (distance to the path's centerline minus
        its radius there, mm; <= 0 inside the path's lumen), geodesic (mm from the
        insertion point along the network).
        """
        loc = self.network.locate(point)
        s_path, d_path = _project(self.path.points, self.path.s, point)
        r_path = float(np.interp(s_path, self.path.s, self.path.radii))
        br = self.network.branches[loc.branch]
        geo = min(self._node_dist.get(br.start, np.inf) + loc.s,
                  self._node_dist.get(br.end, np.inf) + br.length - loc.s)
        if loc.branch == self._start[0]:
            geo = min(geo, abs(loc.s - self._start[1]))
        on_path = loc.branch in self._path_branches or d_path <= r_path
        return {"branch": int(loc.branch), "branch_name": self.name_of(loc.branch),
                "on_path": bool(on_path), "path_s": float(s_path),
                "path_offset": float(d_path - r_path), "geodesic": float(geo)}

    def name_of(self, branch: int) -> str:
        return self.branch_names.get(branch, f"branch {branch}")

    def status(self, tip: np.ndarray) -> tuple[str, dict]:
        """"success", "wrong_branch" or "en_route" for the distal end at ``tip`` (3,)."""
        where = self.locate(tip)
        if where["path_offset"] <= 0.3 and where["path_s"] >= self.success_s:
            return "success", where
        if not where["on_path"] and where["path_offset"] >= WRONG_BRANCH_DEPTH_MM:
            return "wrong_branch", where
        return "en_route", where


def _project(points: np.ndarray, s: np.ndarray, p: np.ndarray) -> tuple[float, float]:
    """Arc length of the foot of ``p`` on the polyline and the distance to it (mm)."""
    a, ab = points[:-1], np.diff(points, axis=0)
    t = np.clip(np.einsum("ij,ij->i", p - a, ab)
                / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300), 0.0, 1.0)
    foot = a + t[:, None] * ab
    d = np.linalg.norm(foot - p, axis=1)
    k = int(np.argmin(d))
    return float(s[k] + t[k] * (s[k + 1] - s[k])), float(d[k])


def transport_frame(points: np.ndarray, s: np.ndarray, frame_at: np.ndarray, s_from: float,
                    s_to: float) -> np.ndarray:
    """Parallel-transport a frame (3, 3; columns x, y, z = tangent) along a polyline from
    arc length ``s_from`` to ``s_to`` (either direction); returns the frame at ``s_to``."""
    from ._wire import _transport  # noqa: PLC0415

    tangents = np.diff(points, axis=0)
    tangents /= np.maximum(np.linalg.norm(tangents, axis=1), 1e-12)[:, None]
    i0 = int(np.clip(np.searchsorted(s, s_from) - 1, 0, len(tangents) - 1))
    i1 = int(np.clip(np.searchsorted(s, s_to) - 1, 0, len(tangents) - 1))
    F = np.asarray(frame_at, dtype=float).copy()
    step = 1 if i1 >= i0 else -1
    t = F[:, 2]
    for i in range(i0, i1 + step, step):
        F = _transport(F, t, tangents[i])
        t = tangents[i]
    return F

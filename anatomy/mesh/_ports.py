"""Open boundary loops of a vessel surface (the cut vessel ends, "ports").

A port is described by its centre (length-weighted centroid of the loop), mean radius
(mean distance of the loop's vertices from the centre, as VMTK reports it) and a unit
normal of the best-fit plane pointing out of the vessel.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Port:
    """One open end of the vessel.

    Attributes
    ----------
    index : int, ports are numbered by decreasing radius (port0 is the largest)
    centre : (3,) float, mm
    radius : float, mm, mean distance of the loop's vertices from the centre
    normal : (3,) float, unit, pointing out of the vessel
    loop : (k,) int, vertex indices of the boundary loop, in order
    """

    index: int
    centre: np.ndarray
    radius: float
    normal: np.ndarray
    loop: np.ndarray

    @property
    def name(self) -> str:
        return f"port{self.index}"

    def to_dict(self) -> dict:
        return {"name": self.name, "index": self.index,
                "centre_mm": [round(float(x), 4) for x in self.centre],
                "radius_mm": round(self.radius, 4),
                "normal": [round(float(x), 5) for x in self.normal],
                "n_vertices": int(len(self.loop))}


def boundary_loops(faces: np.ndarray) -> list[np.ndarray]:
    """Boundary loops as ordered vertex-index arrays, following the faces' winding.

    A boundary edge is a directed face edge whose reverse and itself are used once.
    Where a vertex has several outgoing boundary edges (a pinched boundary), the loops
    are still closed, each edge used once.
    """
    de = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    und = np.sort(de, axis=1)
    _, inv, counts = np.unique(und, axis=0, return_inverse=True, return_counts=True)
    bde = de[counts[inv.ravel()] == 1]
    out: dict[int, list[int]] = {}
    for a, b in bde.tolist():
        out.setdefault(a, []).append(b)
    loops: list[np.ndarray] = []
    for start in list(out):
        while out.get(start):
            loop = [start]
            cur = out[start].pop()
            while cur != start:
                loop.append(cur)
                nxt = out.get(cur)
                if not nxt:
                    break  # open chain (broken boundary): keep what was traced
                cur = nxt.pop()
            if len(loop) >= 3:
                loops.append(np.array(loop, dtype=np.int64))
    return loops


def describe_loop(vertices: np.ndarray, loop: np.ndarray) -> tuple[np.ndarray, float, np.ndarray]:
    """Centre (3,), mean radius and unit plane normal (sign not fixed) of one loop, mm."""
    p = vertices[loop]
    q = np.roll(p, -1, axis=0)
    seg = np.linalg.norm(q - p, axis=1)
    centre = ((p + q) * 0.5 * seg[:, None]).sum(axis=0) / max(seg.sum(), 1e-300)
    radius = float(np.linalg.norm(p - centre, axis=1).mean())
    # normal from the loop's vector area (robust for non-planar loops), sign follows winding
    area_vec = 0.5 * np.cross(p - centre, q - centre).sum(axis=0)
    n = np.linalg.norm(area_vec)
    if n < 1e-300:
        _, _, vt = np.linalg.svd(p - centre)
        normal = vt[-1]
    else:
        normal = area_vec / n
    return centre, radius, normal


def find_ports(vertices: np.ndarray, faces: np.ndarray) -> list[Port]:
    """Ports of a consistently wound surface, largest first.

    The normal points out of the vessel: away from the surface vertices near the loop
    (within two radii), whose mean lies inside the vessel's end.

    Parameters
    ----------
    vertices : (v, 3) float, mm
    faces : (f, 3) int
    """
    found = []
    for loop in boundary_loops(faces):
        centre, radius, normal = describe_loop(vertices, loop)
        d = np.linalg.norm(vertices - centre, axis=1)
        near = vertices[(d < 2.0 * radius) & (d > 0)]
        if len(near) and float(np.dot(near.mean(axis=0) - centre, normal)) > 0:
            normal = -normal
        found.append((radius, centre, normal, loop))
    found.sort(key=lambda t: (-round(t[0], 6), tuple(np.round(t[1], 6))))
    return [Port(i, c, float(r), n, lp) for i, (r, c, n, lp) in enumerate(found)]

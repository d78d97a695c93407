"""Interior Voronoi vertices of a closed surface and the graph that joins them.

The Voronoi vertices of the surface's vertex set are the circumcentres of its Delaunay
tetrahedra; each is the centre of an empty sphere touching four surface vertices. Those
inside the lumen approximate the medial axis, and their sphere radii the maximum
inscribed sphere radius (as in VMTK). Inside/outside is decided by the generalized
winding number (libigl's ``fast_winding_number``) of the capped surface, which unlike a
nearest-normal test does not leak through open or badly meshed ends. Two Voronoi
vertices are joined when their tetrahedra share a face (a Voronoi edge).
"""

from __future__ import annotations

from dataclasses import dataclass

import igl
import numpy as np
import scipy.sparse as sp
from scipy.spatial import Delaunay, QhullError

from .._errors import CenterlineError

# a tetrahedron whose volume is below this fraction of (longest edge)^3 has no
# well-defined circumcentre (its four vertices are coplanar, e.g. on one ring of a tube)
_DEGENERATE_REL_VOLUME = 1e-10
WINDING_INSIDE = 0.5


@dataclass
class VoronoiGraph:
    """Inside Voronoi vertices and their adjacency.

    Attributes
    ----------
    centres : (n, 3) float, mm, Voronoi vertices inside the lumen
    radii : (n,) float, mm, radius of each empty sphere
    edges : (e, 2) int, pairs of node indices joined by a Voronoi edge
    lengths : (e,) float, mm, edge lengths
    simplices : (t, 4) int, Delaunay tetrahedra of the input points (all of them)
    node_of_tet : (t,) int, node index of each tetrahedron, -1 when outside
    """

    centres: np.ndarray
    radii: np.ndarray
    edges: np.ndarray
    lengths: np.ndarray
    simplices: np.ndarray
    node_of_tet: np.ndarray

    def cost_matrix(self, power: float = 2.0) -> sp.csr_matrix:
        """Symmetric sparse matrix of edge costs ``length / r^power``, r the geometric mean."""
        r = np.sqrt(self.radii[self.edges[:, 0]] * self.radii[self.edges[:, 1]])
        cost = self.lengths / np.maximum(r, 1e-12) ** power + 1e-15
        n = len(self.centres)
        m = sp.coo_matrix((cost, (self.edges[:, 0], self.edges[:, 1])), shape=(n, n)).tocsr()
        return (m + m.T).tocsr()

    def pole_of_point(self, point_index: int) -> int:
        """Inside node of largest radius among the tetrahedra incident to an input point.

        For a port's cap centre this is VMTK's pole: the farthest vertex of its Voronoi
        cell that lies inside, where the centerline of that port begins.
        """
        tets = np.flatnonzero((self.simplices == point_index).any(axis=1))
        nodes = self.node_of_tet[tets]
        nodes = nodes[nodes >= 0]
        if len(nodes) == 0:
            return -1
        return int(nodes[np.argmax(self.radii[nodes])])


def circumcentres(points: np.ndarray, simplices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Circumcentres (t, 3) and a mask (t,) of tetrahedra where they are well defined."""
    p = points[simplices]
    a = p[:, 1:] - p[:, :1]
    b = 0.5 * np.einsum("tij,tij->ti", a, a)
    det = np.linalg.det(a)
    longest = np.sqrt(np.einsum("tij,tij->ti", a, a).max(axis=1))
    good = np.abs(det) > _DEGENERATE_REL_VOLUME * longest**3
    c = np.zeros((len(simplices), 3))
    if good.any():
        c[good] = np.linalg.solve(a[good], b[good][..., None])[..., 0]
    return p[:, 0] + c, good


def _fill_degenerate(centres: np.ndarray, good: np.ndarray, neighbors: np.ndarray,
                     max_rounds: int = 3) -> np.ndarray:
    """Give coplanar tetrahedra the mean circumcentre of their well-defined neighbours.

    Coplanar tetrahedra come from cospherical point sets (two rings of a straight tube),
    whose tetrahedra share one sphere: the neighbours' centre is the right answer.
    """
    done = good.copy()
    for _ in range(max_rounds):
        todo = np.flatnonzero(~done)
        if len(todo) == 0:
            break
        nb = neighbors[todo]
        ok = (nb >= 0) & done[np.where(nb >= 0, nb, 0)]
        cnt = ok.sum(axis=1)
        has = cnt > 0
        if not has.any():
            break
        acc = np.where(ok[..., None], centres[np.where(nb >= 0, nb, 0)], 0.0).sum(axis=1)
        sel = todo[has]
        centres[sel] = acc[has] / cnt[has, None]
        done[sel] = True
    return done


def interior_voronoi(points: np.ndarray, faces: np.ndarray) -> VoronoiGraph:
    """Delaunay-tetrahedralize ``points`` and keep the Voronoi vertices inside the surface.

    Parameters
    ----------
    points : (v, 3) float, mm, vertices of a closed, outward-wound surface (capped ports)
    faces : (f, 3) int

    Raises
    ------
    CenterlineError
        When no Voronoi vertex lies inside (the surface is flat, inside-out or broken).
    """
    pts = np.ascontiguousarray(points, dtype=float)
    try:
        tri = Delaunay(pts)
    except (QhullError, ValueError) as exc:
        raise CenterlineError(f"Delaunay tetrahedralization failed ({exc}); is the mesh "
                              "flat or tiny?") from None
    simplices = tri.simplices.astype(np.int64)
    centres, good = circumcentres(pts, simplices)
    defined = _fill_degenerate(centres, good, tri.neighbors)
    # radius: distance to the nearest of the tetrahedron's own vertices (exact for
    # well-defined centres, conservative for filled ones)
    radii = np.linalg.norm(pts[simplices] - centres[:, None, :], axis=2).min(axis=1)
    w = igl.fast_winding_number(pts, np.ascontiguousarray(faces, dtype=np.int64), centres)
    inside = defined & (w > WINDING_INSIDE) & (radii > 0)
    if not inside.any():
        raise CenterlineError("no Delaunay sphere lies inside the surface: the mesh is not "
                              "a closed vessel lumen (check it in a mesh viewer)")
    node_of_tet = np.full(len(simplices), -1, dtype=np.int64)
    node_of_tet[inside] = np.arange(int(inside.sum()))
    nb = tri.neighbors
    i = np.repeat(np.arange(len(simplices)), 4)
    j = nb.ravel()
    keep = (j > i) & (j >= 0)
    i, j = i[keep], j[keep]
    keep = inside[i] & inside[j]
    e = np.stack([node_of_tet[i[keep]], node_of_tet[j[keep]]], axis=1)
    c = centres[inside]
    lengths = np.linalg.norm(c[e[:, 0]] - c[e[:, 1]], axis=1)
    return VoronoiGraph(c, radii[inside], e, lengths, simplices, node_of_tet)

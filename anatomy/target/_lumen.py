"""The lumen around a tip target, for the planner: the path's centerline and radius over
the window (a tube), and the signed distance to the vessel wall against the mesh.

Everything is handed over in the target's base frame (the frame of
``AnatomyTarget.base_frame_points``), as a :class:`plancore.planner.Lumen`; plancore
never sees the mesh, only the callable. Wall distance: unsigned distance to the open
surface (libigl's AABB tree, built once), signed by the fast winding number of the
surface closed at its ports (> 0.5: inside the lumen), as in :func:`.fit_check`.
"""

from __future__ import annotations

from typing import Any

import igl
import numpy as np

from plancore._errors import check_finite_scalar
from plancore.planner import Lumen

from ..mesh import VesselMesh
from ._frame import to_base, to_patient

# centerline kept on each side of the window, mm (the wire may cut a corner past it)
LUMEN_PAD_PROXIMAL_MM = 3.0
LUMEN_PAD_DISTAL_MM = 6.0


def _signed_volume(v: np.ndarray, f: np.ndarray) -> float:
    t = v[f]
    return float(np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2])).sum() / 6.0)


def _barycentric(p: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """Barycentric coordinates (m, 3) of points p (m, 3) in triangles (m, 3, 3)."""
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    v0, v1, v2 = b - a, c - a, p - a
    d00 = np.einsum("ij,ij->i", v0, v0)
    d01 = np.einsum("ij,ij->i", v0, v1)
    d11 = np.einsum("ij,ij->i", v1, v1)
    d20 = np.einsum("ij,ij->i", v2, v0)
    d21 = np.einsum("ij,ij->i", v2, v1)
    den = np.maximum(d00 * d11 - d01 * d01, 1e-300)
    v = (d11 * d20 - d01 * d21) / den
    w = (d00 * d21 - d01 * d20) / den
    return np.column_stack([1 - v - w, v, w])


class WallDistance:
    """Signed distance (mm, > 0 inside) from points to a vessel wall, in a given frame.

    Parameters
    ----------
    vessel : VesselMesh
    patient_from_frame : (4, 4) float, maps the points' frame to the mesh's axes
    """

    def __init__(self, vessel: VesselMesh, patient_from_frame: np.ndarray) -> None:
        self._v = np.ascontiguousarray(vessel.vertices, dtype=float)
        self._f = np.ascontiguousarray(vessel.faces, dtype=np.int64)
        self._tree = igl.AABB()
        self._tree.init(self._v, self._f)
        vc, fc, _ = vessel.capped()
        self._vc = np.ascontiguousarray(vc, dtype=float)
        self._fc = np.ascontiguousarray(fc, dtype=np.int64)
        self._t = np.asarray(patient_from_frame, dtype=float)
        tri = self._v[self._f]
        nrm = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        self._normals = nrm / np.maximum(np.linalg.norm(nrm, axis=1), 1e-300)[:, None]
        self._ports = np.array([pt.centre for pt in vessel.ports], dtype=float).reshape(-1, 3)
        self._port_reach = np.array([pt.radius + 1.0 for pt in vessel.ports], dtype=float)
        self._port_normals = np.array([pt.normal for pt in vessel.ports],
                                      dtype=float).reshape(-1, 3)
        self._vertex_normals = igl.per_vertex_normals(
            self._v, self._f, igl.PER_VERTEX_NORMALS_WEIGHTING_TYPE_ANGLE)
        # face across edge j (vertices j, j + 1) of each face; -1 on an open boundary
        self._tt = np.asarray(igl.triangle_triangle_adjacency(self._f)[0], dtype=np.int64)
        # outward normals: the loader orients the mesh; check it once here
        if _signed_volume(self._vc, self._fc) < 0:
            self._normals = -self._normals
            self._vertex_normals = -self._vertex_normals


    def __call__(self, points: np.ndarray) -> np.ndarray:
        """(m, 3) points in the frame -> (m,) signed distance to the wall, mm.

        The sign comes from the closest face's outward normal where the closest point
        lies inside that face (one dot product), and from the winding number where it
        lies on an edge or a vertex (there the face normal can be the wrong side's).
        """
        p = np.ascontiguousarray(to_patient(self._t, np.atleast_2d(points)), dtype=float)
        d2, face, closest = self._tree.squared_distance(self._v, self._f, p)
        d = np.sqrt(np.maximum(d2, 0.0))
        tri = self._v[self._f[face]]  # (m, 3, 3)
        bary = _barycentric(closest, tri)
        normal = self._normals[face].copy()
        # pseudo-normals (Baerentzen & Aanaes): on an edge the sum of the two faces'
        # normals, at a vertex the angle-weighted vertex normal; both sign correctly
        small = bary < 1e-7
        count = small.sum(axis=1)
        on_edge = np.flatnonzero(count == 1)
        if on_edge.size:
            k = np.argmax(small[on_edge], axis=1)  # the vertex off the edge
            other = self._tt[face[on_edge], (k + 1) % 3]
            ok = other >= 0
            normal[on_edge[ok]] += self._normals[other[ok]]
        at_vertex = np.flatnonzero(count >= 2)
        if at_vertex.size:
            k = np.argmin(small[at_vertex], axis=1)  # the vertex it sits on
            normal[at_vertex] = self._vertex_normals[self._f[face[at_vertex], k]]
        inside = np.einsum("ij,ij->i", p - closest, normal) < 0
        if self._ports.size:  # past an open end's cap plane is outside (as the winding
            # number of the capped surface says; the open rim's normals do not)
            rel = p[:, None] - self._ports[None]
            near = np.linalg.norm(rel, axis=2) < self._port_reach[None]
            beyond = np.einsum("mpk,pk->mp", rel, self._port_normals) > 0
            inside &= ~np.any(near & beyond, axis=1)
        return np.where(inside, d, -d)


def lumen_for_target(target: Any, wire_diameter_mm: float, margin_mm: float,
                     *, refine: bool = True) -> Lumen:
    """The planner's lumen for an :class:`anatomy.AnatomyTarget`, in its base frame.

    Parameters
    ----------
    target : AnatomyTarget
    wire_diameter_mm : float, mm
    margin_mm : float, mm, clearance kept beyond the wire radius
    refine : bool
        Refine the tube against the mesh (the wall-distance callable); False uses the
        centerline radius only.

    Returns
    -------
    plancore.planner.Lumen
    """
    wd = check_finite_scalar("wire diameter (mm)", wire_diameter_mm, low=0.0, low_open=True)
    margin = check_finite_scalar("clearance margin (mm)", margin_mm, low=0.0)
    path, win = target.path.path, target.window
    s = path.s
    lo = max(0.0, win.s_start - LUMEN_PAD_PROXIMAL_MM)
    hi = min(float(s[-1]), win.s_end + LUMEN_PAD_DISTAL_MM)
    keep = (s > lo) & (s < hi)
    at = [lo, *s[keep].tolist(), hi]
    pts = np.column_stack([np.interp(at, s, path.points[:, k]) for k in range(3)])
    radii = np.interp(at, s, path.radii)
    base = to_base(target.transform, pts)
    wall = WallDistance(target.vessel, target.transform) if refine else None
    return Lumen(base, np.maximum(radii, 1e-3), 0.5 * wd, margin, wall,
                 source=f"path {target.path.name}, {lo:.1f}-{hi:.1f} mm"
                        + (", refined against the mesh" if refine else ""))

"""Checks and repairs of a raw surface: duplicates, degenerate faces, pieces, winding.

Every step counts what it changed, so that the user is told what was done to the mesh.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import trimesh

from .._errors import MeshFileError


@dataclass
class MeshReport:
    """What loading found and changed; ``notes`` are sentences for the user.

    Attributes
    ----------
    n_vertices_in, n_faces_in : int, as read
    merged_vertices, degenerate_faces, duplicate_faces : int, removed
    components : int, connected pieces found (only the largest is kept by default)
    dropped_faces : int, faces of the pieces not kept
    non_manifold_edges : int, edges shared by more than two faces (kept)
    winding_fixed : bool, faces were re-oriented to a consistent winding
    normals_flipped : bool, normals pointed into the lumen and were flipped
    """

    n_vertices_in: int = 0
    n_faces_in: int = 0
    merged_vertices: int = 0
    degenerate_faces: int = 0
    duplicate_faces: int = 0
    components: int = 1
    dropped_faces: int = 0
    non_manifold_edges: int = 0
    winding_fixed: bool = False
    normals_flipped: bool = False
    notes: list[str] = field(default_factory=list)

    def to_dict(self) -> dict:
        return {k: getattr(self, k) for k in (
            "n_vertices_in", "n_faces_in", "merged_vertices", "degenerate_faces",
            "duplicate_faces", "components", "dropped_faces", "non_manifold_edges",
            "winding_fixed", "normals_flipped", "notes")}


def count_non_manifold_edges(faces: np.ndarray) -> int:
    """Number of undirected edges used by more than two faces."""
    e = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    _, counts = np.unique(e, axis=0, return_counts=True)
    return int(np.count_nonzero(counts > 2))


def repair_surface(vertices: np.ndarray, faces: np.ndarray, *, keep: str = "largest",
                   source: str = "mesh") -> tuple[np.ndarray, np.ndarray, MeshReport]:
    """Clean a triangle surface for centerline extraction.

    Parameters
    ----------
    vertices : (v, 3) float, mm
    faces : (f, 3) int
    keep : "largest" (keep the largest connected piece, as most users want) or "all"
    source : name for messages

    Returns
    -------
    vertices : (v', 3) float, mm
    faces : (f', 3) int, consistently wound (orientation not yet checked)
    report : MeshReport
    """
    if keep not in ("largest", "all"):
        raise MeshFileError(f"keep = {keep!r} is invalid; allowed: 'largest', 'all'")
    rep = MeshReport(n_vertices_in=len(vertices), n_faces_in=len(faces))
    mesh = trimesh.Trimesh(vertices, faces, process=False, validate=False)
    n_v = len(mesh.vertices)
    mesh.merge_vertices()
    rep.merged_vertices = n_v - len(mesh.vertices)

    f = np.asarray(mesh.faces)
    repeated = (f[:, 0] == f[:, 1]) | (f[:, 1] == f[:, 2]) | (f[:, 0] == f[:, 2])
    scale = float(np.ptp(mesh.vertices, axis=0).max()) or 1.0
    zero_area = np.asarray(mesh.area_faces) <= (1e-12 * scale) ** 2
    bad = repeated | zero_area
    rep.degenerate_faces = int(bad.sum())
    keep_mask = ~bad
    _, first = np.unique(np.sort(f, axis=1), axis=0, return_index=True)
    unique_mask = np.zeros(len(f), dtype=bool)
    unique_mask[first] = True
    rep.duplicate_faces = int(np.count_nonzero(keep_mask & ~unique_mask))
    keep_mask &= unique_mask
    if not keep_mask.any():
        raise MeshFileError(f"{source}: every face is degenerate (zero area); nothing to use")
    mesh.update_faces(keep_mask)
    mesh.remove_unreferenced_vertices()

    # counted before splitting: trimesh's face adjacency ignores non-manifold edges, so a
    # fin on such an edge would otherwise look like a separate piece
    rep.non_manifold_edges = count_non_manifold_edges(np.asarray(mesh.faces))
    labels = trimesh.graph.connected_component_labels(mesh.face_adjacency, len(mesh.faces))
    counts = np.bincount(labels)
    rep.components = int(len(counts))
    if rep.components > 1 and keep == "largest":
        big = int(np.argmax(counts))
        rep.dropped_faces = int(len(mesh.faces) - counts[big])
        mesh.update_faces(labels == big)
        mesh.remove_unreferenced_vertices()
        rep.notes.append(f"the mesh has {rep.components} disconnected pieces; kept the "
                         f"largest ({int(counts[big])} faces), dropped {rep.dropped_faces} "
                         "faces")
    if rep.non_manifold_edges:
        rep.notes.append(f"{rep.non_manifold_edges} non-manifold edges (shared by more than "
                         "two faces); centerlines may be unreliable near them")
    before = np.asarray(mesh.faces).copy()
    trimesh.repair.fix_winding(mesh)
    rep.winding_fixed = bool(np.any(np.asarray(mesh.faces) != before))
    if rep.winding_fixed:
        rep.notes.append("face winding was inconsistent; re-oriented")
    if rep.degenerate_faces:
        rep.notes.append(f"removed {rep.degenerate_faces} degenerate faces")
    if rep.duplicate_faces:
        rep.notes.append(f"removed {rep.duplicate_faces} duplicate faces")
    return np.asarray(mesh.vertices, dtype=float), np.asarray(mesh.faces, dtype=np.int64), rep

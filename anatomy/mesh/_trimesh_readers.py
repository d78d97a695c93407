"""STL, OBJ, PLY and OFF readers through trimesh."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

from .._errors import MeshFileError
from ._registry import RawMesh, register_reader, stated_space_in_header


@register_reader((".stl", ".obj", ".ply", ".off"), "trimesh")
def read_with_trimesh(path: Path) -> RawMesh:
    """Read ``path`` as one triangle mesh without merging or repairing anything."""
    try:
        loaded = trimesh.load(str(path), force="mesh", process=False)
    except Exception as exc:  # noqa: BLE001 - trimesh's parsers raise arbitrary types on bad bytes
        raise MeshFileError(f"mesh file {path}: cannot be read as "
                            f"{path.suffix.lstrip('.').upper()} ({type(exc).__name__}: "
                            f"{str(exc)[:120]}); is the file complete?") from None
    if not isinstance(loaded, trimesh.Trimesh):
        raise MeshFileError(f"mesh file {path}: no triangle surface found")
    faces = np.asarray(loaded.faces)
    if faces.ndim != 2 or faces.shape[0] == 0:
        raise MeshFileError(f"mesh file {path}: no triangles found (empty or truncated file?)")
    return RawMesh(np.asarray(loaded.vertices, dtype=float), faces,
                   stated_space_in_header(path), "trimesh")

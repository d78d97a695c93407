"""STL, OBJ, PLY and OFF readers through trimesh."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

from .._errors import MeshFileError
from ._registry import RawMesh, register_reader, stated_space_in_header


def _check_stl_bytes(path: Path) -> None:
    """Refuse bytes that are neither binary STL (84 + 50 n bytes for the n triangles its
    header states) nor ASCII STL text, before a parser guesses an encoding."""
    try:
        size = path.stat().st_size
        with path.open("rb") as fh:
            head = fh.read(84)
            rest = fh.read(4096)
    except OSError as exc:
        raise MeshFileError(f"mesh file {path}: cannot read ({exc.strerror})") from None
    if len(head) == 84 and size == 84 + 50 * int.from_bytes(head[80:84], "little"):
        return  # binary STL
    text = head + rest
    if text.lstrip().lower().startswith(b"solid"):
        try:
            text.decode("ascii")
            return  # ASCII STL
        except UnicodeDecodeError:
            pass
    raise MeshFileError(f"mesh file {path}: not an STL file (neither binary STL, whose size "
                        "matches its triangle count, nor ASCII STL text starting with "
                        "'solid'); is the file complete, and is it a surface mesh?")


@register_reader((".stl", ".obj", ".ply", ".off"), "trimesh")
def read_with_trimesh(path: Path) -> RawMesh:
    """Read ``path`` as one triangle mesh without merging or repairing anything."""
    if path.suffix.lower() == ".stl":
        _check_stl_bytes(path)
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

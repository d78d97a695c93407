"""Mesh readers by file suffix, in a registry (as trimesh does for its formats).

A reader turns a file into a :class:`RawMesh`: vertex positions in the file's own
units and axes, triangle indices, and the coordinate system the file states about
itself (3D Slicer writes ``SPACE=RAS`` or ``SPACE=LPS`` into model files), if any.
Readers register themselves with :func:`register_reader`; :func:`read_raw` picks one
by suffix.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._errors import MeshFileError

_SPACE_RE = re.compile(rb"SPACE\s*=\s*(RAS|LPS)", re.IGNORECASE)


@dataclass(frozen=True)
class RawMesh:
    """A triangle surface as read, before any check or repair.

    Attributes
    ----------
    vertices : (v, 3) float, file units
    faces : (f, 3) int, indices into ``vertices``
    stated_space : "RAS", "LPS" or None, what the file says about its axes
    reader : str, name of the reader used
    """

    vertices: np.ndarray
    faces: np.ndarray
    stated_space: str | None
    reader: str


Reader = Callable[[Path], RawMesh]
_READERS: dict[str, tuple[str, Reader]] = {}


def register_reader(suffixes: tuple[str, ...], name: str) -> Callable[[Reader], Reader]:
    """Decorator: register ``reader`` for the given lower-case suffixes (with dot)."""

    def deco(fn: Reader) -> Reader:
        for s in suffixes:
            _READERS[s.lower()] = (name, fn)
        return fn

    return deco


def supported_suffixes() -> list[str]:
    """Suffixes with a registered reader, sorted."""
    _ensure_builtin_readers()
    return sorted(_READERS)


def stated_space_in_header(path: Path, nbytes: int = 4096) -> str | None:
    """The ``SPACE=RAS|LPS`` tag 3D Slicer writes into a file's first bytes, or None."""
    try:
        with path.open("rb") as fh:
            head = fh.read(nbytes)
    except OSError:
        return None
    m = _SPACE_RE.search(head)
    return m.group(1).decode("ascii").upper() if m else None


def _ensure_builtin_readers() -> None:
    # importing the modules registers their readers; done lazily so that importing
    # anatomy does no work and vtk is only touched when a VTK file is read
    from . import _trimesh_readers, _vtk_readers  # noqa: F401


def read_raw(path: str | Path) -> RawMesh:
    """Read a triangle surface with the reader registered for its suffix.

    Raises
    ------
    MeshFileError
        Missing file, unknown suffix, unreadable content or no triangles.
    """
    _ensure_builtin_readers()
    p = Path(path)
    if not p.is_file():
        raise MeshFileError(f"mesh file {p} does not exist (give --vessel PATH to a surface "
                            f"mesh: {', '.join(supported_suffixes())})")
    suffix = p.suffix.lower()
    if suffix not in _READERS:
        raise MeshFileError(f"mesh file {p}: unknown format {suffix or '(no suffix)'!r}; "
                            f"supported: {', '.join(supported_suffixes())}")
    _name, reader = _READERS[suffix]
    raw = reader(p)
    v = np.asarray(raw.vertices, dtype=float)
    f = np.asarray(raw.faces)
    if v.ndim != 2 or v.shape[1] != 3 or f.ndim != 2 or f.shape[1] != 3 or len(f) == 0:
        raise MeshFileError(f"mesh file {p}: no triangles found (is it a surface mesh, "
                            "not a point cloud or a volume?)")
    if not np.all(np.isfinite(v)):
        raise MeshFileError(f"mesh file {p}: vertex coordinates contain NaN or infinity")
    if f.min() < 0 or f.max() >= len(v):
        raise MeshFileError(f"mesh file {p}: a face refers to a vertex that does not exist")
    return RawMesh(v, f.astype(np.int64), raw.stated_space, raw.reader)

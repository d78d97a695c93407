"""Mesh readers by file suffix, in a registry (as trimesh does for its formats).

A reader turns a file into a :class:`RawMesh`: vertex positions in the file's own
units and axes, triangle indices, and the coordinate system the file states about
itself (3D Slicer writes ``SPACE=RAS`` or ``SPACE=LPS`` into model files), if any.
Readers register themselves with :func:`register_reader`; :func:`read_raw` picks one
by the longest matching suffix (``.nii.gz`` before ``.gz``, ``.seg.nrrd`` before
``.nrrd``). Label-map readers (NIfTI, NRRD) extract the surface from the segmentation and
accept the ``label`` option.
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
    from_image : True when the surface was extracted from a label map (then the vertices
        are in mm in the image's world, ``stated_space``)
    notes : what the reader did, for the mesh report
    """

    vertices: np.ndarray
    faces: np.ndarray
    stated_space: str | None
    reader: str
    from_image: bool = False
    notes: tuple[str, ...] = ()


Reader = Callable[..., RawMesh]
_READERS: dict[str, tuple[str, Reader, tuple[str, ...]]] = {}


def register_reader(suffixes: tuple[str, ...], name: str, *, options: tuple[str, ...] = ()
                    ) -> Callable[[Reader], Reader]:
    """Decorator: register ``reader`` for the given lower-case suffixes (with dot).

    ``options`` names the keyword options the reader accepts (``label`` for label maps).
    """

    def deco(fn: Reader) -> Reader:
        for s in suffixes:
            _READERS[s.lower()] = (name, fn, tuple(options))
        return fn

    return deco


def matching_suffix(path: str | Path) -> str:
    """The longest registered suffix ``path``'s name ends with, else its last suffix."""
    _ensure_builtin_readers()
    name = Path(path).name.lower()
    hits = [s for s in _READERS if name.endswith(s) and len(name) > len(s)]
    return max(hits, key=len) if hits else Path(path).suffix.lower()


def mesh_stem(path: str | Path) -> str:
    """``path``'s name without its format suffix (``seg`` for ``seg.nii.gz``)."""
    name = Path(path).name
    suffix = matching_suffix(path)
    return name[: -len(suffix)] if suffix and name.lower().endswith(suffix) else name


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
    from . import _labelmap_readers, _trimesh_readers, _vtk_readers  # noqa: F401


def read_raw(path: str | Path, **options) -> RawMesh:
    """Read a triangle surface with the reader registered for its suffix.

    ``options`` (``label=N``) go to readers that accept them; None values are ignored.

    Raises
    ------
    MeshFileError
        Missing file, unknown suffix, unreadable content or no triangles.
    """
    _ensure_builtin_readers()
    p = Path(path)
    if p.is_dir():
        raise MeshFileError(f"mesh file {p} is a folder; give --vessel the surface mesh file "
                            f"inside it ({', '.join(supported_suffixes())})")
    if not p.is_file():
        raise MeshFileError(f"mesh file {p} does not exist (give --vessel PATH to a surface "
                            f"mesh: {', '.join(supported_suffixes())})")
    suffix = matching_suffix(p)
    if suffix not in _READERS:
        raise MeshFileError(f"mesh file {p}: unknown format {suffix or '(no suffix)'!r}; "
                            f"supported: {', '.join(supported_suffixes())}")
    _name, reader, accepted = _READERS[suffix]
    given = {k: v for k, v in options.items() if v is not None}
    extra = sorted(set(given) - set(accepted))
    if extra:
        takers = sorted(s for s, (_n, _f, acc) in _READERS.items() if extra[0] in acc)
        raise MeshFileError(f"--{extra[0]} applies to label maps ({', '.join(takers)}), not to "
                            f"{suffix} meshes: drop it, or give the segmentation")
    raw = reader(p, **given)
    v = np.asarray(raw.vertices, dtype=float)
    f = np.asarray(raw.faces)
    if v.ndim != 2 or v.shape[1] != 3 or f.ndim != 2 or f.shape[1] != 3 or len(f) == 0:
        raise MeshFileError(f"mesh file {p}: no triangles found (is it a surface mesh, "
                            "not a point cloud or a volume?)")
    if not np.all(np.isfinite(v)):
        raise MeshFileError(f"mesh file {p}: vertex coordinates contain NaN or infinity")
    if f.min() < 0 or f.max() >= len(v):
        raise MeshFileError(f"mesh file {p}: a face refers to a vertex that does not exist")
    return RawMesh(v, f.astype(np.int64), raw.stated_space, raw.reader, raw.from_image,
                   raw.notes)

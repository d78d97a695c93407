"""Landmarks: named points from a 3D Slicer markups file or a plain JSON object.

- ``.mrk.json`` (3D Slicer): control points with ``label`` and ``position``; the file's
  ``coordinateSystem`` (``LPS``, Slicer's default for files, or ``RAS``) and
  ``coordinateUnits`` (default mm) are honoured and converted to the mesh's.
- plain JSON ``{"ica": [x, y, z], ...}``: in the mesh's own axes and units.
- found beside a mesh ``DIR/NAME.stl`` as ``DIR/NAME.mrk.json`` or
  ``DIR/NAME.landmarks.json``, or given explicitly.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._errors import CoordinateSystemError, LandmarkError
from ..mesh import convert_points, normalize_system, unit_scale

BESIDE_SUFFIXES = (".mrk.json", ".landmarks.json")
# what 3D Slicer assumes when a markups file has no coordinateSystem
MRK_DEFAULT_SYSTEM = "LPS"
# landmarks of a vessel tree are millimetres to centimetres apart; all of them within
# this (mm) is a file in metres read as mm
MIN_SPAN_MM = 1.0
_MRK_UNITS = {"mm": "mm", "cm": "cm", "m": "m"}


@dataclass
class Landmarks:
    """Named points in the mesh's axes, mm.

    points : name (lower case) -> (3,) float, mm
    source : file they came from; file_system : axes the file used
    system_stated : False when a markups file gave no coordinateSystem (LPS assumed)
    """

    points: dict[str, np.ndarray] = field(default_factory=dict)
    source: str = ""
    file_system: str = ""
    system_stated: bool = True

    def hint(self) -> str:
        """What may have put a landmark outside the vessel, for the refusal ('' if nothing
        stands out): a markups file that states no coordinate system."""
        if self.system_stated:
            return ""
        return (f"; {self.source} states no coordinateSystem, so {MRK_DEFAULT_SYSTEM} was "
                "assumed as 3D Slicer does")

    def names(self) -> list[str]:
        return list(self.points)

    def to_dict(self) -> dict:
        return {"source": self.source, "file_coordinate_system": self.file_system,
                "points_mm": {k: [round(float(x), 4) for x in p] for k, p in
                              self.points.items()}}


def landmarks_beside(mesh_path: str | Path) -> Path | None:
    """``NAME.mrk.json`` or ``NAME.landmarks.json`` next to ``NAME.<ext>``, if present."""
    from ..mesh import mesh_stem  # noqa: PLC0415 - the registry knows .nii.gz, .seg.nrrd

    p = Path(mesh_path)
    stem = mesh_stem(p)
    for suffix in BESIDE_SUFFIXES:
        cand = p.with_name(stem + suffix)
        if cand.is_file():
            return cand
    return None


def _vector(path: Path, name: str, value) -> np.ndarray:
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        arr = np.array([])
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise LandmarkError(f"landmarks {path}: {name!r} must be three finite numbers [x, y, z]")
    return arr


def load_landmarks(path: str | Path, *, mesh_system: str = "RAS", units: str = "mm"
                   ) -> Landmarks:
    """Read landmarks and express them in the mesh's axes, in mm.

    Parameters
    ----------
    path : ``.mrk.json`` or plain ``.json``
    mesh_system : "RAS" or "LPS", the mesh's axes
    units : the mesh's units (applies to plain JSON; markups state theirs)

    Raises
    ------
    LandmarkError
        Unreadable file, bad JSON, a point that is not three numbers, or points all
        within ``MIN_SPAN_MM`` of each other (a metres file read as mm).
    """
    p = Path(path)
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise LandmarkError(f"landmarks file {p} does not exist") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise LandmarkError(f"landmarks {p}: cannot read ({exc})") from None
    except json.JSONDecodeError as exc:
        raise LandmarkError(f"landmarks {p}: not valid JSON (line {exc.lineno}: {exc.msg})"
                            ) from None
    except RecursionError:
        raise LandmarkError(f"landmarks {p}: JSON nested too deeply to be a landmarks file"
                            ) from None
    target = normalize_system(mesh_system)
    out = Landmarks(source=str(p))
    if isinstance(doc, dict) and isinstance(doc.get("markups"), list):
        systems = set()
        for node in doc["markups"]:
            if not isinstance(node, dict):
                continue
            out.system_stated &= bool(node.get("coordinateSystem"))
            system = str(node.get("coordinateSystem") or MRK_DEFAULT_SYSTEM).upper()
            try:
                system = normalize_system(system)
            except CoordinateSystemError:
                raise LandmarkError(f"landmarks {p}: coordinateSystem {system!r} is not RAS "
                                    "or LPS") from None
            u = str(node.get("coordinateUnits") or "mm").lower()
            if u not in _MRK_UNITS:
                raise LandmarkError(f"landmarks {p}: coordinateUnits {u!r} not supported "
                                    "(mm, cm, m)")
            scale = unit_scale(_MRK_UNITS[u])
            systems.add(system)
            for cp in node.get("controlPoints") or []:
                if not isinstance(cp, dict) or cp.get("positionStatus") in ("undefined",
                                                                            "missing"):
                    continue
                label = str(cp.get("label") or cp.get("id") or "").strip()
                if not label:
                    continue
                pos = _vector(p, label, cp.get("position")) * scale
                out.points[label.lower()] = convert_points(pos, system, target)
        out.file_system = "/".join(sorted(systems)) or MRK_DEFAULT_SYSTEM
    elif isinstance(doc, dict):
        scale = unit_scale(units)
        for name, value in doc.items():
            out.points[str(name).strip().lower()] = _vector(p, str(name), value) * scale
        out.file_system = target + " (plain JSON: the mesh's axes)"
    else:
        raise LandmarkError(f"landmarks {p}: expected a 3D Slicer markups file or a JSON "
                            'object like {"ica": [x, y, z], "pcom": [x, y, z]}')
    if not out.points:
        raise LandmarkError(f"landmarks {p}: no named points found")
    pts = np.array(list(out.points.values()), dtype=float)
    span = float(np.ptp(pts, axis=0).max())
    if len(pts) > 1 and span < MIN_SPAN_MM:
        raise LandmarkError(f"landmarks {p}: its {len(pts)} points span only {span:.3g} mm, "
                            "not a vessel tree's landmarks in mm: are they in metres? (a "
                            '.mrk.json says so with "coordinateUnits": "m"; plain JSON is in '
                            "the mesh's units, --units)")
    return out

"""The cases of a study: a seeded population or a folder of real meshes, times the paths."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from plancore import TipplanError

from ._cases import MESHES, POPULATION, Case, StudySettings

# the A1 path ends inside the A1 (landmark "a1"), so that its window ends 5 mm into the A1
# past the ICA terminus by plan-tip's own rule, not 5 mm into the A2 past the ACoA
DEFAULT_PATHS = ("ica_pcom", "ica_mca", "ica_a1")
SIDES = ("alternate", "both", "left", "right")
# paths per real mesh when real meshes join a population study (the report's section)
REAL_MESH_MAX_PATHS = 2
MESH_SUFFIXES = (".stl", ".obj", ".ply", ".off", ".vtp", ".vtk")
STUDY_FORMAT = 2
# landmarks named once per patient (no side)
_MIDLINE = ("basilar", "acom")


def mirrored(path: str) -> str:
    """The same path on the right side: ``ica_pcom`` -> ``ica-r_pcom-r``."""
    return "_".join(n if n.endswith("-r") or n in _MIDLINE else n + "-r"
                    for n in path.split("_"))


def _side_paths(path: str, index: int, sides: str) -> list[str]:
    if path.split("_")[-1].endswith("-r") or sides == "left":
        return [path]
    if sides == "right":
        return [mirrored(path)]
    if sides == "both":
        return [path, mirrored(path)]
    return [path if index % 2 == 0 else mirrored(path)]


def population_cases(n_patients: int, paths: tuple[str, ...], sides: str = "left"
                     ) -> list[Case]:
    """Patients 0 .. n-1 of the population, each with every path (patient-major order).

    ``sides``: "left" (the paths as named), "right" (mirrored), "both", or "alternate"
    (even patients left, odd right: both sides equally often at half the cost; a path
    named with ``-r`` is taken as it is).
    """
    if sides not in SIDES:
        raise TipplanError(f"sides {sides!r} is invalid; choose from {', '.join(SIDES)}")
    return [Case(f"p{i:04d}:{q}", POPULATION, f"p{i:04d}", i, q)
            for i in range(n_patients) for p in paths for q in _side_paths(p, i, sides)]


def _landmarks_beside(mesh: Path) -> Path | None:
    stem = mesh.name[: -len(mesh.suffix)]
    for name in (f"{stem}.mrk.json", f"{stem}.landmarks.json"):
        if (mesh.parent / name).exists():
            return mesh.parent / name
    return None


def mesh_units(mesh: Path, units: str) -> str:
    """``units``, or for "auto" the mesh's own: metres when it spans less than 1 unit,
    else mm (a vessel mesh in mm spans tens of mm; one in metres, hundredths)."""
    if units != "auto":
        return units
    from anatomy.mesh import read_raw  # noqa: PLC0415

    v = read_raw(mesh).vertices
    return "m" if float(np.linalg.norm(v.max(axis=0) - v.min(axis=0))) < 1.0 else "mm"


def _port_paths(mesh: Path, units: str, max_paths: int | None) -> list[str]:
    """``port0_portJ`` for the other ports, widest first (port 0 is the widest: the
    inlet), at most ``max_paths``."""
    from anatomy import load_vessel  # noqa: PLC0415

    ports = load_vessel(mesh, units=units).ports
    others = sorted(ports[1:], key=lambda p: -p.radius)[:max_paths]
    return [f"port0_port{p.index}" for p in others]


def mesh_cases(folder: Path, paths: tuple[str, ...] | None, units: str = "mm",
               max_paths: int | None = None) -> list[Case]:
    """Every mesh in ``folder`` (one per name: ``NAME.stl`` before ``NAME.vtp``).

    Paths: ``paths`` when given; else, for a mesh with a landmark file beside it
    (``NAME.mrk.json`` or ``NAME.landmarks.json``), from the landmark ``ica`` (or the
    first landmark) to every other landmark; for a mesh without one, from port 0 (the
    widest open end, the inlet) to every other port, widest first. At most ``max_paths``
    per mesh. ``units``: the files' units, or "auto" (:func:`mesh_units`).

    Raises
    ------
    TipplanError
        When the folder is missing or holds no usable mesh.
    """
    from anatomy import load_landmarks  # noqa: PLC0415

    folder = Path(folder)
    if not folder.is_dir():
        raise TipplanError(f"--meshes {folder}: not a folder; give a folder of vessel meshes "
                           "(NAME.mrk.json landmark files beside them are optional)")
    cases, skipped = [], []
    # one mesh per name: NAME.stl before NAME.vtp (the order of MESH_SUFFIXES)
    found: dict[str, Path] = {}
    for mesh in sorted((p for p in folder.iterdir() if p.suffix.lower() in MESH_SUFFIXES),
                       key=lambda p: MESH_SUFFIXES.index(p.suffix.lower())):
        found.setdefault(mesh.name[: -len(mesh.suffix)], mesh)
    for mesh in (found[k] for k in sorted(found)):
        marks = _landmarks_beside(mesh)
        try:
            u = mesh_units(mesh, units)
            if paths:
                mesh_paths = list(paths)
            elif marks is not None:
                names = list(load_landmarks(marks).points)
                start = "ica" if "ica" in names else names[0]
                mesh_paths = [f"{start}_{n}" for n in names if n != start]
            else:
                mesh_paths = _port_paths(mesh, u, None)
        except TipplanError as exc:
            skipped.append(f"{mesh.name} ({exc})")
            continue
        pid = mesh.name[: -len(mesh.suffix)]
        cases += [Case(f"{pid}:{p}", MESHES, pid, -1, p, mesh=str(mesh.resolve()),
                       landmarks=str(marks.resolve()) if marks is not None else None,
                       units=u) for p in mesh_paths[:max_paths]]
    if not cases:
        raise TipplanError(f"--meshes {folder}: no usable vessel mesh"
                           + (f" ({'; '.join(skipped)})" if skipped else "")
                           + "; give STL/OBJ/PLY/OFF/VTP files")
    return cases


def manifest(settings: StudySettings, source: str, paths: tuple[str, ...] | None,
             meshes: Path | None, sides: str = "left",
             real_meshes: Path | None = None) -> dict[str, Any]:
    """``study.json``: the settings that identify the study (the patient count may grow).

    ``real_meshes``: a folder of real meshes whose cases join a population study (its
    report's real-anatomy section)."""
    return {"format": STUDY_FORMAT, "source": source,
            "paths": list(paths) if paths else None,
            "meshes": str(Path(meshes).resolve()) if meshes else None,
            "sides": sides if source == POPULATION else None,
            "real_meshes": str(Path(real_meshes).resolve()) if real_meshes else None,
            **json.loads(json.dumps(settings.identity()))}

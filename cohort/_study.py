"""The cases of a study: a seeded population or a folder of real meshes, times the paths."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from plancore import TipplanError

from ._cases import MESHES, POPULATION, Case, StudySettings

DEFAULT_PATHS = ("ica_pcom", "ica_mca", "ica_aca")
MESH_SUFFIXES = (".stl", ".obj", ".ply", ".off", ".vtp", ".vtk")
STUDY_FORMAT = 1


def population_cases(n_patients: int, paths: tuple[str, ...]) -> list[Case]:
    """Patients 0 .. n-1 of the population, each with every path (patient-major order)."""
    return [Case(f"p{i:04d}:{p}", POPULATION, f"p{i:04d}", i, p)
            for i in range(n_patients) for p in paths]


def _landmarks_beside(mesh: Path) -> Path | None:
    stem = mesh.name[: -len(mesh.suffix)]
    for name in (f"{stem}.mrk.json", f"{stem}.landmarks.json"):
        if (mesh.parent / name).exists():
            return mesh.parent / name
    return None


def _landmark_names(path: Path) -> list[str]:
    from anatomy import load_landmarks  # noqa: PLC0415

    return list(load_landmarks(path).points)


def mesh_cases(folder: Path, paths: tuple[str, ...] | None, units: str = "mm") -> list[Case]:
    """Every mesh in ``folder`` with a landmark file beside it (``NAME.mrk.json`` or
    ``NAME.landmarks.json``).

    Paths: ``paths`` when given; else from the landmark ``ica`` (or the first landmark)
    to every other landmark.

    Raises
    ------
    TipplanError
        When the folder is missing or holds no mesh with landmarks.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise TipplanError(f"--meshes {folder}: not a folder; give a folder of vessel meshes "
                           "with NAME.mrk.json landmark files beside them")
    cases, skipped = [], []
    for mesh in sorted(p for p in folder.iterdir() if p.suffix.lower() in MESH_SUFFIXES):
        marks = _landmarks_beside(mesh)
        if marks is None:
            skipped.append(mesh.name)
            continue
        if paths:
            mesh_paths = list(paths)
        else:
            names = _landmark_names(marks)
            start = "ica" if "ica" in names else names[0]
            mesh_paths = [f"{start}_{n}" for n in names if n != start]
        pid = mesh.name[: -len(mesh.suffix)]
        cases += [Case(f"{pid}:{p}", MESHES, pid, -1, p, mesh=str(mesh.resolve()),
                       landmarks=str(marks.resolve()), units=units) for p in mesh_paths]
    if not cases:
        raise TipplanError(f"--meshes {folder}: no mesh with a landmark file beside it "
                           f"({len(skipped)} mesh(es) without NAME.mrk.json / "
                           "NAME.landmarks.json); add landmark files")
    return cases


def manifest(settings: StudySettings, source: str, paths: tuple[str, ...] | None,
             meshes: Path | None) -> dict[str, Any]:
    """``study.json``: the settings that identify the study (the patient count may grow)."""
    return {"format": STUDY_FORMAT, "source": source,
            "paths": list(paths) if paths else None,
            "meshes": str(Path(meshes).resolve()) if meshes else None,
            **json.loads(json.dumps(settings.identity()))}

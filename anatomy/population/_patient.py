"""Virtual patients: seeded parameter draws, their layout, and a checked surface mesh."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cache
from typing import Any

import numpy as np

from .._errors import LandmarkError
from ..mesh._ports import boundary_loops, describe_loop
from ..paths import parse_path_name, port_number
from ..phantom._build import binary_stl, markups_json, open_ends, union_surface
from ..phantom._layout import Layout
from ._distributions import (
    DERIVED_RANGES,
    DIAMETER_BOUNDS,
    PCOM_FREQUENCIES,
    SHARED_PARAMETERS,
    SIDE_PARAMETERS,
    SIPHON_FREQUENCIES,
    draw_categorical,
)
from ._layout import (
    EXPECTED_PORTS,
    InvalidAnatomyError,
    phantom_parameters,
    phantom_shared_parameters,
    population_layout,
)

# landmarks that sit at an open vessel end (the others are inside the lumen)
PORT_LANDMARKS = ("ica", "mca", "aca", "pca", "ophthalmic", "acha", "ica-r", "mca-r",
                  "aca-r", "pca-r", "ophthalmic-r", "acha-r", "basilar")
# one ring of vessels (the circle of Willis) makes the surface a torus with holes
EXPECTED_GENUS = 1
MAX_ATTEMPTS = 60
STL_HEADER = b"tipplan virtual patient, mm, SPACE=RAS"


@dataclass(frozen=True)
class Patient:
    """One virtual patient: the parameters drawn and what they make.

    Attributes
    ----------
    patient_id : "pNNNN" (from the index)
    seed, index : the study seed and the patient's number (its generator is
        ``numpy.random.default_rng([seed, index])``)
    left, right : per-side parameters (mm, degrees, categorical ``siphon`` and
        ``pcom_variant``)
    shared : per-patient parameters (basilar, ACoA), mm
    derived : quantities that follow from the parameters (P1/P2 length, ACA takeoff, ...)
    attempts : draws until a valid anatomy (1 = the first draw was accepted)
    rejections : why each earlier draw was rejected
    """

    patient_id: str
    seed: int
    index: int
    left: dict[str, Any]
    right: dict[str, Any]
    shared: dict[str, float]
    derived: dict[str, float]
    attempts: int
    rejections: tuple[str, ...] = ()

    def layout(self) -> Layout:
        return population_layout(self.left, self.right, self.shared)[0]

    def row(self) -> dict[str, Any]:
        """Flat parameter record: ``left_*``, ``right_*``, shared and derived columns."""
        out: dict[str, Any] = {"patient_id": self.patient_id, "seed": self.seed,
                               "patient_index": self.index, "attempts": self.attempts}
        out.update({f"left_{k}": v for k, v in self.left.items()})
        out.update({f"right_{k}": v for k, v in self.right.items()})
        out.update(self.shared)
        out.update(self.derived)
        return out

    def side(self, name: str) -> dict[str, Any]:
        """Parameters of the side a landmark or path end names (``-r`` = right)."""
        return self.right if name.endswith("-r") else self.left


@dataclass(frozen=True)
class PatientMesh:
    """A patient's surface, opened at its ports.

    vertices : (v, 3) float, mm, RAS; faces : (f, 3) int, outward
    landmarks : name -> (3,) mm; ports : (p, 4) float, each row port centre (mm) and
        mean radius (mm); genus : of the surface
    """

    patient: Patient
    vertices: np.ndarray
    faces: np.ndarray
    landmarks: dict[str, np.ndarray]
    ports: np.ndarray
    genus: int
    checks: dict[str, Any] = field(default_factory=dict)

    def stl_bytes(self) -> bytes:
        return binary_stl(self.vertices, self.faces, STL_HEADER)

    def markups_json(self) -> str:
        return markups_json(self.landmarks)


def _draw_side(rng: np.random.Generator, side: int) -> dict[str, Any]:
    # the same number of draws for every variant, so one patient's stream never depends
    # on what an earlier draw chose
    p: dict[str, Any] = {"siphon": draw_categorical(SIPHON_FREQUENCIES, rng),
                         "pcom_variant": draw_categorical(PCOM_FREQUENCIES, rng)}
    raw: dict[str, float] = {}
    for name, dists in SIDE_PARAMETERS.items():  # bounding vessels come first in the table
        bound = DIAMETER_BOUNDS.get(name)
        raw[name] = dists[side].draw(rng, min(raw[b] for b in bound) if bound else None)
    variant = p["pcom_variant"]
    p.update({k: v for k, v in raw.items() if not k.startswith(("pcom_diameter_", "fetal_"))})
    p["pcom_diameter_mm"] = raw[f"pcom_diameter_{variant}_mm"]
    if variant == "fetal":  # PComm >= P1 by definition
        p["p1_diameter_mm"] = raw["fetal_p1_fraction"] * p["pcom_diameter_mm"]
    return p


def draw_parameters(rng: np.random.Generator) -> tuple[dict, dict, dict]:
    """One unchecked draw: (left, right, shared) parameter dicts."""
    left = _draw_side(rng, 0)
    right = _draw_side(rng, 1)
    shared = {name: d.draw(rng) for name, d in SHARED_PARAMETERS.items()}
    return left, right, shared


def _check_derived(derived: dict[str, float]) -> None:
    for key, value in derived.items():
        base = key.removeprefix("left_").removeprefix("right_")
        if base in DERIVED_RANGES:
            lo, hi, _src = DERIVED_RANGES[base]
            if not lo <= value <= hi:
                raise InvalidAnatomyError(f"{key} = {value:.2f} outside [{lo:g}, {hi:g}]")


def _surface(patient: Patient, layout: Layout) -> PatientMesh:
    """Union of the tubes, opened at the ports, with its topology checked."""
    verts, faces, discs = union_surface(layout)
    verts, faces = open_ends(verts, faces, discs)
    loops = boundary_loops(faces)
    described = [describe_loop(verts, lp) for lp in loops]
    ports = np.array([[*c, r] for c, r, _n in described]).reshape(-1, 4)
    edges = np.unique(np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]],
                                              faces[:, [2, 0]]]), axis=1), axis=0)
    chi = len(verts) - len(edges) + len(faces)
    genus = (2 - len(loops) - chi) // 2
    if len(loops) != EXPECTED_PORTS:
        raise InvalidAnatomyError(f"{len(loops)} open ends instead of {EXPECTED_PORTS} (a vessel "
                             "end lies inside another vessel)")
    if genus != EXPECTED_GENUS:
        raise InvalidAnatomyError(f"surface genus {genus} instead of {EXPECTED_GENUS} (two vessels "
                             "touch where they should not)")
    for name in PORT_LANDMARKS:
        d = np.linalg.norm(ports[:, :3] - layout.landmarks[name], axis=1)
        if d.min() > 1e-3 + 0.05 * ports[int(np.argmin(d)), 3]:
            raise InvalidAnatomyError(f"the open end at landmark {name!r} is not a clean cut")
    import trimesh  # noqa: PLC0415

    n_parts = len(trimesh.graph.connected_components(trimesh.Trimesh(
        verts, faces, process=False).face_adjacency, nodes=np.arange(len(faces))))
    if n_parts != 1:
        raise InvalidAnatomyError(f"the surface falls into {n_parts} pieces")
    return PatientMesh(patient, verts, faces, dict(layout.landmarks), ports, genus,
                       {"open_ends": len(loops), "euler_characteristic": int(chi),
                        "components": n_parts})


def sample_patient(seed: int, index: int, *, build_mesh: bool = True,
                   max_attempts: int = MAX_ATTEMPTS) -> tuple[Patient, PatientMesh | None]:
    """Draw patient ``index`` of the population with seed ``seed``.

    Draws from :mod:`anatomy.population._distributions` with
    ``numpy.random.default_rng([seed, index])`` (so a patient does not depend on the
    population's size) until the layout is valid, its derived lengths and angles are in
    range and (``build_mesh``) its surface has the expected topology: one piece, 13 open
    ends at the ports' landmarks, genus 1 (the circle of Willis).

    Returns
    -------
    (Patient, PatientMesh or None)

    Raises
    ------
    RuntimeError
        When no valid anatomy comes out of ``max_attempts`` draws (never seen in
        practice), or manifold3d is missing (mesh booleans).
    """
    rng = np.random.default_rng([int(seed), int(index)])
    reasons: list[str] = []
    for attempt in range(1, max_attempts + 1):
        left, right, shared = draw_parameters(rng)
        try:
            layout, derived = population_layout(left, right, shared)
            _check_derived(derived)
            patient = Patient(f"p{index:04d}", int(seed), int(index), left, right, shared,
                              derived, attempt, tuple(reasons))
            mesh = _surface(patient, layout) if build_mesh else None
        except InvalidAnatomyError as exc:
            reasons.append(str(exc))
            continue
        return patient, mesh
    raise RuntimeError(f"patient {index} (seed {seed}): no valid anatomy in {max_attempts} "
                       f"draws; last reasons: {'; '.join(reasons[-3:])}")


@cache
def landmark_names() -> tuple[str, ...]:
    """The landmarks every virtual patient has (one layout builds them all), sorted."""
    layout, _ = population_layout(phantom_parameters(), phantom_parameters(),
                                  phantom_shared_parameters())
    return tuple(sorted(layout.landmarks))


def check_path_names(paths: Sequence[str]) -> None:
    """Refuse, before any patient is built, a path that no virtual patient has.

    Each end must be a landmark of :func:`landmark_names` or a port ``port0`` ..
    ``port12`` (the population's 13 open ends).

    Raises
    ------
    PathNameError
        A malformed name (:func:`anatomy.paths.parse_path_name`).
    LandmarkError
        An end the population does not have.
    """
    names = landmark_names()
    for path in paths:
        for end in parse_path_name(path):
            k = port_number(end)
            if end in names or (k is not None and 0 <= k < EXPECTED_PORTS):
                continue
            raise LandmarkError(f"unknown landmark {end!r} in --paths {path}; the virtual "
                                f"population has: {', '.join(names)}; ports: port0.."
                                f"port{EXPECTED_PORTS - 1}")


def write_patient(mesh: PatientMesh, out_dir) -> dict[str, Any]:
    """Write ``NAME.stl`` and ``NAME.mrk.json`` (NAME = patient id) into ``out_dir``."""
    from pathlib import Path  # noqa: PLC0415

    from plancore.fileio import write_atomic  # noqa: PLC0415

    out = Path(out_dir)
    name = mesh.patient.patient_id
    return {"stl": write_atomic(out / f"{name}.stl", mesh.stl_bytes()),
            "landmarks": write_atomic(out / f"{name}.mrk.json", mesh.markups_json())}

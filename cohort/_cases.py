"""The study's work items: one task per patient (its mesh) and one per patient x path.

Everything here is a top-level function of picklable arguments, so that a Dask worker
on another machine runs it from the installed ``tipplan`` package. A task never raises:
whatever goes wrong becomes a ``status = "failed"`` row (or a patient bundle with an
``error``, which fails its cases) with a one-line error naming the file.
"""

from __future__ import annotations

import math
import tempfile
import time
import traceback
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from plancore import Calibration, HardwareLimits, TipplanError, Wire
from plancore.execution import TABLE_I_NOISE, ExecutionNoise
from plancore.mechanics import WireMechanics
from plancore.metrics import resample_at_arc_length, shape_errors
from plancore.robust import row_fields
from plancore.standard_tips import (
    DENSE_SPACING_MM,
    FAMILIES,
    place_catalogue,
    standard_catalogue,
)

POPULATION = "population"
MESHES = "meshes"


@dataclass(frozen=True)
class StudySettings:
    """What every case shares: the wire, the robot's calibration and limits, the seed.

    The planner runs with the product's settings (``plan-tip``): free feeds and the
    profile's clearance margin. ``navigation`` (a :class:`cohort.NavigationDesign`) adds
    the navigation endpoint, with the wire's ``mechanics`` and the robot's execution
    ``execution_noise`` (default the Table I fit, ``plancore.execution.TABLE_I_NOISE``).
    """

    seed: int
    calibration: Calibration
    limits: HardwareLimits
    wire: Wire
    profile_name: str = ""
    profile_sha256: str = ""
    use_lumen: bool = True
    lumen_margin_mm: float = 0.05
    free_feeds: bool = True
    # the executed result of every planned tip (plancore.robust), the robust choice, and
    # the noise the navigation endpoint executes robot-shaped tips with
    execution_noise: ExecutionNoise = TABLE_I_NOISE
    executed_samples: int = 200
    robust: bool = True
    navigation: Any = None
    mechanics: WireMechanics | None = None

    def identity(self) -> dict[str, Any]:
        """The fields that make two runs the same study (checked on resume)."""
        out = {"seed": self.seed, "theta_per_pinch_rad": self.calibration.theta_per_pinch_rad,
               "max_pinches": self.limits.max_pinches,
               "roll_step_rad": self.limits.roll_step_rad, "wire": self.wire.to_dict(),
               "profile_sha256": self.profile_sha256, "use_lumen": self.use_lumen,
               "lumen_margin_mm": self.lumen_margin_mm, "free_feeds": self.free_feeds,
               "execution_noise": self.execution_noise.to_dict(),
               "executed_samples": self.executed_samples, "robust": self.robust,
               "navigation": None}
        if self.navigation is not None:
            out["navigation"] = {**self.navigation.identity(),
                                 "mechanics": self.mechanics.to_dict()
                                 if self.mechanics is not None else None}
        return out


@dataclass(frozen=True)
class Case:
    """One patient x path.

    case_id : "PATIENT:PATH"; source : "population" or "meshes"
    patient_index : population index (-1 for real meshes)
    mesh, landmarks, units : the real mesh's files (None for population patients)
    """

    case_id: str
    source: str
    patient_id: str
    patient_index: int
    path: str
    mesh: str | None = None
    landmarks: str | None = None
    units: str = "mm"

    @property
    def path_type(self) -> str:
        """The path's distal end without the side suffix: ``ica-r_pcom-r`` -> ``pcom``."""
        return self.path.split("_")[-1].removesuffix("-r")

    @property
    def side(self) -> str:
        return "right" if self.path.split("_")[-1].endswith("-r") else "left"


@dataclass
class PatientBundle:
    """A patient as shipped to its path tasks: parameters, surface, landmarks, centerlines.

    row : parameter record (population) or mesh description
    stl : the surface (population patients; empty for real meshes, read from their path)
    markups : landmarks (.mrk.json text; empty for real meshes)
    centerlines_csv : the patient's centerline network (line_id,x,y,z,radius), extracted
        once here so that every path of the patient uses the same network
    error : why the patient could not be built (one line), or ""; its cases fail with it
    """

    row: dict[str, Any]
    stl: bytes
    markups: str
    centerlines_csv: str
    checks: dict[str, Any] = field(default_factory=dict)
    error: str = ""


def error_line(exc: BaseException) -> str:
    """One line for a failed row: the message of an input error (it names the file and
    the fix); for anything else also its type and where it was raised."""
    text = " ".join(str(exc).split())
    if isinstance(exc, TipplanError):
        return text
    tb = traceback.extract_tb(exc.__traceback__)
    where = f" ({Path(tb[-1].filename).name}:{tb[-1].lineno})" if tb else ""
    return f"{type(exc).__name__}: {text}{where}"


def _extract_centerlines(mesh_path: Path, first_path: str, landmarks: str | None,
                         units: str) -> str:
    import anatomy  # noqa: PLC0415

    target = anatomy.target_from_vessel(mesh_path, path=first_path, landmarks=landmarks,
                                        units=units, progress=False)
    with tempfile.TemporaryDirectory(prefix="tipplan-cohort-") as tmp:
        out = Path(tmp) / "centerlines.csv"
        anatomy.write_centerlines_csv(out, target.centerlines)
        return out.read_text(encoding="utf-8")


def build_population_patient(seed: int, index: int, first_path: str) -> PatientBundle:
    """Draw and mesh population patient ``index`` (:func:`anatomy.population.sample_patient`)
    and extract its centerlines (inlet at ``first_path``'s start); never raises (a
    failure is the bundle's ``error``)."""
    from anatomy.population import sample_patient  # noqa: PLC0415 - worker side

    row = {"patient_id": f"p{index:04d}", "patient_index": index}
    try:
        t0 = time.perf_counter()
        patient, mesh = sample_patient(seed, index)
        stl, marks = mesh.stl_bytes(), mesh.markups_json()
        t1 = time.perf_counter()
        with tempfile.TemporaryDirectory(prefix="tipplan-cohort-") as tmp:
            path = Path(tmp) / f"{patient.patient_id}.stl"
            path.write_bytes(stl)
            path.with_suffix(".mrk.json").write_text(marks, encoding="utf-8")
            cl = _extract_centerlines(path, first_path, None, "mm")
    except Exception as exc:  # noqa: BLE001 - recorded; the patient's cases fail with it
        return PatientBundle(row, b"", "", "", error=f"patient {index}: {error_line(exc)}")
    checks = {**mesh.checks, "time_mesh_s": t1 - t0,
              "time_centerlines_s": time.perf_counter() - t1}
    return PatientBundle(patient.row(), stl, marks, cl, checks)


def build_mesh_patient(case: Case) -> PatientBundle:
    """A real mesh's centerlines (the mesh stays at its path, read by the path tasks);
    never raises (a failure is the bundle's ``error``, naming the file)."""
    t0 = time.perf_counter()
    row = {"patient_id": case.patient_id, "mesh": case.mesh, "landmarks": case.landmarks,
           "units": case.units}
    try:
        cl = _extract_centerlines(Path(case.mesh), case.path, case.landmarks, case.units)
    except Exception as exc:  # noqa: BLE001 - recorded; the patient's cases fail with it
        return PatientBundle(row, b"", "", "", error=error_line(exc))
    return PatientBundle(row, b"", "", cl, {"time_centerlines_s": time.perf_counter() - t0})


def case_rng(seed: int, case_id: str) -> np.random.Generator:
    """The planner's generator for one case: fixed by the study seed and the case id."""
    return np.random.default_rng([int(seed), zlib.crc32(case_id.encode())])


def _side_columns(bundle: PatientBundle | None, case: Case) -> dict[str, Any]:
    if bundle is None or case.source != POPULATION:
        return {"siphon": "", "pcom_variant": "", "pcom_diameter_mm": math.nan}
    row = bundle.row
    pre = f"{case.side}_"
    return {"siphon": row[pre + "siphon"], "pcom_variant": row[pre + "pcom_variant"],
            "pcom_diameter_mm": row[pre + "pcom_diameter_mm"],
            "ica_cavernous_diameter_mm": row[pre + "ica_cavernous_diameter_mm"],
            "ica_bend_at_pcom_deg": row[pre + "ica_bend_at_pcom_deg"],
            "patient_attempts": row["attempts"]}


def _clearance_batch(target: Any, point_sets: list[np.ndarray], wire_diameter_mm: float
                     ) -> list[np.ndarray]:
    """Clearances (mm) of several base-frame polylines in one query: signed distance to
    the mesh wall (> 0 inside, by winding number) minus the wire radius."""
    from anatomy import WallDistance  # noqa: PLC0415

    sizes = [len(p) for p in point_sets]
    d = WallDistance(target.vessel, target.transform)(np.vstack(point_sets))
    return np.split(d - 0.5 * wire_diameter_mm, np.cumsum(sizes)[:-1])


def _lumen_options(target: Any, settings: StudySettings) -> dict[str, Any]:
    """The planner's lumen constraint for this target (anatomy.lumen_for_target)."""
    if not settings.use_lumen:
        return {}
    from anatomy import lumen_for_target  # noqa: PLC0415

    return {"lumen": lumen_for_target(target, settings.wire.diameter_mm,
                                      settings.lumen_margin_mm)}


def _executed(plan: Any, target: Any, settings: StudySettings, lumen: Any, case: Case) -> Any:
    """The planned tip's executed result (and the robust choice), against the wall."""
    from anatomy import lumen_for_target  # noqa: PLC0415
    from plancore.robust import choose_robust  # noqa: PLC0415

    wall = lumen if lumen is not None else lumen_for_target(
        target, settings.wire.diameter_mm, settings.lumen_margin_mm)
    seed = int(case_rng(settings.seed, case.case_id).integers(0, 2**63 - 1))
    return choose_robust(plan, noise=settings.execution_noise, lumen=wall,
                         samples=settings.executed_samples, seed=seed, robust=settings.robust)


def score_case(case: Case, settings: StudySettings, mesh_path: Path,
               centerlines: Path | None) -> dict[str, Any]:
    """Plan the case's tip, place every standard tip, and score them all the same way."""
    import anatomy  # noqa: PLC0415
    from plancore.planner import plan_tip  # noqa: PLC0415

    wire = settings.wire
    t0 = time.perf_counter()
    anat = {"landmarks": case.landmarks, "units": case.units} if case.mesh else {}
    target = anatomy.target_from_vessel(mesh_path, path=case.path,
                                        tip_length_mm=wire.tip_length_mm, progress=False,
                                        centerlines=centerlines, **anat)
    t1 = time.perf_counter()
    lumen = _lumen_options(target, settings)
    plan = plan_tip(target.base_frame_points, calibration=settings.calibration,
                    limits=settings.limits, wire=wire, rng=case_rng(settings.seed, case.case_id),
                    provenance={"source": "cohort", "case": case.case_id},
                    free_feeds=settings.free_feeds, **lumen)
    executed = _executed(plan, target, settings, lumen.get("lumen"), case)
    plan = executed.plan
    t2 = time.perf_counter()
    goal = target.base_frame_points
    planned = plan.alignment.to_input_frame(plan.predicted_points_mm)
    s_dense = np.linspace(0.0, wire.shaped_length_mm,
                          int(math.ceil(wire.shaped_length_mm / DENSE_SPACING_MM)) + 1)
    planned_dense = resample_at_arc_length(planned, s_dense)
    e_plan = shape_errors(planned, goal)
    placed = place_catalogue(standard_catalogue(wire, settings.calibration, settings.limits),
                             goal)
    clear = _clearance_batch(target, [planned_dense] + [p.dense for p in placed],
                             wire.diameter_mm)
    t3 = time.perf_counter()
    c_plan, c_std = float(clear[0].min()), [float(c.min()) for c in clear[1:]]
    row: dict[str, Any] = {
        "planned_rms_mm": e_plan.rms, "planned_max_mm": e_plan.max,
        "planned_min_clearance_mm": c_plan, "planned_penetrates": c_plan < 0.0,
        "planned_penetration_mm": max(0.0, -c_plan),
        "planner_rms_mm": plan.errors.rms, "planner_lumen": bool(lumen),
        "planner_lumen_feasible": plan.feasible,
        "planned_counts": " ".join(str(c) for c in plan.counts),
        "planned_rolls_deg": " ".join(f"{r:.3f}" for r in plan.rolls_deg),
        "planned_torque_deg": plan.global_roll_deg,
        **row_fields(executed.document()),
    }
    best = placed[0]
    safe = [i for i, c in enumerate(c_std) if c >= 0.0]
    for label, i in (("std_best", 0), ("std_safe", safe[0] if safe else None)):
        if i is None:
            row.update({f"{label}_name": "", f"{label}_family": "", f"{label}_rms_mm": math.nan,
                        f"{label}_min_clearance_mm": math.nan, f"{label}_torque_deg": math.nan,
                        f"{label}_penetrates": False})
            continue
        p = placed[i]
        row.update({f"{label}_name": p.tip.name, f"{label}_family": p.tip.family,
                    f"{label}_rms_mm": p.rms_mm, f"{label}_min_clearance_mm": c_std[i],
                    f"{label}_torque_deg": math.degrees(p.torque_rad),
                    f"{label}_penetrates": c_std[i] < 0.0})
    row["std_best_penetration_mm"] = max(0.0, -c_std[0])
    for fam in FAMILIES:
        i = next(k for k, p in enumerate(placed) if p.tip.family == fam)
        row[f"std_{fam}_rms_mm"] = placed[i].rms_mm
        row[f"std_{fam}_min_clearance_mm"] = c_std[i]
    row["rms_gain_mm"] = best.rms_mm - e_plan.rms
    row["clearance_gain_mm"] = c_plan - c_std[0]
    row.update({"time_anatomy_s": t1 - t0, "time_plan_s": t2 - t1, "time_score_s": t3 - t2,
                "window_start_mm": target.window.s_start, "window_end_mm": target.window.s_end,
                "window_rule": target.window.rule})
    if settings.navigation is not None:
        row.update(_navigation_columns(case, settings, target, plan))
        row["time_navigation_s"] = time.perf_counter() - t3
    return row


def _navigation_columns(case: Case, settings: StudySettings, target: Any, plan: Any
                        ) -> dict[str, Any]:
    from ._navigate import navigate_case  # noqa: PLC0415
    from ._shapes import planned_study_tip  # noqa: PLC0415

    tip = planned_study_tip(plan.commands, settings.calibration, "RMS-planned")
    return navigate_case(target, tip, plan.global_roll_rad, case_id=case.case_id,
                         seed=settings.seed, wire=settings.wire,
                         calibration=settings.calibration, limits=settings.limits,
                         mechanics=settings.mechanics, noise=settings.execution_noise,
                         design=settings.navigation,
                         field_source="centerlines" if case.source == POPULATION else "mesh",
                         plan=plan)


def _scored(case: Case, settings: StudySettings, bundle: PatientBundle | None
            ) -> dict[str, Any]:
    """:func:`score_case` with ``status``, or ``status`` "failed" and a one-line error."""
    try:
        with tempfile.TemporaryDirectory(prefix="tipplan-cohort-") as tmp:
            if case.mesh is not None:
                mesh_path = Path(case.mesh)
            else:
                mesh_path = Path(tmp) / f"{case.patient_id}.stl"
                mesh_path.write_bytes(bundle.stl)
                mesh_path.with_suffix(".mrk.json").write_text(bundle.markups, encoding="utf-8")
            centerlines = None
            # the shared network is written in mm and read back in the mesh's units: a
            # mesh in cm or m extracts its own per case
            if bundle is not None and bundle.centerlines_csv and case.units == "mm":
                centerlines = Path(tmp) / "centerlines.csv"
                centerlines.write_text(bundle.centerlines_csv, encoding="utf-8")
            return {**score_case(case, settings, mesh_path, centerlines), "status": "ok",
                    "error": ""}
    except Exception as exc:  # noqa: BLE001 - a failed case is recorded, the study goes on
        return {"status": "failed", "error": error_line(exc)}


def run_case(case: Case, settings: StudySettings, bundle: PatientBundle | None = None
             ) -> dict[str, Any]:
    """One study row for ``case`` (``status`` "ok" or "failed" with ``error``).

    ``bundle``: the patient's surface (population) and centerlines; without one the
    case extracts the centerlines itself.
    """
    t0 = time.perf_counter()
    row: dict[str, Any] = {"case_id": case.case_id, "source": case.source,
                           "patient_id": case.patient_id, "patient_index": case.patient_index,
                           "path": case.path, "path_type": case.path_type, "side": case.side}
    if bundle is not None and bundle.error:  # the patient failed: so do its cases
        row.update({"status": "failed", "error": bundle.error})
    else:
        row.update(_side_columns(bundle, case))
        row.update(_scored(case, settings, bundle))
    import socket  # noqa: PLC0415

    row.update({"time_total_s": time.perf_counter() - t0, "host": socket.gethostname()})
    return row

"""The main job end to end, as library functions the CLI calls.

``mesh -> centerlines -> path -> tip target -> plan -> fit check -> compiled sequence``,
then the output folder: ``plan.json`` (sealed, with the anatomy target and the fit check
in it), the sequence in the chosen export format, ``target.csv``, ``centerlines.csv``
(and ``.vtp`` with vtk), and the report figures. A Python user can call
:func:`plan_from_vessel` / :func:`plan_from_points` and :func:`write_outputs` directly.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from plancore import Calibration, HardwareLimits, Wire
from plancore.fileio import write_atomic
from plancore.planner import PlanResult, choose_segments, plan_tip
from plancore.robust import ExecutedOptions, summary_lines

from .background import Background
from .outfolder import OutputFolder
from .stagetimes import StageTimes

# the navigation study's files (plan-tip --navigate); the same names as
# navigation.report.NAVIGATION_FILES, kept here so that planning does not import navigation
NAVIGATION_FILES = ("navigation.json", "navigation.html", "navigation_torque_windows.png")

# export format -> file name of the compiled sequence
SEQUENCE_FILES = {"csv": "sequence.csv", "lra": "sequence.lra.csv", "ybc": "sequence.ybc.csv",
                  "firmware": "sequence.firmware.txt", "json": "sequence.json"}


# the executed result and the robust choice, as the CLI makes them (None: neither)
DEFAULT_EXECUTED = ExecutedOptions()

# every file a run may write, checked before the work (OutputFolder.check); stale ones
# of an earlier run are removed if the folder's manifest says the tool wrote them
OUTPUT_FILES = ("plan.json", *SEQUENCE_FILES.values(), "target.csv", "centerlines.csv",
                "centerlines.vtp", "report_vessel_path.png", "report_target_vs_plan.png",
                "report_segment_errors.png", "report.html", "slicer/target_window.mrk.json",
                "slicer/planned_tip.mrk.json", "slicer/narrowest_point.mrk.json",
                "slicer/planned_wire.stl")


@dataclass
class PipelineResult:
    """Everything one run produced (before writing files).

    Attributes
    ----------
    plan : PlanResult
    document : dict, the sealed plan JSON (planner fields + profile + anatomy + fit check)
    target : anatomy.AnatomyTarget or None (None for a plain point target)
    fit : anatomy.FitCheck or None
    planned_base_frame : (n+1, 3) float, mm, the planned tip in the target's base frame
    planned_patient : (n+1, 3) float, mm, or None: the planned tip in patient axes
    program : robot.Program, the compiled sequence
    warnings : list of str, what a forced compile overrode
    files : dict name -> Path, filled by :func:`write_outputs`
    narrowest : dict or None, where the fit check found the least clearance along the
        wire: ``s_mm`` (arc length from the tip's base) and ``segment`` (1 = distal)
    stage_times : StageTimes, wall and CPU seconds of every stage that ran
    """

    plan: PlanResult
    document: dict[str, Any]
    target: Any
    fit: Any
    planned_base_frame: np.ndarray
    planned_patient: np.ndarray | None
    program: Any
    warnings: list[str] = field(default_factory=list)
    files: dict[str, Path] = field(default_factory=dict)
    navigation: Any = None  # a navigation.NavigationStudy (plan-tip --navigate)
    narrowest: dict[str, Any] | None = None
    stage_times: StageTimes = field(default_factory=StageTimes)


def _compile(document: dict[str, Any], profile: Any, what_if: bool
             ) -> tuple[Any, list[str]]:
    """Compile for ``profile``.

    A what-if plan (theta or limits overridden) is compiled with the mismatch accepted;
    if the profile cannot execute it at all (e.g. more pinches than it allows), the
    plan is kept without a compiled sequence and the reason is returned as a warning.
    """
    import robot

    try:
        checked = robot.check_plan(document, profile, force=what_if, penetration_ok=True)
        program = robot.compile_plan(checked, profile)
    except robot.RobotError as exc:
        if not what_if:
            raise
        return None, [f"not compiled for profile {profile.name!r}: {exc}"]
    notes = [f"what-if plan: {w}; the robot refuses it unless 'plan-tip send --force'"
             for w in getattr(checked, "warnings", ())]
    return program, notes


def _finish(plan: PlanResult, profile: Any, target: Any, fit: Any,
            force: bool, more: dict[str, Any] | None = None,
            times: StageTimes | None = None) -> PipelineResult:
    extras: dict[str, Any] = {"profile": {"name": profile.name, "sha256": profile.sha256},
                              **(more or {})}
    planned = plan.alignment.to_input_frame(plan.predicted_points_mm)
    patient = None
    if target is not None:
        patient = _patient(target, planned)
        extras["anatomy"] = {"target": target.to_dict(), "fit_check": fit.to_dict(),
                             "planned_tip_patient_mm": np.round(patient, 6).tolist()}
    plan = plan.with_extras(**extras)
    doc = plan.to_document()
    times = StageTimes() if times is None else times
    # a plan that leaves the vessel is written and compiled, but marked: send refuses it
    with times.stage("compile"):
        program, warnings = _compile(doc, profile, force)
    if not plan.feasible:
        warnings.insert(0, infeasible_message(plan, target))
    warnings += _diagnose(plan)
    return PipelineResult(plan, doc, target, fit, planned, patient, program, warnings,
                          stage_times=times)


def with_navigation(result: PipelineResult, profile: Any, force: bool,
                    section: dict[str, Any]) -> PipelineResult:
    """The same plan with a ``navigation`` section in its document (sealed and compiled
    again, so the checksum and the program cover it)."""
    out = _finish(result.plan, profile, result.target, result.fit, force,
                  {"navigation": section}, result.stage_times)
    out.navigation = result.navigation
    out.narrowest = result.narrowest
    return out


def infeasible_message(plan: PlanResult, target: Any = None) -> str:
    """One line: no plan stays inside, the smallest violation, what would make it fit."""
    lum = plan.lumen or {}
    narrow = lum.get("narrowest", {})
    m = plan.limits.max_pinches
    tip = plan.wire.tip_length_mm
    fixes = [f"more pinches (profile max_pinches > {m})",
             f"more segments (--segments {plan.n + 2})",
             f"a shorter tip (--tip-length {max(1.0, tip - 4):g})"]
    if target is not None:
        fixes.append(f"a window ending earlier (--window-end {target.window.s_end - 2:.1f})")
    return (f"no plan within the profile's limits keeps the tip inside the vessel: the best "
            f"comes {lum.get('min_clearance_mm', float('nan')):.3f} mm from the wall "
            f"(required {lum.get('required_clearance_mm', float('nan')):.3f} mm, violation "
            f"{lum.get('violation_mm', float('nan')):.3f} mm at {narrow.get('s_mm', 0):.1f} mm "
            f"along the tip, segment {narrow.get('segment', '?')}); try "
            + ", ".join(fixes) + "; 'plan-tip send' refuses it without --force")


def _diagnose(plan: PlanResult) -> list[str]:
    """Notes on plans that cannot follow their target well, with what to change."""
    notes = []
    m = plan.limits.max_pinches
    at_max = [k + 1 for k, c in enumerate(plan.counts) if c == m]
    if plan.errors.max > 0.5 and len(at_max) >= max(2, plan.n // 4):
        notes.append(f"segments {at_max} use the maximum of {m} pinches and the max error is "
                     f"{plan.errors.max:.2f} mm: the target bends more than {m} x "
                     f"{plan.calibration.theta_per_pinch_deg:.2f} deg per segment allows "
                     "(raise the profile's max_pinches or shorten --tip-length)")
    free = plan.extras.get("unconstrained")
    if free is not None and plan.feasible and plan.errors.rms > 2 * free["rms_mm"] + 0.1:
        notes.append(f"keeping the tip inside the vessel costs fit: RMS {plan.errors.rms:.2f} mm "
                     f"against {free['rms_mm']:.2f} mm without the lumen (which comes "
                     f"{free['min_clearance_mm']:.2f} mm from the wall); more pinches (profile "
                     f"max_pinches > {m}) or more segments (--segments {plan.n + 2}) would "
                     "follow the vessel better")
    pts = np.asarray(plan.target_points_mm)
    first = pts[1] - pts[0]
    cos_z = float(first[2] / max(np.linalg.norm(first), 1e-12))
    if plan.alignment.mode == "base" and cos_z < math.cos(math.radians(60)) \
            and plan.errors.rms > 0.5:
        notes.append(f"the target leaves its base at {math.degrees(math.acos(cos_z)):.0f} deg "
                     "from the shaft (+z) and fits poorly: point targets are in the base frame "
                     "(first point = base, shaft along +z); for a shape of unknown pose use "
                     "--align rigid")
    return notes


def _patient(target: Any, base_points: np.ndarray) -> np.ndarray:
    t = np.asarray(target.transform, dtype=float)
    return base_points @ t[:3, :3].T + t[:3, 3]


def _executed(plan: PlanResult, profile: Any, lumen: Any,
              options: ExecutedOptions | None) -> tuple[PlanResult, dict[str, Any]]:
    """The executed result under the profile's noise and the robust choice
    (:mod:`plancore.robust`): the chosen plan and the document's ``executed`` field."""
    if options is None:
        return plan, {}
    out = options.run(plan, lumen=lumen, default_noise=profile.execution_noise(),
                      default_source=profile.execution_noise_source)
    return out.plan, {"executed": out.document()}


def plan_from_points(points_mm: np.ndarray, *, profile: Any, calibration: Calibration,
                     limits: HardwareLimits, force: bool = False,
                     executed: ExecutedOptions | None = DEFAULT_EXECUTED,
                     **plan_options: Any) -> PipelineResult:
    """Plan a point target and compile it for ``profile``.

    ``plan_options`` go to :func:`plancore.planner.plan_tip` (``wire``,
    ``segment_length_mm``, ``align``, ``joints``, ``exact``, ``rng``, ``provenance``).
    ``force`` compiles a plan whose calibration or limits differ from the profile's.
    ``executed``: the executed result and robust choice (None: neither).
    """
    times = StageTimes()
    with times.stage("plan"):
        plan = plan_tip(points_mm, calibration=calibration, limits=limits, **plan_options)
        plan, extras = _executed(plan, profile, None, executed)
    return _finish(plan, profile, None, None, force, extras, times=times)


def plan_from_vessel(mesh_path: str | Path | None, path: str, *, profile: Any,
                     calibration: Calibration, limits: HardwareLimits, wire: Wire,
                     force: bool = False, anatomy_options: dict[str, Any] | None = None,
                     progress: bool = True, free_feeds: bool = True, lumen: bool = True,
                     margin_mm: float | None = None,
                     auto_segments: tuple[int, ...] | None = None,
                     compare_unconstrained: bool = True, parallel: bool = False,
                     base_points_mm: np.ndarray | None = None,
                     executed: ExecutedOptions | None = DEFAULT_EXECUTED,
                     **plan_options: Any) -> PipelineResult:
    """Mesh (None = bundled phantom) -> named path -> tip target -> plan -> fit check.

    The plan keeps the whole wire inside the lumen (``lumen``, the clearance margin from
    the profile unless ``margin_mm``) with free feeds (``free_feeds``); the plan without
    the lumen is planned too for comparison (``compare_unconstrained``), with
    ``parallel`` in a forked child beside the plan (the CLI: one job, two cores; a caller
    that runs many jobs in parallel leaves it off). With
    ``auto_segments`` (candidate counts) the count is chosen by
    :func:`plancore.planner.choose_segments`. The fit check samples the whole wire
    (every 0.05 mm of every segment), not only the joints. ``executed`` predicts what
    the wire will do under the profile's execution noise and, by default, chooses the
    plan by it (:mod:`plancore.robust`; None: neither).

    ``base_points_mm`` (m, 3) replaces the target window as the shape to plan (in the
    target's base frame): the navigation objective plans the tip it chose this way, with
    the lumen and the fit check as for any plan.

    ``anatomy_options`` go to :func:`anatomy.target_from_vessel` (``landmarks``,
    ``units``, ``coords``, ``window_end_mm``, ``centerlines``, ``backend``);
    ``plan_options`` to :func:`plancore.planner.plan_tip`.
    """
    times = StageTimes()
    with times.stage("import anatomy"):
        import anatomy
    with times.stage("anatomy"):
        target = anatomy.target_from_vessel(mesh_path, path=path,
                                            tip_length_mm=wire.tip_length_mm,
                                            progress=progress, **(anatomy_options or {}))
    provenance = {"source": "anatomy", "path": path,
                  "mesh": str(mesh_path) if mesh_path else "bundled phantom",
                  **plan_options.pop("provenance", {})}
    margin = profile.clearance_margin_mm if margin_mm is None else float(margin_mm)
    with times.stage("lumen"):
        lum = anatomy.lumen_for_target(target, wire.diameter_mm, margin) if lumen else None
    rng = plan_options.pop("rng", None)
    seed = rng.bit_generator.state if rng is not None else None

    def _rng() -> np.random.Generator:  # every plan of the run from the same seed state
        if seed is None:
            return np.random.default_rng(0)
        g = np.random.default_rng()
        g.bit_generator.state = seed
        return g

    def run(n: int | None, with_lumen: bool) -> PlanResult:
        opts = dict(plan_options)
        w = wire
        if n is not None:
            w = Wire(tip_length_mm=wire.tip_length_mm, diameter_mm=wire.diameter_mm,
                     segment_length_mm=wire.tip_length_mm / n, n_segments=n, name=wire.name)
            opts["segment_length_mm"] = wire.tip_length_mm / n
        goal = target.base_frame_points if base_points_mm is None else base_points_mm
        return plan_tip(goal, calibration=calibration, limits=limits,
                        wire=w, provenance=provenance, rng=_rng(),
                        lumen=lum if with_lumen else None, free_feeds=free_feeds, **opts)

    compare = lum is not None and compare_unconstrained
    background = None
    if compare and not auto_segments:  # independent of the plan: with parallel, beside it
        background = _beside({"plan without lumen": lambda: _unconstrained(run(None, False),
                                                                           lum)}, parallel)
    segments_rows = None
    with times.stage("plan"):
        if auto_segments:
            plan, segments_rows = choose_segments(lambda n: run(n, True),
                                                  tuple(auto_segments))
        else:
            plan = run(None, True)
        # the wall as the executed wires meet it, also when the plan ignored it (--no-lumen)
        wall = lum if lum is not None or executed is None else anatomy.lumen_for_target(
            target, wire.diameter_mm, margin)
        plan, extras = _executed(plan, profile, wall, executed)
    if segments_rows is not None:
        extras["segment_choice"] = {"candidates": segments_rows,
                                    "rule": "smallest n with RMS <= best (1 + 5 %) + 0.01 mm, "
                                            "plans inside the vessel first"}
    if background is not None:
        extras["unconstrained"] = _join(background, times, "plan without lumen")[
            "plan without lumen"]
    elif compare:
        with times.stage("plan without lumen"):
            extras["unconstrained"] = _unconstrained(run(plan.n, False), lum)
    along = plan_points_along_wire(plan)
    with times.stage("fit check"):
        fit = anatomy.fit_check(target, plan.alignment.to_input_frame(along), wire.diameter_mm)
    if plan.lumen is not None:  # the narrowest point where a clinician looks: patient axes
        narrow = plan.alignment.to_input_frame(
            np.asarray([plan.lumen["narrowest"]["point_plan_mm"]], dtype=float))
        extras["narrowest_point_patient_mm"] = np.round(_patient(target, narrow)[0],
                                                        6).tolist()
    result = _finish(plan, profile, target, fit, force, extras, times)
    result.narrowest = narrowest_along_wire(plan, along, fit.worst_point)
    return result


def _beside(stages: dict[str, Callable[[], Any]], parallel: bool) -> Background:
    """Run the named stages (in order) in a forked child with ``parallel``, else in this
    process when :func:`_join` asks; each stage timed where it runs."""
    def work() -> tuple[dict[str, Any], StageTimes]:
        own, values = StageTimes(), {}
        for name, fn in stages.items():
            with own.stage(name):
                values[name] = fn()
        return values, own

    return Background(work, fork=parallel)


def _join(job: Background, times: StageTimes, what: str) -> dict[str, Any]:
    """The values of :func:`_beside`'s stages, their times added to ``times`` (as
    parallel ones if a child ran them; the parent's wait is a stage of its own)."""
    if job.in_child:
        with times.stage(f"waiting for: {what}"):
            values, own = job.result()
    else:
        values, own = job.result()
    for name, row in own.items():
        times.add(name, row["wall_s"], row["cpu_s"], parallel=job.forked)
    return values


def _unconstrained(free: PlanResult, lum: Any) -> dict[str, Any]:
    """The plan without the lumen, as the document's ``unconstrained`` field."""
    free_clear = lum.wall_clearance(free.alignment.to_input_frame(plan_points_along_wire(free)))
    return {"rms_mm": free.rms_mm, "max_mm": free.errors.max,
            "min_clearance_mm": float(free_clear.min()),
            "counts": list(free.counts), "feeds_mm": list(free.feeds_mm),
            "plan_time_s": free.wall_time_s,
            "note": "the same planner without the lumen constraint, for comparison"}


def narrowest_along_wire(plan: PlanResult, along: np.ndarray, index: int) -> dict[str, Any]:
    """Arc length (mm from the tip's base) and segment (1 = distal) of sample ``index`` of
    the wire sampled by :func:`plan_points_along_wire` (``along``, (m, 3))."""
    from plancore import arc_length

    s = float(arc_length(np.asarray(along, dtype=float))[int(index)])
    joints = np.concatenate([[0.0], np.cumsum(np.asarray(plan.feeds_mm)[::-1])])
    j = int(np.clip(np.searchsorted(joints, s, side="left") - 1, 0, plan.n - 1))
    return {"s_mm": s, "segment": plan.n - j}


def plan_points_along_wire(plan: PlanResult, spacing_mm: float = 0.05) -> np.ndarray:
    """The planned wire's axis sampled along every straight segment, plan frame (m, 3)."""
    pts = np.asarray(plan.predicted_points_mm, dtype=float)
    out = [pts[:1]]
    for a, b in zip(pts[:-1], pts[1:], strict=True):
        k = max(1, math.ceil(float(np.linalg.norm(b - a)) / spacing_mm))
        t = np.arange(1, k + 1)[:, None] / k
        out.append(a + t * (b - a))
    return np.vstack(out)


def _points_csv(points: np.ndarray) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["x_mm", "y_mm", "z_mm"])
    for p in np.asarray(points, dtype=float):
        w.writerow([f"{v:.6f}" for v in p])
    return buf.getvalue()


def write_outputs(result: PipelineResult, out_dir: str | Path, *, fmt: str = "csv",
                  figures: bool = True, parallel: bool = False) -> dict[str, Path]:
    """Write plan.json, the sequence, target/centerline files and the report figures.

    Every file is written atomically through :class:`tipplan_cli.outfolder.OutputFolder`
    (``out / name`` claims the name): the folder's manifest lists what the run wrote, a
    file the tool did not write is never replaced or removed, and a killed run is told
    apart from a complete one. Returns name -> path (also kept in ``result``). With
    ``parallel`` the vessel figure is drawn in a forked child beside the rest.

    Raises
    ------
    OutputFolderError
        ``out_dir`` is unusable, or holds a file at one of the output names that the tool
        did not write (checked before anything is written).
    """

    folder = OutputFolder(out_dir)
    folder.check(planned_outputs(anatomy=result.target is not None, fmt=fmt, figures=figures,
                                 sequence=result.program is not None,
                                 navigation=result.navigation is not None))
    with folder as out:
        return _write_files(result, out, fmt, figures, parallel)


def planned_outputs(*, anatomy: bool, fmt: str = "csv", figures: bool = True,
                    sequence: bool = True, navigation: bool = False) -> list[str]:
    """The files a run writes: ``anatomy`` (a vessel target, not a point file), the
    sequence ``fmt``, ``figures``; files added to :func:`write_outputs` belong here too."""
    names = ["plan.json", "target.csv"]
    if sequence:
        names.append(SEQUENCE_FILES[fmt])
    if anatomy:
        names += ["centerlines.csv", "centerlines.vtp"]
    if figures:
        names += ["report_target_vs_plan.png", "report_segment_errors.png", "report.html"]
        if anatomy:
            names += ["report_vessel_path.png", "slicer/target_window.mrk.json",
                      "slicer/planned_tip.mrk.json", "slicer/narrowest_point.mrk.json",
                      "slicer/planned_wire.stl"]
    if navigation:
        names += list(NAVIGATION_FILES)
    return names


def check_output_folder(out_dir: str | Path, names: list[str],
                        inputs: dict[str, Any] | None = None) -> None:
    """Refuse an unusable ``--out`` before any work (see :class:`OutputFolder.check`):
    ``names`` from :func:`planned_outputs`; ``inputs``: option -> input file, so that a
    run never replaces its own input."""
    OutputFolder(out_dir, inputs=inputs).check(names)


def _write_files(result: PipelineResult, out: Any, fmt: str, figures: bool,
                 parallel: bool) -> dict[str, Path]:
    import robot
    from plancore import dumps_plan

    times = result.stage_times
    files: dict[str, Path] = {}
    with times.stage("files"):
        files["plan"] = write_atomic(out / "plan.json", dumps_plan(result.document))
        if result.program is not None:
            files["sequence"] = write_atomic(out / SEQUENCE_FILES[fmt],
                                             robot.export_program(result.program, fmt))
        plan = result.plan
        files["target"] = write_atomic(out / "target.csv", _points_csv(
            plan.alignment.to_input_frame(plan.target_points_mm)))
        if result.target is not None:
            import anatomy

            files["centerlines"] = anatomy.write_centerlines_csv(
                out / "centerlines.csv", result.target.centerlines)
            if anatomy.vtk_available():
                files["centerlines_vtp"] = anatomy.write_centerlines_vtp(
                    out / "centerlines.vtp", result.target.centerlines)
    if figures:
        scene = None
        with times.stage("report: import matplotlib"):  # before a fork: once
            import matplotlib.backends.backend_agg  # noqa: F401
            import matplotlib.figure  # noqa: F401
        if result.target is not None:
            from anatomy.report import scene_from_target

            with times.stage("report scene"):
                scene = scene_from_target(result.target, result.planned_patient,
                                          plan.wire.diameter_mm)
        # the folder claims the names here, in the process that writes its manifest
        vessel_png, target_png = out / "report_vessel_path.png", out / "report_target_vs_plan.png"
        errors_png = out / "report_segment_errors.png"
        # the vessel and the error figures, with parallel in a forked child, beside the
        # target figure and report.html here (about half the work each)
        child = {"figure: errors": lambda: _error_figure(result, errors_png)}
        if result.target is not None:
            child = {"figure: vessel": lambda: _vessel_figure(result, vessel_png, scene),
                     **child}
        background = _beside(child, parallel)
        with times.stage("figure: target vs plan"):
            files["figure_target"] = _target_figure(result, target_png)
        from anatomy.report import write_plan_views  # the 3D report and 3D Slicer files

        with times.stage("report.html + slicer/"):
            views = write_plan_views(out, result.plan, target=result.target,
                                     planned_patient_mm=result.planned_patient,
                                     fit=result.fit, scene=scene)
        out.adopt(views.values())  # written from the folder's path: list them too
        files.update(views)
        done = _join(background, times, "figures")
        if "figure: vessel" in done:
            files["figure_vessel"] = done["figure: vessel"]
        files["figure_errors"] = done["figure: errors"]
    if result.navigation is not None:
        files.update(write_navigation(out, result.navigation))
    # files of an earlier run that this run did not rewrite are removed by the folder
    result.files = files
    return files


def write_navigation(out: Any, study: Any) -> dict[str, Path]:
    """navigation.json, navigation.html and the torque-window PNG into the folder ``out``."""
    from navigation.report import navigation_outputs

    sc = study.scene
    content = navigation_outputs(study, f"Navigation: {sc.name}",
                                 f"target {sc.route.target_name}; {len(study.tips)} tips x "
                                 f"{len(study.sweeps[0].runs) if study.sweeps else 0} rolls")
    keys = {"navigation.json": "navigation_json", "navigation.html": "navigation_html",
            "navigation_torque_windows.png": "navigation_png"}
    return {keys[name]: write_atomic(out / name, data) for name, data in content.items()}


def frame_note(target: Any) -> str:
    """The tip frame in anatomical words, for the target-vs-plan figure."""
    from plancore.orientation import direction_words

    if target is None:
        return "the target file's frame: first point = base, shaft along +z"
    r = np.asarray(target.transform, dtype=float)[:3, :3]
    system = str(target.vessel.coordinate_system)
    return (f"tip frame: origin at the tip's base where the straight shaft ends; +z along the "
            f"shaft towards the tip points {direction_words(r[:, 2], system)}, +x "
            f"{direction_words(r[:, 0], system)}, +y {direction_words(r[:, 1], system)} "
            "(the letters at the edges say where each view looks)")


def _vessel_figure(result: PipelineResult, png: Path, scene: Any) -> Path:
    """``report_vessel_path.png``: the planned tip on the vessel, three patient views."""
    from anatomy.report import decimated
    from plancore.plan_plots import plot_vessel_placement

    t = result.target
    system = str(t.vessel.coordinate_system)
    others = [b.points for b in t.centerlines.branches] if hasattr(
        t.centerlines, "branches") else None
    wv, wf = decimated(t.vessel.vertices, t.vessel.faces, 20_000)
    return plot_vessel_placement(
        t.path.path.points, t.patient_points, result.planned_patient, png,
        network_lines=others, wall_triangles=wv[wf], narrowest_point=scene.narrowest_point,
        narrowest_label=f"narrowest: {scene.narrowest_clearance_mm:.2f} mm to the wall",
        coordinate_system=system, title=vessel_title(t))


def vessel_title(target: Any) -> str:
    """The vessel figure's title: the path with its side in words, and the axes."""
    from anatomy.paths import path_words

    return (f"{target.path.name} ({path_words(target.path.name)}): vessel path, target "
            f"window and planned tip (patient axes {target.vessel.coordinate_system})")


def _target_figure(result: PipelineResult, png: Path) -> Path:
    """``report_target_vs_plan.png``: target and plan in the tip frame, lettered."""
    from plancore.plan_plots import plot_target_vs_plan

    plan = result.plan
    rotation = system = None
    if result.target is not None:
        system = str(result.target.vessel.coordinate_system)
        rotation = np.asarray(result.target.transform, dtype=float)[:3, :3]
    to_target = plan.alignment.to_input_frame
    return plot_target_vs_plan(
        to_target(plan.target_points_mm), to_target(plan.predicted_points_mm),
        plan.errors.per_point, png,
        title=f"Target vs planned tip: RMS {plan.errors.rms:.3f} mm, "
              f"max {plan.errors.max:.3f} mm", frame_note=frame_note(result.target),
        frame_to_patient=rotation, coordinate_system=system)


def _error_figure(result: PipelineResult, png: Path) -> Path:
    """``report_segment_errors.png``: the per-point error along the wire."""
    from plancore import arc_length
    from plancore.plan_plots import plot_error_along_wire

    plan = result.plan
    return plot_error_along_wire(
        plan.errors.per_point, arc_length(plan.predicted_points_mm)[1:],
        plan.wire.tip_length_mm, png,
        title=f"Per-point error along the wire (shapeable length "
              f"{plan.wire.tip_length_mm:g} mm)")


def narrowest_text(result: PipelineResult) -> str:
    """`` at 16.06 mm along the tip (segment 1)``: where the fit check's least clearance
    lies, in mm of arc length from the tip's base."""
    where = result.narrowest
    if where is None:
        return ""
    return f" at {where['s_mm']:.2f} mm along the tip (segment {where['segment']})"


def segment_choice_lines(choice: dict[str, Any] | None) -> list[str]:
    """With ``--segments auto``: the counts tried, their RMS, and why one was chosen."""
    if not choice:
        return []
    from plancore.planner import AUTO_ATOL_MM, AUTO_RTOL

    rows = choice["candidates"]
    inside = [r for r in rows if r["feasible"]]
    pool = inside or rows
    best = min(r["rms_mm"] for r in pool)
    limit = best * (1 + AUTO_RTOL) + AUTO_ATOL_MM
    chosen = next(r for r in rows if r["chosen"])
    tried = ", ".join(f"{r['n']} (RMS {r['rms_mm']:.3f} mm"
                      + ("" if r["feasible"] else ", leaves the vessel") + ")" for r in rows)
    among = "of the plans inside the vessel" if inside else "(no plan stays inside)"
    return [f"segments auto: tried n = {tried}",
            f"segments chose n = {chosen['n']}: the smallest n whose RMS is within "
            f"{100 * AUTO_RTOL:g} % + {AUTO_ATOL_MM:g} mm of the best {among} "
            f"({best:.3f} mm, so at most {limit:.3f} mm)"]


def summary_text(result: PipelineResult) -> str:
    """The readable summary the CLI prints."""
    from plancore.orientation import shaft_turn_text

    plan, prog = result.plan, result.program
    lines = []
    if result.target is not None:
        lines += result.target.summary_lines()
    else:
        lines.append(f"target   {plan.target.get('path', 'points')}")
    e = plan.errors
    profile = f", profile {prog.profile.name!r}" if prog is not None else " (not compiled)"
    feeds = np.asarray(plan.feeds_mm)
    seg_text = (f"{feeds[0]:.4f} mm" if np.ptp(feeds) < 1e-9
                else f"{feeds.min():.3f}-{feeds.max():.3f} mm (sum {feeds.sum():.3f})")
    lines.append(f"plan     n = {plan.n} segments of {seg_text}, theta* = "
                 f"{plan.calibration.theta_per_pinch_deg:.3f} deg/pinch, "
                 f"M = {plan.limits.max_pinches}{profile}")
    lines += segment_choice_lines(plan.extras.get("segment_choice"))
    lines += ["", "  seg  roll [deg]  pinches  feed [mm]  error [mm]  roll quant. [deg]"]
    per_seg = e.per_point[::-1]  # errors run base to tip; joint p_k ends segment k
    for k in range(plan.n):
        lines.append(f"  {k + 1:3d}  {plan.rolls_deg[k]:10.3f}  {plan.counts[k]:7d}  "
                     f"{plan.feeds_mm[k]:9.4f}  {per_seg[k]:10.4f}  "
                     + (f"{round(math.degrees(prog.roll_error_rad[k]), 4) + 0.0:17.4f}"
                        if prog is not None else f"{'-':>17}"))
    lines += ["  (segment 1 = most distal, shaped first; error at the segment's distal joint)",
              "",
              f"error    RMS {e.rms:.4f} mm (objective {plan.solver.objective_rms_mm:.4f}), "
              f"mean {e.mean:.4f} mm, max {e.max:.4f} mm, "
              f"min {e.min:.4f} mm; relaxed optimum RMS {plan.relaxed_rms_mm:.4f} mm "
              "(lower bound)",
              f"shaft    after loading, {shaft_turn_text(plan.global_roll_deg)}; the "
              "operator's torque, not sent to the robot"]
    if plan.alignment.mode == "rigid":
        lines.append(f"rigid alignment: base offset {plan.alignment.base_offset_mm:.4f} mm "
                     "(transform in plan.json: alignment)")
    if result.fit is not None:
        f = result.fit
        verdict = "PENETRATES THE WALL" if f.penetrates else "inside the lumen"
        lum = plan.lumen or {}
        where = narrowest_text(result)
        lines.append(f"fit      min clearance to the wall along the whole wire "
                     f"{f.min_clearance_mm:.3f} mm{where} ({verdict}; required "
                     f"{lum.get('required_clearance_mm', 0.0):.3f} mm beyond the wire radius)")
        active = lum.get("active_constraints") or []
        if active:
            lines.append("lumen    active at " + ", ".join(
                f"segment {a['segment']} ({a['s_mm']:.1f} mm)" for a in active[:6])
                + (" ..." if len(active) > 6 else ""))
        hw = lum.get("hardware_active") or {}
        parts = [f"{label} on segments {hw[key]}" for key, label in (
            ("pinches_at_max", f"pinches at M = {plan.limits.max_pinches}"),
            ("feeds_at_min", f"feeds at {plan.limits.feed_min_mm:g} mm"),
            ("feeds_at_max", f"feeds at {plan.limits.feed_max_mm:g} mm")) if hw.get(key)]
        if parts:
            lines.append("limits   " + "; ".join(parts))
    free = plan.extras.get("unconstrained")
    if free is not None:
        lines.append(f"compare  without the lumen constraint: RMS {free['rms_mm']:.4f} mm, min "
                     f"clearance {free['min_clearance_mm']:.3f} mm")
    if plan.feeds_report is not None:
        fr = plan.feeds_report
        lines.append(f"feeds    {fr['mode']}, on the {fr['grid_step_mm']:.6g} mm stage grid "
                     f"(rounding loss {fr['grid_rounding_loss_rms_mm']:+.5f} mm RMS, relaxed)")
    if "executed" in plan.extras:
        lines += summary_lines(plan.extras["executed"])
    s = plan.solver
    lines.append(f"solver   IPOPT {s.status} ({s.iterations} iterations, {s.nlp_solves} "
                 f"solves), {s.candidates} count vectors polished"
                 + (f", exact mode over {s.exact_vectors} vectors" if s.exact else "")
                 + f", {1000 * s.wall_time_s:.1f} ms")
    for w in result.warnings:
        lines.append(f"warning  {w}")
    if result.stage_times:
        lines.append(f"time     {result.stage_times.line()}")
    if result.files:
        lines.append("wrote    " + ", ".join(str(p) for p in result.files.values()))
    return "\n".join(lines)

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
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from plancore import Calibration, HardwareLimits, Wire, seal
from plancore.fileio import write_atomic
from plancore.planner import PlanResult, plan_tip

# export format -> file name of the compiled sequence
SEQUENCE_FILES = {"csv": "sequence.csv", "lra": "sequence.lra.csv", "ybc": "sequence.ybc.csv",
                  "firmware": "sequence.firmware.txt", "json": "sequence.json"}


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
    files : dict name -> Path, filled by :func:`write_outputs`
    """

    plan: PlanResult
    document: dict[str, Any]
    target: Any
    fit: Any
    planned_base_frame: np.ndarray
    planned_patient: np.ndarray | None
    program: Any
    files: dict[str, Path] = field(default_factory=dict)


def to_target_frame(plan: PlanResult, points_plan_frame: np.ndarray) -> np.ndarray:
    """Plan-frame points (m, 3) mm back into the target's own frame (inverse alignment)."""
    a = plan.alignment
    return (np.asarray(points_plan_frame, dtype=float) - a.translation_mm) @ a.rotation


def _compile(document: dict[str, Any], profile: Any) -> Any:
    import robot

    return robot.compile_plan(robot.check_plan(document, profile), profile)


def _finish(plan: PlanResult, profile: Any, target: Any, fit: Any) -> PipelineResult:
    doc = plan.to_document()
    doc["profile"] = {"name": profile.name, "sha256": profile.sha256}
    planned = to_target_frame(plan, plan.predicted_points_mm)
    patient = None
    if target is not None:
        doc["anatomy"] = {"target": target.to_dict(), "fit_check": fit.to_dict(),
                          "planned_tip_patient_mm": _patient(target, planned).tolist()}
        patient = _patient(target, planned)
    doc = seal(doc)
    return PipelineResult(plan, doc, target, fit, planned, patient, _compile(doc, profile))


def _patient(target: Any, base_points: np.ndarray) -> np.ndarray:
    t = np.asarray(target.transform, dtype=float)
    return base_points @ t[:3, :3].T + t[:3, 3]


def plan_from_points(points_mm: np.ndarray, *, profile: Any, calibration: Calibration,
                     limits: HardwareLimits, wire: Wire | None = None,
                     segment_length_mm: float | None = None, align: str = "base",
                     exact: bool = False, provenance: dict[str, Any] | None = None
                     ) -> PipelineResult:
    """Plan a point target (base frame unless ``align='rigid'``) and compile it."""
    plan = plan_tip(points_mm, calibration=calibration, limits=limits, wire=wire,
                    segment_length_mm=segment_length_mm, align=align, exact=exact,
                    provenance=provenance)
    return _finish(plan, profile, None, None)


def plan_from_vessel(mesh_path: str | Path | None, path: str, *, profile: Any,
                     calibration: Calibration, limits: HardwareLimits, wire: Wire,
                     segment_length_mm: float | None = None, exact: bool = False,
                     landmarks: str | Path | None = None, units: str = "mm",
                     coords: str | None = None, window_end_mm: float | None = None,
                     centerlines: str | Path | None = None, backend: str = "voronoi",
                     progress: bool = True) -> PipelineResult:
    """Mesh (None = bundled phantom) -> named path -> tip target -> plan -> fit check."""
    import anatomy

    target = anatomy.target_from_vessel(
        mesh_path, path=path, landmarks=landmarks, units=units, coords=coords,
        window_end_mm=window_end_mm, tip_length_mm=wire.tip_length_mm, progress=progress,
        centerlines=centerlines, backend=backend)
    plan = plan_tip(target.base_frame_points, calibration=calibration, limits=limits,
                    wire=wire, segment_length_mm=segment_length_mm, exact=exact,
                    provenance={"source": "anatomy", "path": path,
                                "mesh": str(mesh_path) if mesh_path else "bundled phantom"})
    planned = to_target_frame(plan, plan.predicted_points_mm)
    fit = anatomy.fit_check(target, planned, wire.diameter_mm)
    return _finish(plan, profile, target, fit)


def _points_csv(points: np.ndarray) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["x_mm", "y_mm", "z_mm"])
    for p in np.asarray(points, dtype=float):
        w.writerow([f"{v:.6f}" for v in p])
    return buf.getvalue()


def write_outputs(result: PipelineResult, out_dir: str | Path, *, fmt: str = "csv",
                  figures: bool = True) -> dict[str, Path]:
    """Write plan.json, the sequence, target/centerline files and the report figures.

    Every file is written atomically; returns name -> path (also kept in ``result``).
    """
    import robot
    from plancore import dumps_plan

    out = Path(out_dir)
    files: dict[str, Path] = {}
    files["plan"] = write_atomic(out / "plan.json", dumps_plan(result.document))
    files["sequence"] = write_atomic(out / SEQUENCE_FILES[fmt],
                                     robot.export_program(result.program, fmt))
    plan = result.plan
    files["target"] = write_atomic(out / "target.csv", _points_csv(
        to_target_frame(plan, plan.target_points_mm)))
    if result.target is not None:
        import anatomy

        files["centerlines"] = anatomy.write_centerlines_csv(
            out / "centerlines.csv", result.target.centerlines)
        if anatomy.vtk_available():
            files["centerlines_vtp"] = anatomy.write_centerlines_vtp(
                out / "centerlines.vtp", result.target.centerlines)
    if figures:
        files.update(_figures(result, out))
    result.files = files
    return files


def _figures(result: PipelineResult, out: Path) -> dict[str, Path]:
    from plancore import arc_length
    from plancore.plan_plots import (
        plot_error_along_wire,
        plot_target_vs_plan,
        plot_vessel_placement,
    )

    plan = result.plan
    figs: dict[str, Path] = {}
    if result.target is not None:
        t = result.target
        others = [b.points for b in t.centerlines.branches] if hasattr(
            t.centerlines, "branches") else None
        figs["figure_vessel"] = plot_vessel_placement(
            t.path.path.points, t.patient_points, result.planned_patient,
            out / "report_vessel_path.png", network_lines=others,
            title=f"{t.path.name}: vessel path, target window and planned tip "
                  f"(patient axes, {t.vessel.coordinate_system})")
    figs["figure_target"] = plot_target_vs_plan(
        plan.target_points_mm, plan.predicted_points_mm, plan.errors.per_point,
        out / "report_target_vs_plan.png",
        title=f"Target vs planned tip (plan frame): RMS {plan.errors.rms:.3f} mm, "
              f"max {plan.errors.max:.3f} mm")
    s = arc_length(plan.predicted_points_mm)[1:]
    figs["figure_errors"] = plot_error_along_wire(
        plan.errors.per_point, s, plan.wire.tip_length_mm, out / "report_segment_errors.png",
        title=f"Per-point error along the wire (shapeable length {plan.wire.tip_length_mm:g} mm)")
    return figs


def summary_text(result: PipelineResult) -> str:
    """The readable summary the CLI prints."""
    plan, prog = result.plan, result.program
    lines = []
    if result.target is not None:
        lines += result.target.summary_lines()
    e = plan.errors
    lines.append(f"plan     n = {plan.n} segments of {plan.feeds_mm[0]:.3f} mm, theta* = "
                 f"{plan.calibration.theta_per_pinch_deg:.3f} deg/pinch, "
                 f"M = {plan.limits.max_pinches}")
    lines.append("")
    lines.append("  k  roll [deg]  pinches  feed [mm]  roll error [deg]")
    for k in range(plan.n):
        lines.append(f"{k + 1:3d}  {plan.rolls_deg[k]:10.3f}  {plan.counts[k]:7d}  "
                     f"{plan.feeds_mm[k]:9.3f}  {math.degrees(prog.roll_error_rad[k]):16.4f}")
    lines.append("")
    lines.append(f"error    RMS {e.rms:.3f} mm, mean {e.mean:.3f} mm, max {e.max:.3f} mm "
                 f"(min {e.min:.3f}); relaxed optimum RMS {plan.relaxed_rms_mm:.3f} mm")
    lines.append(f"shaft    turn the shaft by {plan.global_roll_deg:+.1f} deg after loading "
                 "(gauge roll: not sent to the robot)")
    if result.fit is not None:
        f = result.fit
        verdict = "PENETRATES the wall" if f.penetrates else "inside the lumen"
        lines.append(f"fit      min clearance {f.min_clearance_mm:.3f} mm at point "
                     f"{f.worst_point} ({verdict})")
    lines.append(f"solver   {plan.solver.status}, {plan.wall_time_s * 1e3:.0f} ms")
    return "\n".join(lines)

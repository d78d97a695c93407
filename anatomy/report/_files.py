"""Write the report and the 3D Slicer folder of one plan: :func:`write_plan_views`."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from plancore.robust import report_rows

from ..paths import path_words
from ._geometry import tube_surface
from ._html import write_report_html
from ._scene import PlanScene, scene_from_points, scene_from_target
from ._slicer import markups_document, write_markups, write_stl_model

# the 3D Slicer files go in their own folder so that it can be dragged in as a whole
SLICER_FOLDER = "slicer"
FILE_NAMES = ("report.html", f"{SLICER_FOLDER}/target_window.mrk.json",
              f"{SLICER_FOLDER}/planned_tip.mrk.json",
              f"{SLICER_FOLDER}/narrowest_point.mrk.json", f"{SLICER_FOLDER}/planned_wire.stl")


def feeds_text(feeds_mm: Any) -> str:
    """The segments' feeds for people: ``"10 x 2.000 mm"`` when equal, else every feed
    (distal first) and their sum."""
    f = np.asarray(feeds_mm, dtype=float)
    if np.ptp(f) < 5e-4:
        return f"{f.size} x {f[0]:.3f} mm = {f.sum():.3f} mm"
    return (f"{f.size} segments, distal first: " + " ".join(f"{x:.3f}" for x in f)
            + f" mm (sum {f.sum():.3f} mm)")


def _summary(plan: Any, scene: PlanScene, fit: Any, target: Any) -> list[tuple[str, str]]:
    from plancore.orientation import shaft_turn_text

    e = plan.errors
    rows = []
    if target is not None:
        rows.append(("path", f"{target.path.name}: {target.path_words}"))
    rows += [("segments (feeds)", feeds_text(plan.feeds_mm)),
            ("bend per pinch", f"{plan.calibration.theta_per_pinch_deg:.3f} deg"),
            ("pinches (distal first)", " ".join(str(int(c)) for c in plan.counts)),
            ("rolls (distal first)",
             " ".join(f"{round(r) + 0:d}" for r in plan.rolls_deg) + " deg"),
            ("fit to target: RMS", f"{e.rms:.3f} mm"),
            ("fit to target: max", f"{e.max:.3f} mm"),
            ("wire diameter", f"{scene.wire_diameter_mm:g} mm")]
    if scene.narrowest_clearance_mm is not None:
        c = scene.narrowest_clearance_mm
        flag = "!" if c < 0 else ""
        rows.append(("narrowest clearance", f"{flag}{c:.3f} mm at {scene.narrowest_arc_mm:.1f} "
                                           "mm from the tip's base"
                     + (" (touches the wall)" if c < 0 else "")))
    if fit is not None:
        rows.append(("wall penetration", "!yes" if fit.penetrates else "no"))
    rows += report_rows(plan.extras.get("executed"))  # what the wire will do (open loop)
    rows.append(("after loading", shaft_turn_text(plan.global_roll_deg)))
    return rows


def write_plan_views(out_dir: str | Path, plan: Any, *, target: Any = None,
                     planned_patient_mm: np.ndarray | None = None, fit: Any = None,
                     scene: PlanScene | None = None) -> dict[str, Path]:
    """``report.html`` and, for an anatomy target, the ``slicer/`` folder.

    Parameters
    ----------
    out_dir : output folder
    plan : plancore PlanResult
    target : anatomy.AnatomyTarget or None (a point target: the report only, base frame)
    planned_patient_mm : (n+1, 3) float, mm, the planned tip in the vessel's axes
    fit : anatomy.FitCheck or None
    scene : the target's PlanScene if the caller has it already (else built here)

    Returns
    -------
    dict name -> Path: ``report_html``, and ``slicer_target``, ``slicer_planned``,
    ``slicer_narrowest``, ``slicer_wire`` for an anatomy target
    """
    out = Path(out_dir)
    d = plan.wire.diameter_mm
    if target is not None:
        if scene is None:
            scene = scene_from_target(target, planned_patient_mm, d)
        title = f"{target.path.name} ({path_words(target.path.name)}): planned tip"
        subtitle = (f"{Path(str(target.vessel.source)).name}, patient coordinates "
                    f"{scene.coordinate_system} (mm), as the input was loaded")
    else:
        to_input = plan.alignment.to_input_frame
        scene = scene_from_points(to_input(plan.target_points_mm),
                                  to_input(plan.predicted_points_mm), d)
        title = "Planned tip vs point target"
        subtitle = "target file's frame (mm): base first, shaft along +z"
    note = ("Drag to rotate, scroll to zoom, click a legend entry to hide it. The wire is drawn "
            "at its real diameter and coloured by its clearance to the vessel wall (red: "
            "touching). Segment 1 is the most distal. The letters R/L (patient's right / "
            "left), A/P (anterior / posterior) and S/I (superior / inferior) at the small axes "
            "beside the tip turn with the view.")
    summary = _summary(plan, scene, fit, target)
    files = {"report_html": write_report_html(out / "report.html", scene, title=title,
                                              subtitle=subtitle, summary=summary, note=note)}
    if target is None:
        return files
    sys_ = scene.coordinate_system
    slicer = out / SLICER_FOLDER
    files["slicer_target"] = write_markups(slicer / "target_window.mrk.json", markups_document(
        "Curve", "target window", scene.window_points, sys_, color=(1.0, 0.56, 0.17),
        description=f"tip target on {target.path.name}"))
    files["slicer_planned"] = write_markups(slicer / "planned_tip.mrk.json", markups_document(
        "Curve", "planned tip", scene.planned_points, sys_, color=(0.84, 0.15, 0.16),
        labels=["base"] + [f"p{k}" for k in range(len(scene.planned_points) - 1, 0, -1)],
        description="planned wire joints, base (shaft side) first"))
    q = scene.narrowest_point
    files["slicer_narrowest"] = write_markups(
        slicer / "narrowest_point.mrk.json", markups_document(
            "Fiducial", "narrowest", q.reshape(1, 3), sys_, color=(0.84, 0.1, 0.11),
            labels=[f"narrowest {scene.narrowest_clearance_mm:.2f} mm"]))
    v, f = tube_surface(scene.wire_points, 0.5 * d)
    files["slicer_wire"] = write_stl_model(slicer / "planned_wire.stl", v, f, sys_,
                                           name="planned wire")
    return files

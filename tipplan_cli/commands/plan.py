"""``plan-tip plan`` (the default command): plan a tip from a vessel path or a point target.

Without a target option it plans ``--path`` (default ``ica_pcom``) on the bundled
Circle of Willis phantom. Calibration and hardware limits come from the robot profile,
so that plans and robot agree on one grid; ``--theta-deg``, ``--max-pinches`` and
``--roll-step-deg`` override them for what-if plans (the robot refuses those unless
forced). The work is done by :mod:`tipplan_cli.pipeline`.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

from plancore import Calibration, InvalidValueError, Wire
from plancore.fileio import write_atomic
from plancore.planner import ALIGN_MODES, EFFORT_MODES, load_target_csv, resolve_segments
from plancore.robust import DEFAULT_SAMPLES, ExecutedOptions
from plancore.robust._executed import MAX_SAMPLES

from .. import pipeline
from ._common import add_navigation_arguments, load_robot_setup, seed_int

NAME = "plan"
HELP = "plan a tip: vessel mesh + named path (default: the phantom), or a point target"
EXAMPLES = """\
  plan-tip                                       # ica_pcom on the bundled phantom
  plan-tip --path ica-r_mca-r --out plans/right-mca
  plan-tip --vessel cow.stl --path ica_pcom --format lra
  plan-tip --vessel seg.stl --units m --landmarks seg.mrk.json --path ica_pcom
  plan-tip --vessel seg.nii.gz --label 1 --landmarks seg.mrk.json --path ica_pcom
  plan-tip --target tip.csv --max-pinches 3 --json > plan.json
  plan-tip --target measured.csv --align rigid
  plan-tip --path ica_pcom --send socket://127.0.0.1:5555"""

DEFAULT_PATH = "ica_pcom"
# planned and written, but the tip would penetrate the vessel wall
EXIT_PENETRATES = 3


def add_arguments(p: argparse.ArgumentParser) -> None:
    src = p.add_argument_group("target (default: --path on the bundled phantom)")
    one = src.add_mutually_exclusive_group()
    one.add_argument("--vessel", type=Path, metavar="MESH",
                     help="vessel surface (STL, OBJ, PLY, OFF; VTP/VTK with vtk) or label map "
                          "(NIfTI .nii/.nii.gz, NRRD .nrrd/.seg.nrrd)")
    one.add_argument("--target", type=Path, metavar="CSV",
                     help="target centerline: CSV x,y,z in mm, base (proximal) first, header "
                          "optional")
    src.add_argument("--path", default=None, metavar="FROM_TO",
                     help=f"named path, landmark or port names (default {DEFAULT_PATH}; "
                          "e.g. ica_mca, port0_port3)")
    an = p.add_argument_group("anatomy")
    an.add_argument("--landmarks", type=Path, metavar="FILE",
                    help="landmarks (.mrk.json or {name: [x, y, z]}); default: MESH.mrk.json "
                         "or MESH.landmarks.json beside the mesh")
    an.add_argument("--label", type=int, metavar="N",
                    help="label value of the vessel in a label map (default: its only label)")
    an.add_argument("--units", choices=("mm", "cm", "m"), default=None,
                    help="units of the mesh file (default mm)")
    an.add_argument("--coords", choices=("ras", "lps"),
                    help="axes of the mesh (default: what the file says, else LPS as 3D "
                         "Slicer writes)")
    an.add_argument("--window-end", type=float, metavar="MM",
                    help="distal end of the tip window, mm along the path (negative: from "
                         "its end); default 5 mm into the target branch past the last "
                         "bifurcation")
    an.add_argument("--tip-length", type=float, default=None, metavar="MM",
                    help="shapeable tip length, mm (default: the profile's wire, 20); with "
                         "--segments and --segment-length, two give the third")
    an.add_argument("--centerlines", type=Path, metavar="FILE",
                    help="use these centerlines (VMTK/Slicer VTP, or CSV x,y,z,radius) "
                         "instead of computing them")
    an.add_argument("--backend", choices=("voronoi", "vmtk"), default=None,
                    help="centerline extraction (default voronoi, built in)")
    pl = p.add_argument_group("planner")
    pl.add_argument("--profile", type=Path, metavar="TOML",
                    help="robot profile (default: the shipped one): calibration and limits")
    pl.add_argument("--theta-deg", type=float, metavar="DEG",
                    help="bend per pinch, degrees (default: the profile's calibration)")
    pl.add_argument("--max-pinches", type=int, metavar="M",
                    help="largest bend count per segment (default: the profile's)")
    pl.add_argument("--roll-step-deg", type=float, metavar="DEG",
                    help="nozzle roll resolution, degrees, 0 = continuous (default: the "
                         "profile's)")
    pl.add_argument("--segment-length", type=float, default=None, metavar="MM",
                    help="nominal segment length l, mm (default 2.0 when --segments is not "
                         "given)")
    pl.add_argument("--segments", default=None, metavar="N|auto",
                    help="number of segments n (default: tip length / segment length); "
                         "auto: the planner tries several and keeps the smallest n within "
                         "5 %% + 0.01 mm of the best RMS")
    pl.add_argument("--uniform-feeds", action="store_true",
                    help="every segment fed by the same length (default: the feeds are "
                         "optimised with the bends, within the profile's feed range)")
    pl.add_argument("--clearance-margin", type=float, default=None, metavar="MM",
                    help="clearance the tip keeps from the vessel wall beyond the wire "
                         "radius, mm (default: the profile's, 0.05)")
    pl.add_argument("--no-lumen", action="store_true",
                    help="plan without the vessel wall as a constraint (only checked after)")
    pl.add_argument("--align", choices=ALIGN_MODES, default="base",
                    help="base: the target is in the base frame (first point = base, shaft "
                         "along +z); rigid: also fit the target's pose (measured shapes)")
    pl.add_argument("--joints", action="store_true",
                    help="the target's rows are the joints themselves (measured joint "
                         "positions), not resampled by arc length")
    pl.add_argument("--exact", action="store_true",
                    help="also enumerate every count vector (n <= 6 only) and keep the better")
    pl.add_argument("--effort", choices=EFFORT_MODES, default="default",
                    help="count search: default (fast), thorough (wider search, up to "
                         "about 2 s per plan), legacy (the first planner's rounding)")
    pl.add_argument("--objective", choices=("rms", "navigate"), default="rms",
                    help="rms: the tip closest to the target window (default); navigate: "
                         "the tip that enters the target branch over the widest range of "
                         "shaft rolls in simulation (candidates: the RMS plan, the helix "
                         "family, the paper shapes; see 'plan-tip navigate')")
    pl.add_argument("--seed", type=seed_int, default=0,
                    help="seed of the random starts and of the simulated wires, an integer "
                         ">= 0 (default 0)")
    pl.add_argument("--samples", type=int, default=DEFAULT_SAMPLES, metavar="N",
                    help="simulated wires of the executed result (open loop under the "
                         f"profile's execution noise; default {DEFAULT_SAMPLES})")
    choice = pl.add_mutually_exclusive_group()
    choice.add_argument("--nominal", action="store_true",
                        help="keep the planner's best fit (the default for a --target point "
                             "file, which has no wall)")
    choice.add_argument("--robust", action="store_true",
                        help="of the candidate plans the one the simulated wires execute "
                             "best (the default against a vessel: fewer wires touching the "
                             "wall; for a --target file: the lower expected RMS)")
    pl.add_argument("--force", action="store_true",
                    help="compile (and send) a plan whose calibration or limits differ from "
                         "the profile's")
    out = p.add_argument_group("output")
    out.add_argument("--out", type=Path, default=Path("plan-tip-out"), metavar="DIR",
                     help="output folder (default ./plan-tip-out/)")
    out.add_argument("--format", choices=tuple(pipeline.SEQUENCE_FILES), default="csv",
                     help="format of the compiled sequence file (default csv)")
    out.add_argument("--no-report", action="store_true",
                     help="skip the report: the three PNG figures, report.html and the "
                          "slicer/ folder (plan.json, the sequence, target.csv and the "
                          "centerline files are still written)")
    out.add_argument("--timings", type=Path, metavar="JSON",
                     help="also write the wall and CPU seconds of every stage to this file "
                          "(benchmarks/bench_main_job.py reads it)")
    out.add_argument("--json", action="store_true",
                     help="print the plan document on stdout instead of the summary")
    out.add_argument("--send", metavar="URL",
                     help="after planning, send to the robot at URL (as 'plan-tip send')")
    out.add_argument("--yes", action="store_true",
                     help="with --send: do not ask before the first bend (scripts)")
    add_navigation_arguments(p)



def _robust_choice(args: argparse.Namespace) -> bool:
    """Robust planning by default against a vessel, where the executed wire can touch the
    wall; a point target has no wall, and trading the model fit for a lower expected RMS
    there rests on the noise model alone (its roll scatter is the least certain term,
    ``plancore.execution.TABLE_I_NOISE``): the planner's best fit unless ``--robust``."""
    if args.nominal:
        return False
    return bool(args.robust) or args.target is None

def _setup(args: argparse.Namespace) -> tuple:
    """Profile, calibration and limits, with the command line's what-if overrides."""
    profile, calibration, limits = load_robot_setup(args.profile)
    overridden = False
    if args.theta_deg is not None:
        calibration = Calibration.from_degrees(args.theta_deg, method="manual")
        overridden = True
    if args.roll_step_deg is not None:
        step = args.roll_step_deg
        if not (math.isfinite(step) and 0 <= step <= 180):
            raise InvalidValueError(f"--roll-step-deg {step!r} is invalid; allowed: 0 "
                                    "(continuous) to 180 degrees")
        limits = replace(limits, roll_step_rad=math.radians(step))
        overridden = True
    if args.max_pinches is not None:
        limits = replace(limits, max_pinches=args.max_pinches)
        overridden = True
    return profile, calibration, limits, overridden


def _segments_arg(value: str | None) -> int | str | None:
    if value is None or value == "auto":
        return value
    try:
        return int(value)
    except ValueError:
        raise InvalidValueError(f"--segments {value!r} is invalid; allowed: a whole number "
                                ">= 1, or auto") from None


def _vessel_only(args: argparse.Namespace) -> None:
    """Refuse, with a --target file, the options that only mean something on a vessel."""
    given = [name for name, value in (
        ("--path", args.path), ("--units", args.units), ("--landmarks", args.landmarks),
        ("--label", args.label), ("--coords", args.coords), ("--window-end", args.window_end),
        ("--tip-length", args.tip_length), ("--centerlines", args.centerlines),
        ("--backend", args.backend), ("--clearance-margin", args.clearance_margin),
        ("--no-lumen", args.no_lumen or None), ("--segments auto",
                                                 "auto" if args.segments == "auto" else None),
    ) if value is not None]
    if given:
        one = len(given) == 1
        raise InvalidValueError(
            f"{', '.join(given)} {'is' if one else 'are'} for --vessel paths (the anatomy); a "
            "--target file is planned as it is, in mm, base first, up to the profile's tip "
            f"length: leave {'it' if one else 'them'} out (--segments N or --segment-length "
            "set its segments)")


def result_from_args(args: argparse.Namespace, base_points_mm: np.ndarray | None = None
                     ) -> pipeline.PipelineResult:
    """Run the pipeline on the target the arguments name (the library does the work);
    ``base_points_mm`` plans that shape instead of the target window (--objective)."""
    if args.target is not None:
        _vessel_only(args)
    profile, calibration, limits, overridden = _setup(args)
    force = args.force or overridden
    layout = resolve_segments(tip_length_mm=args.tip_length,
                              segments=_segments_arg(args.segments),
                              segment_length_mm=args.segment_length,
                              default_tip_mm=profile.tip_length_mm, limits=limits)
    if args.clearance_margin is not None and not (math.isfinite(args.clearance_margin)
                                                  and args.clearance_margin >= 0):
        raise InvalidValueError(f"--clearance-margin {args.clearance_margin!r} is invalid; "
                                "allowed: a number >= 0 (mm)")
    n = layout.n_segments if not layout.auto else layout.candidates[-1]
    wire = Wire(tip_length_mm=layout.tip_length_mm, diameter_mm=profile.wire_diameter_mm,
                segment_length_mm=layout.tip_length_mm / n, n_segments=n,
                name=str(profile.wire_setting("name")))
    if not 1 <= args.samples <= MAX_SAMPLES:
        raise InvalidValueError(f"--samples {args.samples} is invalid; allowed: a whole "
                                f"number of simulated wires from 1 to {MAX_SAMPLES} "
                                f"(default {DEFAULT_SAMPLES})")
    options = {"segment_length_mm": layout.segment_length_mm, "exact": args.exact,
               "rng": np.random.default_rng(args.seed), "effort": args.effort,
               "executed": ExecutedOptions(samples=args.samples, seed=args.seed,
                                           robust=_robust_choice(args))}
    if args.path is not None and not args.path.strip():
        raise InvalidValueError("--path is empty; give a path name such as ica_pcom or "
                                "port0_port3 ('plan-tip ports --vessel MESH' lists the ports), "
                                "or leave --path out for the default ica_pcom")
    free_feeds = not args.uniform_feeds
    if args.target is not None:
        points = load_target_csv(args.target)
        digest = hashlib.sha256(args.target.read_bytes()).hexdigest()
        provenance = {"source": "csv", "path": str(args.target), "file_sha256": digest,
                      "seed": args.seed}
        return pipeline.plan_from_points(
            points, profile=profile, calibration=calibration, limits=limits, force=force,
            wire=wire, align=args.align, joints=args.joints, provenance=provenance,
            free_feeds=free_feeds and args.align == "base" and not args.joints, **options)
    if args.align != "base" or args.joints:
        raise InvalidValueError("--align rigid and --joints are for --target point files; "
                                "anatomy targets come with their own base frame")
    anatomy_options = {"landmarks": args.landmarks, "units": args.units or "mm",
                       "coords": args.coords, "window_end_mm": args.window_end,
                       "centerlines": args.centerlines, "backend": args.backend or "voronoi",
                       "label": args.label}
    if layout.auto:
        options.pop("segment_length_mm")
    return pipeline.plan_from_vessel(
        args.vessel, args.path or DEFAULT_PATH, profile=profile, calibration=calibration,
        limits=limits, wire=wire, force=force, anatomy_options=anatomy_options,
        progress=sys.stderr.isatty(), provenance={"seed": args.seed}, parallel=True,
        free_feeds=free_feeds, lumen=not args.no_lumen, margin_mm=args.clearance_margin,
        auto_segments=layout.candidates if layout.auto else None,
        base_points_mm=base_points_mm, **options)


def _send(args: argparse.Namespace, plan_path: Path) -> int:
    from . import send

    send_args = argparse.Namespace(plan=plan_path, port=args.send, baud=send.DEFAULT_BAUD,
                                   profile=args.profile, force=args.force or False,
                                   dry_run=False, yes=args.yes, restart=False, estop=False)
    return send.run(send_args)


def run(args: argparse.Namespace) -> int:
    if args.send and args.json:
        raise InvalidValueError("--send asks before bending; it does not go with --json")
    # a bad --out, or a file there the run would replace (its own input, a user's file),
    # is refused before any work
    navigate = getattr(args, "navigate", False)
    if navigate:
        from .navigate import check_navigation_args

        check_navigation_args(args)
    names = pipeline.planned_outputs(anatomy=args.target is None, fmt=args.format,
                                     figures=not args.no_report, navigation=navigate)
    pipeline.check_output_folder(args.out, names, inputs={
        "--target": args.target, "--vessel": args.vessel, "--landmarks": args.landmarks,
        "--centerlines": args.centerlines, "--profile": args.profile})
    result = result_from_args(args)
    if getattr(args, "objective", "rms") == "navigate":
        from .navigate import objective_navigate

        result = objective_navigate(args, result, lambda pts: result_from_args(args, pts))
    if navigate:
        from .navigate import study_from_args

        plan = result.plan
        result.navigation = study_from_args(args, result, result.target,
                                            plan.predicted_points_mm, plan.global_roll_rad,
                                            plan.errors.rms)
    files = pipeline.write_outputs(result, args.out, fmt=args.format,
                                   figures=not args.no_report, parallel=True)
    if args.json:
        sys.stdout.write(files["plan"].read_text(encoding="utf-8"))
    else:
        print(pipeline.summary_text(result))
        nav_plan = result.document.get("navigation")
        if nav_plan is not None:
            print(f"objective navigate: {nav_plan['plan_is']} chosen from "
                  f"{len(nav_plan['candidates'])} candidates (torque window "
                  f"{100 * nav_plan['chosen']['success_rate']:.0f}% vs "
                  f"{100 * nav_plan['rms_optimal']['success_rate']:.0f}% for the RMS-optimal "
                  f"plan; {nav_plan['wall_s']:.0f} s)")
            print(f"navigate {nav_plan['instructions']}")
        if result.navigation is not None:
            from .navigate import table_text

            print()
            print(table_text(result.navigation))
    if args.timings is not None:
        write_atomic(args.timings, json.dumps({"stages": result.stage_times,
                                               "total": result.stage_times.total()},
                                              indent=2) + "\n")
    if args.json:  # the summary, which carries the warnings, was not printed
        for note in result.warnings:
            print(f"plan-tip plan: warning: {note}", file=sys.stderr)
    penetrates = result.fit is not None and result.fit.penetrates
    unsafe = penetrates or not result.plan.feasible
    if penetrates:
        print(f"plan-tip plan: warning: the planned tip penetrates the vessel wall (clearance "
              f"{result.fit.min_clearance_mm:.3f} mm{pipeline.narrowest_text(result)})"
              + (f"; see {files['figure_vessel']}" if "figure_vessel" in files else ""),
              file=sys.stderr)
    if args.send:
        if result.program is None:
            raise InvalidValueError("--send: the plan was not compiled for this profile "
                                    "(see the warning); nothing was sent")
        if unsafe and not args.force:
            # exit 3 as documented for a penetrating plan: written, not sent
            print("plan-tip plan: error: --send refused: the planned tip does not stay "
                  "inside the vessel; nothing was sent (--force sends it anyway)",
                  file=sys.stderr)
            return EXIT_PENETRATES
        return _send(args, files["plan"])
    return EXIT_PENETRATES if unsafe else 0

"""``plan-tip navigate``: push and turn the shaped wire through the vessel, in simulation.

Plans the tip as ``plan-tip`` does (or takes ``--plan plan.json``), then sweeps it, the
paper's helix, a straight wire and the best size of each standard tip over the proximal
rolls from the insertion point, and prints the torque windows. The work is done by
:func:`navigation.study_for_target`; files go through the main job's output folder.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from plancore import InvalidValueError

from .. import pipeline
from . import plan as plan_cmd

NAME = "navigate"
HELP = "simulate pushing and turning the shaped wire through the vessel (torque windows)"
EXAMPLES = """\
  plan-tip navigate                              # ica_pcom on the phantom, from the petrous ICA
  plan-tip navigate --path ica-r_pcom-r --from catheter
  plan-tip navigate --plan plan-tip-out/plan.json --tips planned,helix,J
  plan-tip --navigate                            # the main job, with the navigation study"""

def add_arguments(p: argparse.ArgumentParser) -> None:
    plan_cmd.add_arguments(p)  # the main job's options, the navigation group included
    p.add_argument("--plan", type=Path, default=None, metavar="PLAN_JSON",
                   help="navigate the tip of this plan (made for the same --vessel/--path) "
                        "instead of planning one")


def check_navigation_args(args: argparse.Namespace) -> tuple[tuple[str, ...], int]:
    from navigation import TIP_CHOICES
    from navigation._sweep import default_jobs

    if not 1 <= args.rolls <= 72:
        raise InvalidValueError(f"--rolls {args.rolls} is out of range; allowed 1 to 72")
    cpus = default_jobs()
    jobs = cpus if args.jobs is None else args.jobs
    if not 1 <= jobs <= 4 * cpus:
        raise InvalidValueError(f"--jobs {jobs} is out of range; allowed 1 to {4 * cpus} "
                                f"on this machine ({cpus} CPUs)")
    tips = TIP_CHOICES if args.tips is None else tuple(
        t.strip() for t in args.tips.split(",") if t.strip())
    if not tips:
        raise InvalidValueError("--tips is empty; give e.g. planned,helix,J")
    if getattr(args, "target", None) is not None:
        raise InvalidValueError("navigation needs a vessel: use --vessel and --path (a "
                                "--target point file has no vessel to push through)")
    return tips, jobs


def study_from_args(args: argparse.Namespace, result: pipeline.PipelineResult | None,
                    target, planned_points: np.ndarray | None, nominal_roll_rad: float,
                    rms_mm: float, wire=None):
    """Run the navigation study the arguments ask for (library call)."""
    import navigation
    import robot

    tips, jobs = check_navigation_args(args)
    profile = robot.load_profile(args.profile)
    if result is not None:
        wire = result.plan.wire
    calibration = profile.calibration()
    limits = profile.hardware_limits()
    if wire is None:
        from plancore import Wire

        wire = Wire(tip_length_mm=profile.tip_length_mm, diameter_mm=profile.wire_diameter_mm,
                    segment_length_mm=2.0, n_segments=int(round(profile.tip_length_mm / 2.0)))
    planned = (navigation.planned_tip(planned_points, nominal_roll_rad, rms_mm)
               if planned_points is not None else None)
    return navigation.study_for_target(
        target, planned, wire=wire, calibration=calibration, limits=limits,
        mechanics=profile.wire_mechanics(), start=args.start, n_rolls=args.rolls,
        jobs=jobs, mode=args.mode, tips=tips, field_source=args.field,
        progress=sys.stderr.isatty())


def table_text(study) -> str:
    """The table ``navigate`` prints."""
    sc = study.scene
    width = max(len(study.sweeps[0].runs) if study.sweeps else 0, 8)
    lines = [f"navigation  {sc.name}: insertion {sc.insertion.get('from')} "
             f"({sc.insertion.get('arc_mm', 0):.1f} mm along the path), target "
             f"{sc.route.target_name} (success = 5 mm past its origin, "
             f"{sc.route.success_s:.1f} mm of route); field {sc.field.source} "
             f"{sc.field.stats.get('cpu_s', 0):.1f} s CPU",
             f"wire        {study.mechanics.name}: EI shaft {study.mechanics.ei_shaft_n_mm2:g}, "
             f"tip {study.mechanics.ei_tip_n_mm2:g} N mm^2, friction "
             f"{study.mechanics.friction:g}, tip force limit "
             f"{study.mechanics.tip_force_limit_n:g} N",
             "",
             f"  {'tip':<22} {'window':>7}  {'per roll':<{width}}"
             f"  {'arcs [deg]':<22} {'peak N':>7} {'tip N':>6} {'CPU s':>6}"]
    for row in study.table_rows():
        arcs = ", ".join(f"{a:.0f}-{b:.0f}" for a, b in row["arcs_deg"]) or "none"
        lines.append(f"  {row['tip']:<22} {row['window_pct']:6.0f}%  "
                     f"{row['per_roll']:<{width}}  {arcs:<22} "
                     f"{row['peak_contact_n']:7.3f} {row['peak_tip_n']:6.3f} "
                     f"{row['cpu_s']:6.1f}")
    route = sc.route
    beyond = route.path.radii[route.path.s > route.origin_s]
    if len(beyond) and 2 * float(beyond.min()) <= study.mechanics.diameter_mm + 0.1:
        lines.append(f"  warning: the {route.target_name} narrows to {2 * float(beyond.min()):.2f} "
                     f"mm, hardly more than the wire ({study.mechanics.diameter_mm:.2f} mm): "
                     "no tip can advance far into it")
    lines += ["  (+ success, w wrong branch, s stalled, b buckled, f tip force over the limit, "
              "l left the vessel, n not reached; rolls clockwise seen from the operator, "
              "0 = the plan's orientation)",
              f"time        {study.wall_s:.1f} s wall, {study.cpu_s:.1f} s CPU"]
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    check_navigation_args(args)
    if args.plan is not None:
        return _run_with_plan(args)
    args.navigate = True
    return plan_cmd.run(args)


def _run_with_plan(args: argparse.Namespace) -> int:
    import anatomy
    import robot
    from plancore import predict_shape
    from plancore.planner import PlanResult

    plan = PlanResult.from_document(robot.read_plan(args.plan))
    out = args.out if args.out != Path("plan-tip-out") else args.plan.parent / "navigation"
    names = list(pipeline.NAVIGATION_FILES)
    pipeline.check_output_folder(out, names, inputs={"--plan": args.plan,
                                                     "--vessel": args.vessel})
    target = anatomy.target_from_vessel(
        args.vessel, path=args.path or plan_cmd.DEFAULT_PATH, landmarks=args.landmarks,
        units=args.units or "mm", coords=args.coords, window_end_mm=args.window_end,
        progress=sys.stderr.isatty(), centerlines=args.centerlines, label=args.label)
    # the tip the commands make (the plan's own calibration), not the stored points
    points = predict_shape(plan.commands, plan.calibration)
    study = study_from_args(args, None, target, points, plan.global_roll_rad,
                            plan.errors.rms, wire=plan.wire)
    from ..outfolder import OutputFolder

    folder = OutputFolder(out, inputs={"--plan": args.plan})
    folder.check(names)
    with folder as o:
        files = pipeline.write_navigation(o, study)
    print(table_text(study))
    print("wrote    " + ", ".join(str(p) for p in files.values()))
    return 0


def objective_navigate(args: argparse.Namespace, result: pipeline.PipelineResult,
                       replan) -> pipeline.PipelineResult:
    """``--objective navigate``: choose the tip by simulated navigation (library calls);
    ``replan(points)`` plans a given base-frame shape with the run's settings."""
    import robot
    from navigation._objective import choose_for_target

    _tips, jobs = check_navigation_args(args)
    if result.target is None:
        raise InvalidValueError("--objective navigate needs a vessel (--vessel/--path), not a "
                                "--target point file")
    profile = robot.load_profile(args.profile)
    choice = choose_for_target(result.target, result.plan, profile.wire_mechanics(),
                               start=args.start, field_source=args.field, rolls=args.rolls,
                               seed=args.seed, jobs=jobs)
    chosen = choice.chosen.candidate
    if chosen is not choice.rms_optimal.candidate and choice.advice.get("feasible"):
        g = chosen.nominal_roll_rad
        c, s = np.cos(g), np.sin(g)
        result = replan(chosen.points @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]]).T)
    section = choice.to_dict()
    section["plan_is"] = chosen.name
    return pipeline.with_navigation(result, profile, args.force, section)

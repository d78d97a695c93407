"""``plan-tip cohort``: the anatomy-specific tip against the best standard tip, over a
virtual population (or a folder of real meshes), on dask.distributed.

The work is done by the :mod:`cohort` package; this module parses options, checks them
and prints where the results are.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from plancore import InvalidValueError, Wire

from ..outfolder import check_writable_dir
from ._common import load_robot_setup, seed_int, worker_count

SIDES = ("alternate", "both", "left", "right")

NAME = "cohort"
HELP = "cohort study: planned vs standard and hand-shaped tips (navigation, RMS) on Dask"
EXAMPLES = """\
  plan-tip cohort --patients 20 --seed 3 --navigate --out study   # the navigation study
  plan-tip cohort --patients 20 --seed 3 --navigate --out study   # again: resumes, reports
  plan-tip cohort --patients 200 --seed 1 --out study1        # shape (RMS) endpoint only
  plan-tip cohort --patients 200 --seed 3 --navigate --out s --scheduler tcp://10.0.0.5:8786
  plan-tip cohort --meshes my_meshes/ --units auto --navigate --out real"""

# a study is resumable, but one of more patients than this cannot be meant (at about a
# case a second on two workers, 100,000 patients x 3 paths is three and a half days)
MAX_PATIENTS = 100_000


def add_arguments(p: argparse.ArgumentParser) -> None:
    src = p.add_argument_group("patients (default: the virtual population)")
    src.add_argument("--patients", type=int, default=None, metavar="N",
                     help="number of virtual patients (drawn from the parametric phantom)")
    src.add_argument("--meshes", type=Path, metavar="DIR",
                     help="real meshes instead: every mesh in DIR with NAME.mrk.json or "
                          "NAME.landmarks.json beside it")
    src.add_argument("--units", choices=("mm", "cm", "m", "auto"), default=None,
                     help="units of the --meshes files (default mm; auto: metres when a "
                          "mesh spans less than 1 unit, else mm)")
    src.add_argument("--max-paths", type=int, default=None, metavar="N",
                     help="--meshes: at most N paths per mesh (default all)")
    src.add_argument("--paths", default=None, metavar="P1,P2",
                     help="named paths per patient (default for the population: ica_pcom,"
                          "ica_mca,ica_aca; for --meshes: ica to every other landmark)")
    src.add_argument("--seed", type=seed_int, default=1,
                     help="population and planner seed, an integer >= 0 (default 1)")
    run = p.add_argument_group("execution")
    run.add_argument("--out", type=Path, required=True, metavar="DIR",
                     help="study folder: results, journal, report; rerun to resume")
    run.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                     help="an existing Dask scheduler (default: a local cluster)")
    run.add_argument("--connect-timeout", type=float, default=None, metavar="S",
                     help="with --scheduler: seconds the scheduler may take to answer "
                          "(default 30)")
    run.add_argument("--workers", type=int, default=2,
                     help="worker processes of the local cluster (default 2, at most the "
                          "machine's CPUs)")
    run.add_argument("--retry-failed", action="store_true",
                     help="run the failed cases of an earlier invocation again")
    run.add_argument("--no-lumen", action="store_true",
                     help="plan without the planner's lumen constraint")
    run.add_argument("--lumen-margin", type=float, default=None, metavar="MM",
                     help="clearance the planned wire keeps from the wall beyond its radius, "
                          "mm (default: the profile's, as plan-tip)")
    run.add_argument("--profile", type=Path, metavar="TOML",
                     help="robot profile: calibration and limits (default: the shipped one)")
    run.add_argument("--tip-length", type=float, default=20.0, metavar="MM",
                     help="shapeable tip length, mm (default 20)")
    run.add_argument("--no-report", action="store_true", help="skip cohort_report.md")
    nav = p.add_argument_group("navigation endpoint (docs/cohort.md)")
    nav.add_argument("--navigate", action="store_true",
                     help="push every tip through the vessel from a guide catheter in the "
                          "distal ICA (torque windows, success, wall force); without it only "
                          "the shape (RMS, clearance) endpoint")
    nav.add_argument("--sides", choices=SIDES, default=None,
                     help="population: which side's paths (default: alternate, even "
                          "patients left and odd right, with --navigate; else left)")
    nav.add_argument("--nav-rolls", type=int, default=6, metavar="N",
                     help="proximal rolls per executed tip (default 6, 60 deg apart)")
    nav.add_argument("--nav-draws", type=int, default=1, metavar="N",
                     help="executed (or hand-bent) wires per tip and case (default 1)")
    nav.add_argument("--nav-screen-rolls", type=int, default=3, metavar="N",
                     help="rolls per candidate when choosing a standard family's size "
                          "(default 3)")
    nav.add_argument("--nav-candidates", type=int, default=2, metavar="N",
                     help="candidates per standard family pushed to choose its size "
                          "(default 2)")
    nav.add_argument("--nav-planned", action="store_true",
                     help="also the navigation-planned tip (plan-tip --objective navigate's "
                          "choice among the plan, its runners-up, the helix family and the "
                          "paper shapes); about doubles the cost per case")
    nav.add_argument("--real-meshes", default=None, metavar="DIR",
                     help="with --navigate: the real meshes added to a population study for "
                          "the report's real-anatomy section (default ../shared/data/meshes "
                          "beside the repository when present; 'none' to skip)")


def _paths(text: str | None) -> tuple[str, ...] | None:
    if text is None:
        return None
    from anatomy import parse_path_name

    paths = tuple(s.strip() for s in text.split(",") if s.strip())
    if not paths:
        raise InvalidValueError("--paths is empty; give names like ica_pcom,ica_mca")
    for s in paths:
        parse_path_name(s)
    twice = sorted({s for s in paths if paths.count(s) > 1})
    if twice:
        raise InvalidValueError(f"--paths names {', '.join(twice)} more than once; give each "
                                "path once")
    return paths


def _check_source(args: argparse.Namespace) -> None:
    if args.meshes is None and args.patients is None:
        raise InvalidValueError("give --patients N (virtual population) or --meshes DIR")
    if args.meshes is not None and args.patients is not None:
        raise InvalidValueError("--patients and --meshes exclude each other; pick one source")
    if args.patients is not None and not 1 <= args.patients <= MAX_PATIENTS:
        raise InvalidValueError(f"--patients {args.patients} is invalid; give 1 to "
                                f"{MAX_PATIENTS:,} (a study resumes: grow it in steps)")
    if args.patients is not None and args.units is not None:
        raise InvalidValueError("--units is for --meshes files; the virtual population is "
                                "in mm")


def _check_scheduler(args: argparse.Namespace) -> None:
    import cohort

    timeout = args.connect_timeout
    if timeout is not None and args.scheduler is None:
        raise InvalidValueError("--connect-timeout is for --scheduler; leave it out")
    if timeout is not None and not 0 < timeout <= 600:
        raise InvalidValueError(f"--connect-timeout {timeout} is invalid; give seconds in (0, 600]")
    args.connect_timeout = cohort.CONNECT_TIMEOUT_S if timeout is None else timeout
    if args.scheduler is not None:
        cohort.probe_scheduler(cohort.check_scheduler_address(args.scheduler),
                               args.connect_timeout)


def run(args: argparse.Namespace) -> int:
    import cohort

    _check_source(args)
    if args.scheduler is None:
        args.workers = worker_count(args.workers, "--workers", NAME)
    if args.max_paths is not None and (args.meshes is None or args.max_paths < 1):
        raise InvalidValueError(f"--max-paths {args.max_paths} is invalid; give 1 or more, "
                                "with --meshes")
    if args.lumen_margin is not None and not 0.0 <= args.lumen_margin < 5.0:
        raise InvalidValueError(f"--lumen-margin {args.lumen_margin} is invalid; give 0 to 5 mm")
    check_writable_dir(args.out, "--out")
    paths = _paths(args.paths)
    if args.meshes is None:
        from anatomy.population import check_path_names

        check_path_names(paths or cohort.DEFAULT_PATHS)
    profile, calibration, limits = load_robot_setup(args.profile)
    margin = profile.clearance_margin_mm if args.lumen_margin is None else args.lumen_margin
    noise = profile.execution_noise()
    design = _navigation_design(args, cohort, noise)
    settings = cohort.StudySettings(args.seed, calibration, limits,
                                    Wire(tip_length_mm=args.tip_length), profile.name,
                                    profile.sha256, not args.no_lumen, margin,
                                    execution_noise=noise,
                                    navigation=design,
                                    mechanics=profile.wire_mechanics() if design else None)
    sides = args.sides or ("alternate" if args.navigate else "left")
    real = None
    if args.meshes is not None:
        cases = cohort.mesh_cases(args.meshes, paths, args.units or "mm", args.max_paths)
        source = cohort.MESHES
    else:
        cases = cohort.population_cases(args.patients, paths or cohort.DEFAULT_PATHS, sides)
        source = cohort.POPULATION
        real = _real_meshes(args)
        if real is not None:
            cases += cohort.mesh_cases(real, None, "auto", cohort.REAL_MESH_MAX_PATHS)
    _check_scheduler(args)
    args.out.mkdir(parents=True, exist_ok=True)
    resumed = cohort.check_manifest(args.out, cohort.manifest(
        settings, source, paths or (cohort.DEFAULT_PATHS if source == cohort.POPULATION
                                    else None), args.meshes, sides, real))
    interrupted = False
    try:
        result = cohort.run_study(cases, settings, args.out, scheduler=args.scheduler,
                                  workers=args.workers, progress=sys.stderr.isatty(),
                                  retry_failed=args.retry_failed,
                                  connect_timeout_s=args.connect_timeout)
    except KeyboardInterrupt:
        interrupted = True
        result = None
    except OSError as exc:  # cannot reach the scheduler
        raise InvalidValueError(f"cannot run on the Dask cluster: {exc}; check --scheduler "
                                "and that its workers run") from None
    if interrupted:
        done = len(cohort.finished_case_ids(args.out))
        print(f"plan-tip cohort: interrupted; {done} of {len(cases)} cases are in "
              f"{args.out}; run the same command again to resume", file=sys.stderr)
        return 130
    run_info = result.to_dict()
    (args.out / "last_run.json").write_text(json.dumps(run_info, indent=2) + "\n",
                                            encoding="utf-8")
    print(f"cohort   {len(cases)} cases ({result.cases_before} already done"
          f"{', resumed' if resumed else ''}), {result.cases_run} run now, "
          f"{result.failed} failed")
    print(f"run      {result.wall_s:.1f} s on {result.workers} worker(s) ({result.scheduler}): "
          f"{result.cases_per_minute:.2f} cases/min")
    cost = cohort.cost_per_case(args.out)
    if cost:
        print(f"cost     {cost}")
    print(f"results  {args.out / 'results.parquet'}, {args.out / 'results.csv'}")
    if not args.no_report:
        files = cohort.write_report(args.out, result)
        if files:
            print(f"report   {files['report']}")
    return 0


def _navigation_design(args: argparse.Namespace, cohort, noise):
    """The navigation design (None without ``--navigate``); prints the execution noise
    robot-shaped tips are navigated with."""
    if not args.navigate:
        if args.nav_planned:
            raise InvalidValueError("--nav-planned is part of the navigation endpoint; add "
                                    "--navigate")
        return None
    for name in ("nav_rolls", "nav_draws", "nav_screen_rolls", "nav_candidates"):
        value = getattr(args, name)
        if not 1 <= value <= 72:
            raise InvalidValueError(f"--{name.replace('_', '-')} {value} is out of range; "
                                    "allowed 1 to 72")
    design = cohort.NavigationDesign(rolls=args.nav_rolls, draws=args.nav_draws,
                                     screen_rolls=args.nav_screen_rolls,
                                     screen_candidates=args.nav_candidates,
                                     navigation_planned=args.nav_planned)
    print(f"noise    the profile's execution noise (default the Table I fit): pinch "
          f"{math.degrees(noise.pinch_theta_sigma_rad):.2f} deg, roll "
          f"{math.degrees(noise.roll_sigma_rad):.2f} deg, wire "
          f"{math.degrees(noise.wire_theta_sigma_rad):.2f} deg (SD)")
    return design


def _real_meshes(args: argparse.Namespace) -> Path | None:
    """The real-mesh folder joining a population study (``--real-meshes``)."""
    if args.real_meshes is not None:
        if args.real_meshes.lower() == "none":
            return None
        folder = Path(args.real_meshes)
        if not folder.is_dir():
            raise InvalidValueError(f"--real-meshes {folder}: not a folder; give a folder of "
                                    "vessel meshes or 'none'")
        return folder
    if not args.navigate:
        return None
    candidate = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "meshes"
    return candidate if candidate.is_dir() else None

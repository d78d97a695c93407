"""``plan-tip cohort``: the anatomy-specific tip against the best standard tip, over a
virtual population (or a folder of real meshes), on dask.distributed.

The work is done by the :mod:`cohort` package; this module parses options, checks them
and prints where the results are.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from plancore import InvalidValueError, Wire

from ..outfolder import check_writable_dir
from ._common import load_robot_setup, seed_int, worker_count

NAME = "cohort"
HELP = "cohort study: planned vs best standard tip (C/S/Angled/Hook/J/45/90) on Dask"
EXAMPLES = """\
  plan-tip cohort --patients 200 --seed 1 --out study1        # local cluster, 2 workers
  plan-tip cohort --patients 200 --seed 1 --out study1        # again: resumes, reports
  plan-tip cohort --patients 20 --seed 1 --out s --scheduler tcp://10.0.0.5:8786
  plan-tip cohort --meshes my_meshes/ --out real --paths ica_pcom,ica_mca"""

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
    src.add_argument("--units", choices=("mm", "cm", "m"), default=None,
                     help="units of the --meshes files (default mm)")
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
    run.add_argument("--lumen-margin", type=float, default=0.0, metavar="MM",
                     help="clearance the planned wire keeps from the wall beyond its radius, "
                          "mm (default 0)")
    run.add_argument("--profile", type=Path, metavar="TOML",
                     help="robot profile: calibration and limits (default: the shipped one)")
    run.add_argument("--tip-length", type=float, default=20.0, metavar="MM",
                     help="shapeable tip length, mm (default 20)")
    run.add_argument("--no-report", action="store_true", help="skip cohort_report.md")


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
    if not (args.lumen_margin >= 0.0 and args.lumen_margin < 5.0):
        raise InvalidValueError(f"--lumen-margin {args.lumen_margin} is invalid; give 0 to 5 mm")
    check_writable_dir(args.out, "--out")
    paths = _paths(args.paths)
    if args.meshes is None:
        from anatomy.population import check_path_names

        check_path_names(paths or cohort.DEFAULT_PATHS)
    profile, calibration, limits = load_robot_setup(args.profile)
    settings = cohort.StudySettings(args.seed, calibration, limits,
                                    Wire(tip_length_mm=args.tip_length), profile.name,
                                    profile.sha256, not args.no_lumen, args.lumen_margin,
                                    execution_noise=profile.execution_noise())
    if args.meshes is not None:
        cases = cohort.mesh_cases(args.meshes, paths, args.units or "mm")
        source = cohort.MESHES
    else:
        cases = cohort.population_cases(args.patients, paths or cohort.DEFAULT_PATHS)
        source = cohort.POPULATION
    _check_scheduler(args)
    args.out.mkdir(parents=True, exist_ok=True)
    resumed = cohort.check_manifest(args.out, cohort.manifest(
        settings, source, paths or (cohort.DEFAULT_PATHS if source == cohort.POPULATION
                                    else None), args.meshes))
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
    print(f"results  {args.out / 'results.parquet'}, {args.out / 'results.csv'}")
    if not args.no_report:
        files = cohort.write_report(args.out, result)
        if files:
            print(f"report   {files['report']}")
    return 0

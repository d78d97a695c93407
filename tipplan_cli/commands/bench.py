"""``plan-tip bench``: batch benchmarks against the paper's shape set and anatomy targets."""

from __future__ import annotations

import argparse
import json
import math
import sys
from contextlib import ExitStack
from pathlib import Path
from typing import Any

from plancore import SHAPE_NAMES, InvalidValueError
from plancore.fileio import write_atomic

from ..outfolder import check_writable_dir
from ._common import camera_sigma_mm, load_robot_setup, worker_count

# the benchmark suite (the noise model, the planner, tqdm) is imported when the command
# runs, not when plan-tip lists its commands

NAME = "bench"
HELP = "benchmark: model round trips, simulated open-loop Table I, anatomy targets"
EXAMPLES = """\
  plan-tip bench                                   # everything, report in ./plan-tip-out/bench/
  plan-tip bench --parts open-loop --seeds 5 --wires 2000 --jobs 2
  plan-tip bench --parts round-trip --shapes C S Helix
  plan-tip bench --closed-loop --wires 100 --jobs 2   # open vs closed loop, paired"""

PARTS = ("round-trip", "open-loop", "anatomy")
# beyond these a run takes days: a typo, not a benchmark (the defaults are 3 and 1000)
MAX_SEEDS = 100
MAX_WIRES = 100_000


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--parts", nargs="+", choices=PARTS, default=list(PARTS),
                   help="which benchmarks to run (default all)")
    p.add_argument("--shapes", nargs="+", default=list(SHAPE_NAMES),
                   metavar="NAME", help="paper shapes (C S Angled Hook Helix)")
    p.add_argument("--seeds", type=int, default=3, metavar="K",
                   help="Monte Carlo seeds of the noise fit (seed 0 is reported; the others "
                        "give its spread; default 3)")
    p.add_argument("--wires", type=int, default=1000, metavar="N",
                   help="simulated wires per shape and fit evaluation (default 1000)")
    p.add_argument("--jobs", type=int, default=1, metavar="N",
                   help="worker processes (default 1)")
    p.add_argument("--meshes", type=Path, metavar="DIR",
                   help="folder of real meshes (default: ../shared/data/meshes beside the "
                        "repository, when present)")
    p.add_argument("--profile", type=Path, metavar="TOML",
                   help="robot profile (default: the shipped one); gives theta* and limits")
    p.add_argument("--out", type=Path, default=Path("plan-tip-out") / "bench", metavar="DIR",
                   help="output folder (default ./plan-tip-out/bench/)")
    p.add_argument("--json", action="store_true", help="print the JSON result instead of tables")
    p.add_argument("--closed-loop", action="store_true",
                   help="instead: open vs closed loop on the same simulated wires (the paper's "
                        "shapes and phantom targets, two execution-error models); --wires "
                        "is the wires per target")
    p.add_argument("--camera-sigma", type=camera_sigma_mm, default=0.05, metavar="MM",
                   help="closed loop: camera noise per point and axis (default 0.05 mm)")
    p.add_argument("--camera-mode", choices=("3d", "plane"), default="3d",
                   help="closed loop: camera of the paper shapes (default 3d)")
    p.add_argument("--no-anatomy", dest="anatomy", action="store_false",
                   help="closed loop: the paper's shapes only (no phantom targets)")
    p.add_argument("--sim-trim-level", type=_trim_factor, default=1.0, metavar="F",
                   help="closed loop: the simulated wire's trim bends F x what the loop "
                        "assumes (its calibrated share of a full pinch; default 1)")
    p.add_argument("--sim-trim-scatter", type=_trim_factor, default=None, metavar="S",
                   help="closed loop: the simulated trim's bend scatter as a share of a full "
                        "pinch's (default: its calibrated share, scatter proportional to "
                        "the bend, which is what the loop assumes; 1 = as scattered as a "
                        "full pinch)")
    p.add_argument("--no-trims", dest="trims", action="store_false",
                   help="closed loop: full corrective pinches only, no trims at the "
                        "profile's light pinch level")


def _default_meshes() -> Path | None:
    repo = Path(__file__).resolve().parents[2]
    candidate = repo.parent / "shared" / "data" / "meshes"
    return candidate if candidate.is_dir() else None


def _table_json(table: Any) -> Any:
    return table.to_dict() if hasattr(table, "to_dict") else table


def _meshes(args: argparse.Namespace) -> Path | None:
    """The real meshes' folder: --meshes (checked), else ../shared's when present."""
    if args.meshes is None:
        return _default_meshes()
    if args.closed_loop or "anatomy" not in args.parts:
        raise InvalidValueError("--meshes is for the anatomy part (--parts anatomy, not "
                                "--closed-loop); leave it out")
    if not args.meshes.is_dir():
        raise InvalidValueError(f"--meshes {args.meshes}: not a folder; give the folder of "
                                "real meshes, or leave --meshes out for the phantom only")
    from .. import benchsuite

    names = sorted(benchsuite.REAL_MESH_UNITS)
    if not any((args.meshes / n).is_file() for n in names):
        raise InvalidValueError(f"--meshes {args.meshes}: none of the benchmark's meshes "
                                f"({', '.join(names)}) is in it")
    return args.meshes


def run(args: argparse.Namespace) -> int:
    from concurrent.futures import ProcessPoolExecutor

    from tqdm import tqdm

    from .. import benchsuite

    for option, value, most in (("--seeds", args.seeds, MAX_SEEDS),
                                ("--wires", args.wires, MAX_WIRES)):
        if not 1 <= value <= most:
            raise InvalidValueError(f"{option} {value} is invalid; give 1 to {most:,}")
    args.jobs = worker_count(args.jobs, "--jobs", NAME)
    unknown = [s for s in args.shapes if s.lower() not in
               [x.lower() for x in benchsuite.ROUND_TRIP_SHAPES]]
    if unknown:
        raise InvalidValueError(f"--shapes: unknown {unknown}; choose from "
                                f"{' '.join(benchsuite.ROUND_TRIP_SHAPES)}")
    shapes = [next(x for x in benchsuite.ROUND_TRIP_SHAPES if x.lower() == s.lower())
              for s in args.shapes]
    check_writable_dir(args.out, "--out")
    meshes = _meshes(args)
    profile, calibration, limits = load_robot_setup(args.profile)
    if args.closed_loop:
        return _closed_loop(args, profile, calibration, limits)
    anatomy_tasks = (benchsuite.anatomy_tasks(
        calibration, limits, meshes_dir=meshes,
        profile_path=None if args.profile is None else str(args.profile))
                     if "anatomy" in args.parts else [])
    total = ((len(shapes) if "round-trip" in args.parts else 0)
             + (args.seeds if "open-loop" in args.parts else 0) + len(anatomy_tasks))
    result: dict[str, Any] = {
        "benchmark": "plan-tip bench", "theta_star_deg": math.degrees(
            calibration.theta_per_pinch_rad), "limits": limits.to_dict(), "parts": args.parts}
    out: Path = args.out
    with ExitStack() as stack:
        map_fn = map
        if args.jobs > 1:
            map_fn = stack.enter_context(ProcessPoolExecutor(max_workers=args.jobs)).map
        bar = stack.enter_context(tqdm(total=total, desc="bench", unit="task", file=sys.stderr,
                                       disable=not sys.stderr.isatty() and total == 0))
        if "round-trip" in args.parts:
            bar.set_postfix_str("round trips")
            rows = benchsuite.round_trips(calibration, limits, shapes=shapes, map_fn=map_fn,
                                          progress=bar.update)
            result["round_trip"] = rows
        if "open-loop" in args.parts:
            bar.set_postfix_str("noise fit")
            ol = benchsuite.open_loop(seeds=range(args.seeds), n_wires=args.wires,
                                      shapes=shapes, map_fn=map_fn, progress=bar.update)
            result["open_loop"] = {
                "paper": _table_json(ol["paper"]), "bias_only": _table_json(ol["bias"]),
                "fit": ol["fit"].to_dict(per_joint=True),
                "bias_rms_vs_paper_mm": ol["bias_rms_vs_paper_mm"],
                "fit_rms_vs_paper_mm": ol["fit_rms_vs_paper_mm"],
                "seed_spread": ol["seed_spread"], "ordering": ol["ordering"],
            }
        if anatomy_tasks:
            bar.set_postfix_str("anatomy targets")
            result["anatomy"] = benchsuite.anatomy_targets(anatomy_tasks, map_fn=map_fn,
                                                           progress=bar.update)
    figures = {}
    if "open-loop" in args.parts:
        from plancore.plots import plot_centerlines, plot_segment_errors

        figures["centerlines_png"] = str(plot_centerlines(
            ol["fit"].table, out / "predicted_vs_realized_centerlines.png"))
        figures["segment_errors_png"] = str(plot_segment_errors(
            ol["fit"].table, out / "segment_wise_errors.png", reference=ol["paper"],
            bias_only=ol["bias"]))
    result["figures"] = figures
    path = write_atomic(out / "bench.json", json.dumps(result, indent=2, default=float) + "\n")
    if args.json:
        print(json.dumps(result, indent=2, default=float))
        return 0
    if "round_trip" in result:
        print(f"\nModel round trip (plan the model's own shape; theta* = "
              f"{result['theta_star_deg']:.3f} deg, M = {limits.max_pinches})")
        print(benchsuite.format_round_trips(result["round_trip"]))
    if "open-loop" in args.parts:
        print("\nSimulated open-loop execution vs the paper's Table I (camera-plane errors at "
              "the n joints, mm)")
        print(ol["table_text"])
        print(ol["fit_text"])
        print(f"bias alone (plan 6.89 deg, wire 7.263 deg): RMS vs paper "
              f"{ol['bias_rms_vs_paper_mm']:.3f} mm; fitted model: "
              f"{ol['fit_rms_vs_paper_mm']:.3f} mm")
    if "anatomy" in result:
        print("\nAnatomy targets (planned tip vs vessel path; clearance = min distance to "
              "the wall minus the wire radius)")
        print(benchsuite.format_anatomy(result["anatomy"]))
    print(f"\nwrote {path}" + "".join(f", {f}" for f in figures.values()))
    return 0


def _trim_factor(text: str) -> float:
    """argparse type of the simulated trim's level and scatter: a factor in [0, 10]."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(value) and 0 <= value <= 10):
        raise argparse.ArgumentTypeError(f"{text} is outside 0 to 10 (a factor of the "
                                         "calibrated trim or of a full pinch's scatter)")
    return value


def _closed_loop(args: argparse.Namespace, profile: Any, calibration: Any, limits: Any) -> int:
    from concurrent.futures import ProcessPoolExecutor

    from tqdm import tqdm

    from .. import closed_loop_bench

    shapes = [s for s in args.shapes if s.lower() in ("c", "s", "angled", "hook")]
    shapes = [next(x for x in ("C", "S", "Angled", "Hook") if x.lower() == s.lower())
              for s in shapes] or ["C", "S", "Angled", "Hook"]
    with ExitStack() as stack:
        map_fn = map
        if args.jobs > 1:
            map_fn = stack.enter_context(ProcessPoolExecutor(max_workers=args.jobs)).map
        bar = stack.enter_context(tqdm(total=0, desc="closed loop", unit="target",
                                       file=sys.stderr, disable=not sys.stderr.isatty()))

        def total(n: int) -> None:
            bar.total = n
            bar.refresh()

        result = closed_loop_bench.run_bench(
            profile=profile, calibration=calibration, limits=limits, n_wires=args.wires,
            camera_sigma_mm=args.camera_sigma, camera_mode=args.camera_mode, out=args.out,
            shapes=shapes, trims=args.trims, anatomy=args.anatomy, map_fn=map_fn,
            trim_level_factor=args.sim_trim_level, trim_scatter_share=args.sim_trim_scatter,
            progress=bar.update,
            total=total)
    if args.json:
        print(json.dumps(result, indent=2, default=float))
        return 0
    print(f"\nOpen vs closed loop on the same simulated wires ({args.wires} per target; "
          f"camera-plane errors at the n joints, mm; camera {args.camera_sigma} mm)")
    for text in result["tables_text"]:
        print("\n" + text)
    rp = result["replan_ms"]
    print(f"\nre-plan time: median {rp['median']:.1f} ms, p95 {rp['p95']:.1f} ms, "
          f"worst {rp['max']:.1f} ms over {rp['count']} re-plans (wall); CPU: median "
          f"{result['replan_cpu_ms']['median']:.1f} ms, p95 {result['replan_cpu_ms']['p95']:.1f}"
          f" ms, worst {result['replan_cpu_ms']['max']:.1f} ms")
    print(f"\nwrote {args.out / 'closed_loop.json'}"
          + "".join(f", {f}" for f in result["figures"].values()))
    return 0

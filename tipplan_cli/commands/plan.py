"""``plan-tip plan`` (the default command): plan the commands for a target tip shape."""

from __future__ import annotations

import argparse
import hashlib
import math
import sys
from pathlib import Path

import numpy as np

from plancore import Calibration, HardwareLimits, InvalidValueError
from plancore.calibration import calibrate_from_chord
from plancore.fileio import write_atomic
from plancore.plandoc import dumps_plan
from plancore.planner import ALIGN_MODES, PlanResult, load_target_csv, plan_tip

NAME = "plan"
HELP = "plan roll-bend-advance commands for a target tip shape (the default command)"
EXAMPLES = """\
  plan-tip --target tip.csv
  plan-tip --target tip.csv --max-pinches 3 --theta-deg 7.263 --out plans/j-tip
  plan-tip --target measured.csv --align rigid --json > plan.json
  plan-tip --target short_tip.csv --exact"""

# the paper's calibration (section "Model Tuning"): C_bar = 18.7 +/- 0.21 mm, n = 10, l = 2
PAPER_CHORD_MM, PAPER_CHORD_STD_MM, PAPER_N, PAPER_L_MM = 18.7, 0.21, 10, 2.0


def add_arguments(p: argparse.ArgumentParser) -> None:
    src = p.add_argument_group("target (one of)").add_mutually_exclusive_group(required=True)
    src.add_argument("--target", type=Path, metavar="CSV",
                     help="target centerline: CSV with columns x,y,z in mm, base (proximal) "
                          "first, header optional")
    p.add_argument("--out", type=Path, default=Path("plan-tip-out"), metavar="DIR",
                   help="folder for plan.json (default ./plan-tip-out/)")
    p.add_argument("--json", action="store_true",
                   help="print the plan document on stdout instead of the table")
    p.add_argument("--align", choices=ALIGN_MODES, default="base",
                   help="base: the target is in the base frame (first point = base, shaft "
                        "along +z); rigid: also fit the target's pose (measured shapes)")
    p.add_argument("--max-pinches", type=int, default=4, metavar="M",
                   help="largest bend count per segment (default 4)")
    p.add_argument("--theta-deg", type=float, metavar="DEG",
                   help="bend per pinch, degrees (default: the paper's chord calibration, "
                        "18.7 mm over 10 x 2 mm -> 7.263 deg)")
    p.add_argument("--segment-length", type=float, default=2.0, metavar="MM",
                   help="nominal segment length l, mm (default 2.0)")
    p.add_argument("--roll-step-deg", type=float, default=0.0, metavar="DEG",
                   help="nozzle roll resolution, degrees (default 0 = continuous)")
    p.add_argument("--joints", action="store_true",
                   help="the target's rows are the joints themselves (measured joint "
                        "positions, base first), used as given with feeds of "
                        "--segment-length instead of resampling by arc length")
    p.add_argument("--exact", action="store_true",
                   help="also enumerate every count vector (n <= 6 only) and keep the better")
    p.add_argument("--seed", type=int, default=0,
                   help="seed of the planner's random starts (default 0)")


def calibration_from_args(args: argparse.Namespace) -> Calibration:
    """``--theta-deg`` if given, else the paper's chord calibration."""
    if args.theta_deg is not None:
        return Calibration.from_degrees(args.theta_deg, method="manual")
    return calibrate_from_chord(PAPER_CHORD_MM, PAPER_N, PAPER_L_MM,
                                PAPER_CHORD_STD_MM).to_calibration()


def limits_from_args(args: argparse.Namespace) -> HardwareLimits:
    """Hardware limits from ``--max-pinches`` and ``--roll-step-deg``."""
    step = args.roll_step_deg
    if not (math.isfinite(step) and 0 <= step <= 180):
        raise InvalidValueError(f"--roll-step-deg {step!r} is invalid; allowed: 0 (continuous) "
                                "to 180 degrees")
    return HardwareLimits(max_pinches=args.max_pinches, roll_step_rad=math.radians(step))


def target_from_args(args: argparse.Namespace) -> tuple[np.ndarray, dict, dict]:
    """The target the arguments name: points (m, 3) mm, provenance, extra plan options.

    One branch per target source of the ``target`` argument group; anatomy sources
    (a vessel centerline and a path) add theirs here and pass ``shaft_direction``.
    """
    points = load_target_csv(args.target)
    digest = hashlib.sha256(args.target.read_bytes()).hexdigest()
    provenance = {"source": "csv", "path": str(args.target), "file_sha256": digest}
    return points, provenance, {}


def plan_from_args(args: argparse.Namespace) -> PlanResult:
    """Run the planner on the target the arguments name (the library does the work)."""
    points, provenance, extra = target_from_args(args)
    return plan_tip(
        points, calibration=calibration_from_args(args), limits=limits_from_args(args),
        segment_length_mm=args.segment_length, align=args.align, exact=args.exact,
        joints=args.joints, rng=np.random.default_rng(args.seed),
        provenance={**provenance, "seed": args.seed}, **extra,
    )


def format_table(result: PlanResult, plan_path: Path) -> str:
    """The readable summary printed by default."""
    e = result.errors
    lines = [
        f"plan for {result.target.get('path', 'target')}: n = {result.n} segments, "
        f"feed {result.feeds_mm[0]:.4f} mm, theta* = "
        f"{result.calibration.theta_per_pinch_deg:.3f} deg, M = {result.limits.max_pinches}",
        "",
        "  seg  roll [deg]  pinches  feed [mm]  error [mm]",
    ]
    # errors run base to tip (joints p_n .. p_1): joint p_k ends segment k
    per_seg = e.per_point[::-1]
    for k in range(result.n):
        lines.append(f"  {k + 1:3d}  {result.rolls_deg[k]:10.3f}  {result.counts[k]:7d}  "
                     f"{result.feeds_mm[k]:9.4f}  {per_seg[k]:10.4f}")
    lines += [
        "",
        "  (segment 1 = most distal, shaped first; error at the segment's distal joint)",
        f"RMS {e.rms:.4f} mm, mean {e.mean:.4f} mm, min {e.min:.4f} mm, max {e.max:.4f} mm",
        f"relaxed optimum (continuous counts) RMS {result.relaxed_rms_mm:.4f} mm",
        f"global roll about the shaft {result.global_roll_deg:.3f} deg "
        "(operator's shaft torque; not sent to the robot)",
    ]
    if result.alignment.mode == "rigid":
        lines.append(f"rigid alignment: base offset {result.alignment.base_offset_mm:.4f} mm "
                     "(transform in plan.json: alignment)")
    s = result.solver
    lines += [
        f"solver: IPOPT {s.status} ({s.iterations} iterations, {s.nlp_solves} solves), "
        f"{s.candidates} count vectors polished"
        + (f", exact mode over {s.exact_vectors} vectors" if s.exact else "")
        + f", {1000 * s.wall_time_s:.1f} ms",
        f"wrote {plan_path}",
    ]
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    result = plan_from_args(args)
    text = dumps_plan(result.to_document())
    plan_path = write_atomic(args.out / "plan.json", text)
    if args.json:
        sys.stdout.write(text)
    else:
        print(format_table(result, plan_path))
    return 0

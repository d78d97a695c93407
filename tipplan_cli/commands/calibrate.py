"""``plan-tip calibrate``: bend per pinch from a measured chord (the paper's procedure)."""

from __future__ import annotations

import argparse
import csv
import json
import math
from pathlib import Path

from plancore import InvalidValueError
from plancore.calibration import (
    calibrate_from_chord,
    calibrate_from_trials,
    fit_servo_curve,
    solve_chord,
)

NAME = "calibrate"
HELP = "solve the chord equation for the bend per pinch (theta*), with its interval"
EXAMPLES = """\
  plan-tip calibrate --chord 18.7 --chord-std 0.21 --segments 10 --segment-length 2
  plan-tip calibrate --trials 18.5 18.7 18.9 --segments 10 --segment-length 2 --json
  plan-tip calibrate --curve servo_trials.csv --beta 40 --segments 10 --segment-length 2"""


def add_arguments(p: argparse.ArgumentParser) -> None:
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--chord", type=float, metavar="MM",
                     help="mean measured end-to-end chord C_bar, mm")
    src.add_argument("--trials", type=float, nargs="+", metavar="MM",
                     help="raw chords of repeated trials, mm (solved at their mean, with the "
                          "95%% CI of the mean)")
    src.add_argument("--curve", type=Path, metavar="CSV",
                     help="trials at several servo settings: CSV with columns beta_deg,chord_mm;"
                          " fits a monotone theta(beta)")
    p.add_argument("--chord-std", type=float, default=None, metavar="MM",
                   help="standard deviation of the chord, mm (with --chord)")
    p.add_argument("--segments", type=int, default=10, metavar="N",
                   help="number of bent segments n in the calibration arc (default 10)")
    p.add_argument("--segment-length", type=float, default=2.0, metavar="MM",
                   help="segment length l, mm (default 2.0)")
    p.add_argument("--beta", type=float, metavar="DEG",
                   help="with --curve: report theta at this servo setting, degrees")
    p.add_argument("--json", action="store_true", help="print JSON instead of text")


def _read_curve(path: Path) -> tuple[list[float], list[float]]:
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise InvalidValueError(f"--curve {path}: cannot read ({exc.strerror})") from None
    rows = list(csv.DictReader(text.splitlines()))
    if not rows or not {"beta_deg", "chord_mm"} <= set(rows[0]):
        raise InvalidValueError(f"--curve {path}: expected a header with columns "
                                "beta_deg,chord_mm")
    try:
        return ([float(r["beta_deg"]) for r in rows], [float(r["chord_mm"]) for r in rows])
    except (TypeError, ValueError):
        raise InvalidValueError(f"--curve {path}: every beta_deg and chord_mm must be a "
                                "number") from None


def run(args: argparse.Namespace) -> int:
    if args.chord_std is not None and args.chord is None:
        raise InvalidValueError("--chord-std is for --chord (--trials measure their own "
                                "spread); leave it out")
    if args.beta is not None and args.curve is None:
        raise InvalidValueError("--beta is for --curve (a servo curve's theta at a setting); "
                                "leave it out")
    n, l = args.segments, args.segment_length
    if args.curve is not None:
        betas, chords = _read_curve(args.curve)
        thetas = [solve_chord(c, n, l) for c in chords]
        curve = fit_servo_curve(betas, thetas)
        out = {"servo_curve": curve.to_dict(), "n_segments": n, "segment_length_mm": l}
        if args.beta is not None:
            out["theta_star_deg_at_beta"] = math.degrees(curve.theta_at(args.beta))
            out["beta_deg"] = args.beta
        if args.json:
            print(json.dumps(out, indent=2))
            return 0
        print(f"monotone theta(beta) over {len(betas)} trials "
              f"(RMS residual {out['servo_curve']['rms_residual_deg']:.3f} deg)")
        print("  beta [deg]   theta* fit [deg]   plain mean [deg]")
        d = out["servo_curve"]
        for b, t, u in zip(d["beta_levels_deg"], d["theta_deg"], d["unconstrained_theta_deg"],
                           strict=True):
            print(f"  {b:10.2f}   {t:16.3f}   {u:16.3f}")
        if args.beta is not None:
            print(f"theta* at beta = {args.beta:g} deg: {out['theta_star_deg_at_beta']:.3f} deg")
        return 0
    if args.trials is not None:
        result = calibrate_from_trials(args.trials, n, l)
    else:
        result = calibrate_from_chord(args.chord, n, l, args.chord_std or 0.0)
    d = result.to_dict()
    if args.json:
        print(json.dumps(d, indent=2))
        return 0
    lo, hi = d["interval_deg"]
    print(f"theta* = {d['theta_star_deg']:.3f} deg per pinch "
          f"(chord {d['chord_mm']:.3f} mm, n = {n}, l = {l:g} mm)")
    if d["interval_kind"] != "none":
        print(f"interval [{lo:.3f}, {hi:.3f}] deg  ({d['interval_kind']})")
    if "sigma_interval_deg" in d and result.n_trials > 1:
        s_lo, s_hi = d["sigma_interval_deg"]
        print(f"chord -/+ sigma ({d['chord_std_mm']:.3f} mm) maps to [{s_lo:.3f}, {s_hi:.3f}] deg")
    return 0

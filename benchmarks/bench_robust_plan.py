"""Robust vs nominal plans: what the executed wire does, per path.

For the phantom's 14 named paths (ICA to PComm, MCA, ACA, PCA, ophthalmic and AChA and
basilar to PCA, left and ``-r`` right) and the 8 outlet paths ``port0_portK`` of
``../shared/data/meshes/cerebral_ica_tree.stl`` (when ../shared is there), plan once with
the default robot profile (lumen, free feeds), then, as ``plan-tip`` does:

- nominal: the planner's best fit (``plan-tip --nominal``);
- robust: the choice among the search's runners-up by the executed criterion (the
  default; :mod:`plancore.robust`), on ``--samples`` simulated wires.

Both plans are then executed on the same ``--eval-samples`` fresh wires (a stream the
choice never saw, common to both) under the profile's execution noise (the Table I fit):
wall-contact probability (clearance < 0 anywhere along the wire), expected RMS, the 5th
percentile of the smallest clearance. Acceptance (issue 21): robust contact <= nominal on
every path, lower on at least half of the paths where nominal is above 5 %, expected RMS
at most 10 % higher. Prints the table, the verdict and the Monte Carlo timing; writes
``benchmarks/results/bench_robust_plan.json``.

    python benchmarks/bench_robust_plan.py [--phantom-only] [--samples 200] [--eval-samples 1000]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

import anatomy
import robot
from plancore import TipplanError, Wire
from plancore.execution import ExecutionNoise
from plancore.robust import (
    ExecutedOptions,
    lumen_in_plan_frame,
    simulate_executed,
    standard_draws,
)
from tipplan_cli.benchsuite import path_cases
from tipplan_cli.pipeline import plan_from_vessel

ROOT = Path(__file__).resolve().parents[1]
TREE = ROOT.parent / "shared" / "data" / "meshes" / "cerebral_ica_tree.stl"
# the evaluation stream: independent of the plans' own seeds
EVAL_SEED = 20_210_001
# wires of the diagnostic "contact under one noise source alone"
COMPONENT_SAMPLES = 200


def _evaluate(plans: list, lumen, noise, samples: int, seed: int) -> list[dict]:
    """Both plans on the same fresh wires."""
    first = plans[0]
    draws = standard_draws(first.n, first.limits.max_pinches, samples,
                           np.random.default_rng(seed))
    theta = first.calibration.theta_per_pinch_rad
    return [simulate_executed(p.commands, theta, noise, draws, p.target_points_mm,
                              lumen_plan=lumen_in_plan_frame(lumen, p.alignment)
                              ).to_dict(profile=False) for p in plans]


def _case(mesh: Path | None, path: str, profile, args) -> dict:
    cal, lim = profile.calibration(), profile.hardware_limits()
    t0 = time.perf_counter()
    try:
        r = plan_from_vessel(mesh, path, profile=profile, calibration=cal, limits=lim,
                             wire=Wire(), progress=False, compare_unconstrained=False,
                             executed=None)
    except TipplanError as exc:
        return {"status": "refused", "reason": str(exc)}
    plan_s = time.perf_counter() - t0
    lumen = anatomy.lumen_for_target(r.target, profile.wire_diameter_mm,
                                     profile.clearance_margin_mm)
    noise = profile.execution_noise()
    out = ExecutedOptions(samples=args.samples, seed=args.seed).run(
        r.plan, lumen=lumen, default_noise=noise,
        default_source=profile.execution_noise_source)
    nominal, robust = _evaluate([out.nominal, out.plan], lumen, noise, args.eval_samples,
                                EVAL_SEED + args.seed)
    # why: the nominal plan's contact under each source of the noise alone
    alone = {}
    for name in ("wire_theta_sigma_rad", "pinch_theta_sigma_rad", "roll_sigma_rad",
                 "feed_sigma_mm"):
        one = ExecutionNoise(**{name: getattr(noise, name)})
        alone[name] = _evaluate([out.nominal], lumen, one, COMPONENT_SAMPLES,
                                EVAL_SEED + 1 + args.seed)[0]["contact_probability"]
    sel = [sc.to_dict() for sc in out.scores]
    return {"status": "ok", "plan_wall_s": plan_s, "plan_cpu_s": r.plan.solver.cpu_time_s,
            "candidates": len(sel), "chosen": out.scores[0].label, "changed": out.changed,
            "nominal_counts": list(out.nominal.counts), "robust_counts": list(out.plan.counts),
            "nominal_fit_rms_mm": out.nominal.rms_mm, "robust_fit_rms_mm": out.plan.rms_mm,
            "nominal": nominal, "robust": robust, "nominal_contact_by_source_alone": alone,
            "selection": sel,
            "best_candidate_contact": min(s["contact_probability"] for s in sel
                                          if "contact_probability" in s),
            "plan_json": {"robust": out.stats.to_dict(profile=False),
                          "nominal": out.nominal_stats.to_dict(profile=False)},
            "mc_time_s": dict(out.times_s)}


def _verdict(ok: list[dict]) -> dict:
    above = [r for r in ok if r["nominal"]["contact_probability"] > 0.05]
    never_higher = all(r["robust"]["contact_probability"] <= r["nominal"]["contact_probability"]
                       for r in ok)
    lower = [r for r in above
             if r["robust"]["contact_probability"] < r["nominal"]["contact_probability"]]
    ratios = [r["robust"]["rms_mean_mm"] / r["nominal"]["rms_mean_mm"] for r in ok]
    return {"paths": len(ok), "never_higher": never_higher,
            "nominal_above_5pct": len(above), "lower_where_above_5pct": len(lower),
            "half_lower": len(lower) * 2 >= len(above) if above else True,
            "max_rms_ratio": max(ratios) if ratios else None,
            "rms_within_10pct": all(x <= 1.10 for x in ratios),
            "changed": sum(r["changed"] for r in ok),
            "passed": (never_higher and (len(lower) * 2 >= len(above) if above else True)
                       and all(x <= 1.10 for x in ratios))}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--phantom-only", action="store_true")
    ap.add_argument("--samples", type=int, default=200,
                    help="simulated wires of the choice and of plan.json (as plan-tip)")
    ap.add_argument("--eval-samples", type=int, default=1000,
                    help="fresh wires both plans are compared on (default 1000)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results")
    args = ap.parse_args(argv)
    profile = robot.load_profile()
    cases = path_cases(None if args.phantom_only or not TREE.is_file() else TREE)
    head = (f"{'mesh':<17} {'path':<18} {'cand':>4} {'chosen':>11} {'P nom':>6} {'P rob':>6} "
            f"{'best P':>6} {'RMS nom':>7} {'RMS rob':>7} {'ratio':>5} {'p5 nom':>6} "
            f"{'p5 rob':>6} {'MC s':>5} {'cpu s':>5}")
    print(f"executed on {args.eval_samples} fresh wires per path (P: wall contact, RMS: "
          f"expected, mm; p5: 5th-percentile smallest clearance, mm; best P: the lowest "
          f"contact of any candidate on the {args.samples} selection wires)")
    print(head)
    print("-" * len(head))
    rows = []
    for label, mesh, path in cases:
        row = {"mesh": label, "path": path, **_case(mesh, path, profile, args)}
        rows.append(row)
        if row["status"] != "ok":
            print(f"{label:<17} {path:<18} refused: {row['reason'][:70]}", flush=True)
            continue
        n, r = row["nominal"], row["robust"]
        t = row["mc_time_s"]
        print(f"{label:<17} {path:<18} {row['candidates']:4d} {row['chosen']:>11} "
              f"{100 * n['contact_probability']:5.1f}% {100 * r['contact_probability']:5.1f}% "
              f"{100 * row['best_candidate_contact']:5.1f}% {n['rms_mean_mm']:7.3f} "
              f"{r['rms_mean_mm']:7.3f} {r['rms_mean_mm'] / n['rms_mean_mm']:5.2f} "
              f"{n['min_clearance_p5_mm']:6.2f} {r['min_clearance_p5_mm']:6.2f} "
              f"{t.get('choice_wall', 0) + t['report_wall']:5.2f} "
              f"{t.get('choice_cpu', 0) + t['report_cpu']:5.2f}", flush=True)
    ok = [r for r in rows if r["status"] == "ok"]
    verdict = _verdict(ok)
    mc_wall = [r["mc_time_s"].get("choice_wall", 0) + r["mc_time_s"]["report_wall"] for r in ok]
    mc_cpu = [r["mc_time_s"].get("choice_cpu", 0) + r["mc_time_s"]["report_cpu"] for r in ok]
    timing = {"median_wall_s": statistics.median(mc_wall), "max_wall_s": max(mc_wall),
              "median_cpu_s": statistics.median(mc_cpu), "max_cpu_s": max(mc_cpu),
              "report_only_median_cpu_s": statistics.median(
                  r["mc_time_s"]["report_cpu"] for r in ok)} if ok else {}
    print("-" * len(head))
    print(f"robust contact <= nominal on every path: {verdict['never_higher']}; lower on "
          f"{verdict['lower_where_above_5pct']} of the {verdict['nominal_above_5pct']} paths "
          f"where nominal is above 5 % (goal: half); max expected-RMS ratio "
          f"{verdict['max_rms_ratio']:.3f} (goal <= 1.10); robust differs from nominal on "
          f"{verdict['changed']} of {verdict['paths']} paths; "
          f"{'PASSED' if verdict['passed'] else 'NOT MET'}")
    if ok:
        med = {k: statistics.median(r["nominal_contact_by_source_alone"][k] for r in ok)
               for k in ok[0]["nominal_contact_by_source_alone"]}
        verdict["median_nominal_contact_by_source_alone"] = med
        print("why: median contact of the nominal plans under one noise source alone: "
              + ", ".join(f"{k.split('_sigma')[0].replace('_theta', '')} {100 * v:.0f} %"
                          for k, v in med.items())
              + f"; best contact of any candidate (selection wires) median "
              f"{100 * statistics.median(r['best_candidate_contact'] for r in ok):.1f} %")
    if timing:
        print(f"Monte Carlo of plan-tip ({args.samples} wires, choice + report): median "
              f"{timing['median_wall_s']:.2f} s wall, {timing['median_cpu_s']:.2f} s CPU; "
              f"max {timing['max_wall_s']:.2f} s wall, {timing['max_cpu_s']:.2f} s CPU")
    args.out.mkdir(parents=True, exist_ok=True)
    out = args.out / "bench_robust_plan.json"
    out.write_text(json.dumps({"benchmark": "bench_robust_plan", "samples": args.samples,
                               "eval_samples": args.eval_samples, "seed": args.seed,
                               "noise": profile.execution_noise().to_dict(),
                               "noise_source": profile.execution_noise_source,
                               "verdict": verdict, "timing": timing, "rows": rows},
                              indent=2) + "\n", encoding="utf-8")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

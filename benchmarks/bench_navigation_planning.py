"""Planning by navigation vs by RMS, per path: torque windows, robustness, RMS, time.

For the phantom's six same-side named paths on both sides (ica_pcom, ica_mca, ica_aca,
ica_pca, ica_ophthalmic, ica_acha and their -r twins) and, with ../shared beside the
project, the 8 outlets of ``cerebral_ica_tree.stl`` (port0_portK), plan the RMS-optimal
tip (``plan-tip``'s defaults), then choose by navigation (``--objective navigate``: the
same library call) and print, per path: the torque window and the success probability
under perturbation of the RMS-optimal tip and of the navigation-chosen one, the RMS of
both, and the planning time (CPU and wall). Writes
``benchmarks/results/bench_navigation_planning.json`` (``_tree.json`` with ``--tree-only``).

    python benchmarks/bench_navigation_planning.py [--paths ica_pcom,ica-r_pcom-r]
    python benchmarks/bench_navigation_planning.py --no-tree      # the phantom's 12 paths
    python benchmarks/bench_navigation_planning.py --tree-only    # the tree's 8 outlets
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import anatomy
import robot
from navigation._objective import choose_for_target
from plancore import TipplanError
from plancore.execution import TABLE_I_NOISE
from plancore.planner import plan_tip

ROOT = Path(__file__).resolve().parents[1]
TREE = ROOT.parent / "shared" / "data" / "meshes" / "cerebral_ica_tree.stl"
SAME_SIDE = ("ica_pcom", "ica_mca", "ica_aca", "ica_pca", "ica_ophthalmic", "ica_acha")
RESULTS = ROOT / "benchmarks" / "results"


def _cases(args) -> list[tuple[str, Path | None, str]]:
    if args.paths:
        return [("phantom", None, p) for p in args.paths.split(",")]
    cases = [] if args.tree_only else [("phantom", None, p) for p in SAME_SIDE]
    if not args.tree_only:
        cases += [("phantom", None, p.replace("ica_", "ica-r_") + "-r") for p in SAME_SIDE]
    if TREE.is_file() and not args.no_tree:
        cases += [("cerebral_ica_tree", TREE, f"port0_port{k}") for k in range(1, 9)]
    return cases


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--paths", default=None)
    ap.add_argument("--no-tree", action="store_true")
    ap.add_argument("--tree-only", action="store_true",
                    help="only the 8 outlets of cerebral_ica_tree.stl")
    ap.add_argument("--rolls", type=int, default=12)
    args = ap.parse_args(argv)
    out = RESULTS / ("bench_navigation_planning_tree.json" if args.tree_only
                     else "bench_navigation_planning.json")
    profile = robot.load_profile()
    mech = profile.wire_mechanics()
    noise = TABLE_I_NOISE
    rows = []
    print(f"  {'mesh':<18} {'path':<16} {'RMS tip: win / robust / RMS':<30} "
          f"{'navigation tip: win / robust / RMS':<38} {'CPU s':>6} {'wall s':>7}")
    for mesh_name, mesh, path in _cases(args):
        row = {"mesh": mesh_name, "path": path}
        try:
            target = anatomy.target_from_vessel(mesh, path=path, progress=False)
            lumen = anatomy.lumen_for_target(target, profile.wire_diameter_mm,
                                             profile.clearance_margin_mm)
            plan = plan_tip(target.base_frame_points, calibration=profile.calibration(),
                            limits=profile.hardware_limits(), lumen=lumen, free_feeds=True)
            t0 = (time.process_time(), time.perf_counter())
            choice = choose_for_target(target, plan, mech, rolls=args.rolls, noise=noise)
            row.update({"rms_tip": choice.rms_optimal.to_dict(),
                        "navigation_tip": choice.chosen.to_dict(), "advice": choice.advice,
                        "cpu_s": round(choice.cpu_s, 1),
                        "wall_s": round(time.perf_counter() - t0[1], 1)})
        except (TipplanError, ValueError) as exc:
            row["error"] = str(exc)
        rows.append(row)
        if "error" in row:
            print(f"  {mesh_name:<18} {path:<16} error: {row['error']}")
            continue
        r, n = row["rms_tip"], row["navigation_tip"]

        def cell(d):
            rob = "-" if d["robust_success"] is None else f"{100 * d['robust_success']:.0f}%"
            return f"{100 * d['success_rate']:3.0f}% / {rob:>4} / {d['rms_mm']:.2f}"
        print(f"  {mesh_name:<18} {path:<16} {cell(r):<30} {n['name'][:14]:<14} "
              f"{cell(n):<23} {row['cpu_s']:6.0f} {row['wall_s']:7.0f}"
              + ("" if row["advice"].get("feasible") else f"  ({row['advice']['why']})"))
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(rows, indent=1) + "\n", encoding="utf-8")
    ok = [r for r in rows if "error" not in r]
    wider = sum(r["navigation_tip"]["success_rate"] > r["rms_tip"]["success_rate"] for r in ok)
    not_less = sum(r["navigation_tip"]["success_rate"] >= r["rms_tip"]["success_rate"]
                   for r in ok)
    print(f"\nnavigation window >= RMS window on {not_less} of {len(ok)} paths, wider on "
          f"{wider}; wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

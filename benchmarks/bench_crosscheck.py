"""The cross-check of issue 18: the production engine against MuJoCo's flex rod.

Both benchmark tubes (the Y with a 60 deg side branch, the 90 deg bend of centerline
radius 8 mm; lumen radius 1.5 mm), the shared note's test wire with a J tip, 12 proximal
rolls. Each roll is run by both engines to the same inserted length (``--insert-mm``,
default 45 mm: past the point where the production engine's push_run decides on either
tube) and compared on

- the branch: the first ``success`` / ``wrong_branch`` status on the way (push_run's
  outcome) with its branch; push_run itself is run too and shown;
- the distal end at the end of the insertion (distance in mm);

the criterion of the issue is the same branch on at least 11 of 12 rolls per tube and the
distal end within 0.5 mm. Prints a table per tube, the agreement, the largest tip
distance, the leak of the MuJoCo wire out of the exact tubes, and the CPU time per mm of
insertion of both engines (one process, one thread each); writes
``benchmarks/results/bench_crosscheck.json``. Needs ``mujoco`` (a test extra).

    python benchmarks/bench_crosscheck.py [--rolls 12] [--insert-mm 45]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import numpy as np

from navigation import SimSettings, bent_tube, push_run, y_bifurcation
from navigation.crosscheck.compare import TIP_TOLERANCE_MM, compare_roll, note_wire
from navigation.crosscheck.mujoco_flex import FlexSettings, scene_walls

ROOT = Path(__file__).resolve().parents[1]
TUBES = {"Y": y_bifurcation, "bent": bent_tube}


def _tube(name: str, rolls_deg: np.ndarray, insert_mm: float, flex: FlexSettings) -> dict:
    scene = TUBES[name]()
    tip, mech = note_wire()
    t = time.process_time()
    walls = scene_walls(scene, flex)
    walls_cpu = time.process_time() - t
    print(f"\n{scene.name}: {len(walls)} ring pieces ({walls.dropped} cut away at junctions, "
          f"{walls_cpu:.2f} CPU s), {insert_mm:g} mm inserted")
    head = (f"{'roll':>5} {'push_run':>27} {'production':>27} {'MuJoCo':>27} {'same':>4} "
            f"{'tip mm':>7} {'leak mm':>7} {'prod s':>6} {'MuJoCo s':>8}")
    print(head)
    print("-" * len(head))
    rows = []
    for roll in rolls_deg:
        pr = push_run(scene, tip, mech, float(np.deg2rad(roll)))
        row, _prod, _mj = compare_roll(scene, tip, mech, float(np.deg2rad(roll)), insert_mm,
                                       flex, walls)
        row["push_run"] = f"{pr.outcome}:{pr.branch}"
        row["push_run_inserted_mm"] = round(pr.inserted_mm, 2)
        row["push_run_cpu_s"] = round(pr.cpu_s, 3)
        rows.append(row)
        pr_txt = f"{row['push_run']}@{pr.inserted_mm:.1f}"
        prod_txt = f"{row['production']}@{row['production_decided_mm'] or 0:.1f}"
        mj_txt = f"{row['mujoco']}@{row['mujoco_decided_mm'] or 0:.1f}"
        print(f"{roll:5.0f} {pr_txt:>27} {prod_txt:>27} {mj_txt:>27} "
              f"{'yes' if row['same_branch'] else 'NO':>4} {row['tip_distance_mm']:7.3f} "
              f"{row['mujoco_outside_mm']:7.3f} {row['production_cpu_s']:6.2f} "
              f"{row['mujoco_cpu_s']:8.2f}", flush=True)
    same = sum(r["same_branch"] for r in rows)
    agreeing = [r["tip_distance_mm"] for r in rows if r["same_branch"]]
    fed = len(rows) * (insert_mm - SimSettings().start_mm)
    summary = {
        "rolls": len(rows),
        "same_branch": same,
        "max_tip_distance_mm": max(agreeing) if agreeing else None,
        "median_tip_distance_mm": float(np.median(agreeing)) if agreeing else None,
        "max_mujoco_leak_mm": max(r["mujoco_outside_mm"] for r in rows),
        "production_cpu_s_per_mm": sum(r["production_cpu_s"] for r in rows) / fed,
        "mujoco_cpu_s_per_mm": sum(r["mujoco_cpu_s"] for r in rows) / fed,
        "production_wall_s_per_mm": sum(r["production_wall_s"] for r in rows) / fed,
        "mujoco_wall_s_per_mm": sum(r["mujoco_wall_s"] for r in rows) / fed,
        "push_run_matches_production": all(r["push_run"] == r["production"] for r in rows),
        "wall_pieces": len(walls),
        "walls_cpu_s": round(walls_cpu, 3),
    }
    summary["criteria_met"] = bool(
        same >= len(rows) - len(rows) // 12
        and summary["max_tip_distance_mm"] is not None
        and summary["max_tip_distance_mm"] <= TIP_TOLERANCE_MM)
    print("-" * len(head))
    print(f"same branch {same}/{len(rows)}; distal end apart at most "
          f"{summary['max_tip_distance_mm']:.3f} mm (median "
          f"{summary['median_tip_distance_mm']:.3f}); MuJoCo wire at most "
          f"{summary['max_mujoco_leak_mm']:.3f} mm into the tubes' wall; CPU per mm of "
          f"insertion: production {summary['production_cpu_s_per_mm']:.4f} s, MuJoCo "
          f"{summary['mujoco_cpu_s_per_mm']:.4f} s; criteria "
          f"{'met' if summary['criteria_met'] else 'NOT met'}")
    return {"scene": scene.name, "summary": summary, "rows": rows}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rolls", type=int, default=12, help="proximal rolls per tube")
    ap.add_argument("--insert-mm", type=float, default=45.0,
                    help="inserted length at which both engines are compared, mm")
    ap.add_argument("--tubes", nargs="+", choices=sorted(TUBES), default=["Y", "bent"])
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results")
    args = ap.parse_args(argv)
    try:
        import mujoco  # noqa: PLC0415
    except ImportError:
        print("mujoco is not installed (a test extra): pip install -e '.[test]'",
              file=sys.stderr)
        return 2
    flex = FlexSettings()
    rolls = np.arange(args.rolls) * 360.0 / args.rolls
    tubes = {name: _tube(name, rolls, args.insert_mm, flex) for name in args.tubes}
    _tip, mech = note_wire()
    out = {"benchmark": "bench_crosscheck", "mujoco_version": mujoco.__version__,
           "insert_mm": args.insert_mm, "wire": mech.to_dict(),
           "flex_settings": dataclasses.asdict(flex),
           "production_settings": {"step_mm": SimSettings().step_mm,
                                   "start_mm": SimSettings().start_mm},
           "tubes": tubes}
    print("\nCPU s per mm of insertion (same runs): "
          + "; ".join(f"{k}: production {v['summary']['production_cpu_s_per_mm']:.4f}, "
                      f"MuJoCo {v['summary']['mujoco_cpu_s_per_mm']:.4f}"
                      for k, v in tubes.items()))
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "bench_crosscheck.json"
    path.write_text(json.dumps(out, indent=2) + "\n", encoding="utf-8")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

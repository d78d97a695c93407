"""Plans that stay inside the vessel: before / after the lumen and free feeds, per path.

For every named path of the bundled phantom (both sides) and the 8 outlet paths of
``cerebral_ica_tree.stl`` from port 0 (when ../shared is beside the project), plan twice in
the same run with the default robot profile:

- "before": equal feeds, the lumen only checked afterwards (``--uniform-feeds --no-lumen``);
- "after": free feeds and the lumen as a constraint in the NLP (the default).

Both are checked the same way: the minimum clearance (distance to the wall minus the wire
radius) along the whole wire, every 0.05 mm of every straight segment, against the mesh.
Prints a table and writes ``benchmarks/results/bench_lumen.json``.

    python benchmarks/bench_lumen.py [--phantom-only]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import robot
from plancore import TipplanError, Wire
from tipplan_cli.benchsuite import path_cases
from tipplan_cli.pipeline import plan_from_vessel

ROOT = Path(__file__).resolve().parents[1]
TREE = ROOT.parent / "shared" / "data" / "meshes" / "cerebral_ica_tree.stl"


def _row(mesh: Path | None, path: str, profile, **mode) -> dict:
    cal, lim = profile.calibration(), profile.hardware_limits()
    t0 = time.perf_counter()
    try:
        r = plan_from_vessel(mesh, path, profile=profile, calibration=cal, limits=lim,
                             wire=Wire(), progress=False, compare_unconstrained=False,
                             **mode)
    except TipplanError as exc:
        return {"status": "refused", "reason": str(exc)}
    p = r.plan
    return {"status": "ok", "rms_mm": p.rms_mm, "max_mm": p.errors.max,
            "min_clearance_mm": r.fit.min_clearance_mm,
            "penetrates": bool(r.fit.penetrates), "feasible": p.feasible,
            "counts": list(p.counts), "feeds_mm": list(p.feeds_mm),
            "plan_time_s": p.wall_time_s, "plan_cpu_s": p.solver.cpu_time_s,
            "run_time_s": time.perf_counter() - t0}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--phantom-only", action="store_true")
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results")
    args = ap.parse_args(argv)
    profile = robot.load_profile()
    cases = path_cases(None if args.phantom_only or not TREE.is_file() else TREE)
    rows = []
    head = (f"{'mesh':<18} {'path':<20} {'RMS before':>10} {'RMS after':>9} "
            f"{'clear before':>12} {'clear after':>11} {'wall after':>10} {'plan s':>7} "
            f"{'cpu s':>6}")
    print(head)
    print("-" * len(head))
    for label, mesh, path in cases:
        before = _row(mesh, path, profile, free_feeds=False, lumen=False)
        after = _row(mesh, path, profile)
        rows.append({"mesh": label, "path": path, "before": before, "after": after})
        if before["status"] != "ok" or after["status"] != "ok":
            print(f"{label:<18} {path:<20} refused: "
                  f"{(before.get('reason') or after.get('reason'))[:60]}")
            continue
        wall = "HIT" if after["penetrates"] else ("ok" if after["feasible"] else "tight")
        print(f"{label:<18} {path:<20} {before['rms_mm']:10.3f} {after['rms_mm']:9.3f} "
              f"{before['min_clearance_mm']:12.3f} {after['min_clearance_mm']:11.3f} "
              f"{wall:>10} {after['plan_time_s']:7.2f} {after['plan_cpu_s']:6.2f}",
              flush=True)
    ok = [r for r in rows if r["after"]["status"] == "ok" and r["before"]["status"] == "ok"]
    phantom = [r["after"] for r in ok if r["mesh"] == "phantom"]
    summary = {
        "penetrating_before": sum(r["before"]["penetrates"] for r in ok),
        "penetrating_after": sum(r["after"]["penetrates"] for r in ok),
        "not_feasible_after": sum(not r["after"]["feasible"] for r in ok),
        "cases": len(ok),
        "median_plan_time_phantom_s": statistics.median(r["plan_time_s"] for r in phantom)
        if phantom else None,
        "median_plan_cpu_phantom_s": statistics.median(r["plan_cpu_s"] for r in phantom)
        if phantom else None,
    }
    print("-" * len(head))
    print(f"penetrating the wall: {summary['penetrating_before']} of {len(ok)} before, "
          f"{summary['penetrating_after']} after ({summary['not_feasible_after']} closer than "
          f"the margin); median plan time on the phantom paths "
          f"{summary['median_plan_time_phantom_s']:.2f} s wall, "
          f"{summary['median_plan_cpu_phantom_s']:.2f} s CPU")
    args.out.mkdir(parents=True, exist_ok=True)
    out = args.out / "bench_lumen.json"
    out.write_text(json.dumps({"benchmark": "bench_lumen", "summary": summary,
                               "rows": rows}, indent=2) + "\n", encoding="utf-8")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

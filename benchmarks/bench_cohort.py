"""Benchmark: cohort study throughput with 1 and with 2 Dask workers, in one run.

One command::

    .venv/bin/python benchmarks/bench_cohort.py                  # 8 patients x 3 paths
    .venv/bin/python benchmarks/bench_cohort.py --patients 4     # quick
    .venv/bin/python benchmarks/bench_cohort.py --patients 2 --navigate   # the study's cases

Runs the same cohort (seed, patients, paths) twice through :func:`cohort.run_study` on a
fresh local cluster each time: first with 1 worker process (the baseline), then with 2,
each into its own empty study folder, and reports the wall time of the distributed part
(cluster start excluded), cases per minute and the speed-up 2 workers / 1 worker. Both
runs must give the same table (checked). Timings on a shared machine are noisy; the ratio
is measured in one run so that both see similar load. Prints a table; writes
benchmarks/results/bench_cohort.json.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
from pathlib import Path

import pandas as pd

import cohort
import robot
from plancore import Wire
from plancore.fileio import write_atomic

RESULTS = Path(__file__).resolve().parent / "results"


def _table(out: Path) -> pd.DataFrame:
    df = pd.read_parquet(out / "results.parquet")
    keep = [c for c in df.columns if not c.startswith(("time_", "host"))
            and not c.endswith(("_cpu_s", "_wall_s"))]
    return df[keep].sort_values("case_id").reset_index(drop=True)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--patients", type=int, default=8)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--paths", default=",".join(cohort.DEFAULT_PATHS))
    p.add_argument("--navigate", action="store_true",
                   help="with the navigation endpoint (sides alternate, as the study)")
    p.add_argument("--nav-rolls", type=int, default=cohort.NavigationDesign.rolls)
    p.add_argument("--nav-screen-rolls", type=int,
                   default=cohort.NavigationDesign.screen_rolls)
    args = p.parse_args()
    prof = robot.load_profile(None)
    design = (cohort.NavigationDesign(rolls=args.nav_rolls, screen_rolls=args.nav_screen_rolls)
              if args.navigate else None)
    settings = cohort.StudySettings(args.seed, prof.calibration(), prof.hardware_limits(),
                                    Wire(), prof.name, prof.sha256,
                                    lumen_margin_mm=prof.clearance_margin_mm,
                                    navigation=design,
                                    mechanics=prof.wire_mechanics() if design else None,
                                    execution_noise=prof.execution_noise())
    paths = tuple(args.paths.split(","))
    sides = "alternate" if args.navigate else "left"
    cases = cohort.population_cases(args.patients, paths, sides)
    rows, tables = [], []
    with tempfile.TemporaryDirectory(prefix="bench-cohort-") as tmp:
        for workers in (1, 2):
            out = Path(tmp) / f"w{workers}"
            out.mkdir()
            cohort.check_manifest(out, cohort.manifest(settings, cohort.POPULATION, paths,
                                                       None, sides))
            run = cohort.run_study(cases, settings, out, workers=workers, progress=False)
            rows.append({**run.to_dict(), "cost_per_case": cohort.cost_per_case(out)})
            tables.append(_table(out))
            print(f"{workers} worker(s): {run.cases_run} cases in {run.wall_s:.1f} s, "
                  f"{run.cases_per_minute:.2f} cases/min, {run.failed} failed", flush=True)
    try:
        pd.testing.assert_frame_equal(tables[0], tables[1], check_exact=False, rtol=1e-9)
        same = True
    except AssertionError:
        same = False
    speedup = rows[1]["cases_per_minute"] / rows[0]["cases_per_minute"]
    print()
    print("| workers | cases | wall time, s | cases/min |")
    print("|---|---|---|---|")
    for r in rows:
        print(f"| {r['workers']} | {r['cases_run']} | {r['wall_s']:.1f} | "
              f"{r['cases_per_minute']:.2f} |")
    for r in rows:
        print(f"cost with {r['workers']} worker(s): {r['cost_per_case']}")
    print(f"\nspeed-up 2 workers / 1 worker: {speedup:.2f} (same table: {same}); "
          f"load average at the end {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    result = {"patients": args.patients, "seed": args.seed, "paths": list(paths),
              "navigation": design.identity() if design else None,
              "runs": rows, "speedup_2_over_1": speedup, "same_table": same,
              "loadavg_1min_end": os.getloadavg()[0], "cpu_count": os.cpu_count()}
    RESULTS.mkdir(exist_ok=True)
    out = RESULTS / "bench_cohort.json"
    write_atomic(out, json.dumps(result, indent=2) + "\n")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Benchmark: how much of the closed loop's gain depends on what its trims really do.

One command::

    python benchmarks/bench_closed_loop_trims.py                  # 20 wires per target
    python benchmarks/bench_closed_loop_trims.py --wires 8 --jobs 2

The loop assumes a trim bends by its calibrated share of a full pinch (the shipped
profile's ASSUMED 1.5 deg level: 0.206 of a pinch) with the same share of a pinch's
scatter. The simulated wire here has a trim model of its own
(:class:`plancore.closed_loop.ExecutionModel`: ``trim_level_factor``, the true bend over
the calibrated one; ``trim_scatter_share``, the true scatter as a share of a full
pinch's), and the paper's four shapes are shaped open and closed loop on the same wires
under both execution-error models, for:

- the loop without trims (full corrective pinches only), the reference;
- trims as the loop assumes them (level x1, scatter proportional to the bend);
- the level off: x0.5, x0.75, x1.25, x1.5 of the calibrated bend;
- the scatter off: 0.5 and 1.0 of a full pinch's (1.0: as scattered as a full pinch).

Prints closed/open (mean camera-plane joint error over the four shapes, closed over
open) per model and case; writes benchmarks/results/closed_loop_trims.json.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).resolve().parent / "results"
CASES = (  # name, trims on, level factor, scatter share (None: proportional)
    ("no trims (full pinches only)", False, 1.0, None),
    ("as assumed (x1, proportional)", True, 1.0, None),
    ("level x0.5", True, 0.5, None),
    ("level x0.75", True, 0.75, None),
    ("level x1.25", True, 1.25, None),
    ("level x1.5", True, 1.5, None),
    ("scatter 0.5 of a pinch", True, 1.0, 0.5),
    ("scatter 1.0 of a pinch", True, 1.0, 1.0),
)


def tasks(n_wires: int, seed: int) -> list:
    from plancore.closed_loop import ClosedLoopOptions
    from plancore.paper_validation import PAPER_THETA_RAD
    from robot import closed_loop_options, load_profile
    from tipplan_cli.closed_loop_bench import execution_models, paper_tasks

    profile = load_profile()
    limits = profile.hardware_limits()
    models = execution_models(seed=seed)
    out = []
    for name, trims, level, scatter in CASES:
        base = ClosedLoopOptions(max_trims=ClosedLoopOptions().max_trims if trims else 0)
        opts = closed_loop_options(profile, PAPER_THETA_RAD, base) if trims else base
        ms = [dataclasses.replace(m, trim_level_factor=level, trim_scatter_share=scatter)
              for m in models]
        for t in paper_tasks(ms, limits, n_wires=n_wires, entropy=seed, camera_sigma_mm=0.05,
                             camera_mode="3d", options=opts):
            out.append((name, t))
    return out


def _run(item):
    from plancore.closed_loop import run_pair_task

    name, task = item
    r = run_pair_task(task)
    return name, r.model_name, r.label, float(r.open_plane.mean()), \
        float(r.closed_plane.mean()), float(r.trims.mean()) if r.trims is not None else 0.0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--wires", type=int, default=20, help="wires per target (default 20)")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    t0 = time.perf_counter()
    items = tasks(args.wires, args.seed)
    with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as ex:
        rows = list(ex.map(_run, items))
    table: dict[str, dict[str, dict]] = {}
    for name, model, label, o, c, trims in rows:
        e = table.setdefault(name, {}).setdefault(model, {"shapes": {}})
        e["shapes"][label] = {"open_mean_mm": o, "closed_mean_mm": c, "ratio": c / o,
                              "trims_per_wire": trims}
    models = list(next(iter(table.values())))
    for per_model in table.values():
        for e in per_model.values():
            om = np.mean([s["open_mean_mm"] for s in e["shapes"].values()])
            cm = np.mean([s["closed_mean_mm"] for s in e["shapes"].values()])
            e.update(open_mean_mm=float(om), closed_mean_mm=float(cm), ratio=float(cm / om))
    head = f"{'simulated trims':<32}" + "".join(f"{m[:22]:>24}" for m in models)
    print(f"closed/open, paper shapes ({args.wires} wires per shape, camera 0.05 mm)")
    print(head)
    print("-" * len(head))
    for name, _, _, _ in CASES:
        cells = "".join(f"{table[name][m]['ratio']:>12.2f} (Hook "
                        f"{table[name][m]['shapes']['Hook']['ratio']:.2f})" for m in models)
        print(f"{name:<32}{cells}")
    result = {"benchmark": "python benchmarks/bench_closed_loop_trims.py "
                           + " ".join(sys.argv[1:]),
              "n_wires": args.wires, "seed": args.seed, "camera_sigma_mm": 0.05,
              "cases": [{"name": n, "trims": t, "trim_level_factor": lv,
                         "trim_scatter_share": sc, "models": table[n]}
                        for n, t, lv, sc in CASES],
              "seconds": round(time.perf_counter() - t0, 1)}
    RESULTS.mkdir(parents=True, exist_ok=True)
    from plancore.fileio import write_atomic

    out = RESULTS / "closed_loop_trims.json"
    write_atomic(out, json.dumps(result, indent=1) + "\n")
    print(f"wrote {out} ({result['seconds']:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Benchmark: the seed paper's Table I reproduced by simulated open-loop execution.

One command::

    /work/.venv/bin/python benchmarks/bench_paper.py            # full run
    /work/.venv/bin/python benchmarks/bench_paper.py --wires 500 --seeds 2   # quick

Prints, in the paper's Table I format (min-max and mean per shape, overall mean, plus
RMS), the paper's table beside: the bias-only table (plan 6.89 deg on wire that bends
7.263 deg, no noise), the chord-only noise model (wire-to-wire spread from the chord,
nothing fitted) and the fitted models; the fitted sigmas, residuals, the seed-to-seed
spread of the main fit, the chord spread the fitted model implies, and the speed of the
batched simulation against plancore.execution.execute. Writes
benchmarks/results/bench_paper.json and two PNG figures there.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from plancore.execution import ExecutionNoise, execute
from plancore.fileio import write_atomic
from plancore.paper_validation import (
    FEED_SIGMA_MM,
    MEASUREMENT,
    PAPER_CHORD_SD_MM,
    PAPER_THETA_RAD,
    TABLE_SHAPES,
    bias_only_table,
    camera_plane_errors,
    chord_implied_wire_sigma,
    chord_root_theta_rad,
    fit_execution_noise,
    format_fit,
    format_table_i,
    paper_table_i,
    simulate_table,
    table_rms,
)
from plancore.plots import plot_centerlines, plot_segment_errors
from plancore.shapes import paper_shape
from plancore.types import Calibration

RESULTS = Path(__file__).resolve().parent / "results"


def _speed(n_wires: int, noise: ExecutionNoise) -> dict:
    """Batched CRN simulation vs a loop over plancore.execution.execute, same work."""
    t0 = time.perf_counter()
    simulate_table(noise, rng=np.random.default_rng(123), n_wires=n_wires)
    batched = time.perf_counter() - t0
    cal, true = Calibration(PAPER_THETA_RAD), chord_root_theta_rad()
    rng = np.random.default_rng(123)
    t0 = time.perf_counter()
    for shape in TABLE_SHAPES:
        commands = paper_shape(shape)
        pred = execute(commands, cal, ExecutionNoise(), rng).points
        for _ in range(n_wires):
            real = execute(commands, cal, noise, rng, true_theta_per_pinch_rad=true).points
            camera_plane_errors(pred, real)
    loop = time.perf_counter() - t0
    wires = n_wires * len(TABLE_SHAPES)
    return {"wires": wires, "batched_s": batched, "execute_loop_s": loop,
            "batched_us_per_wire": 1e6 * batched / wires,
            "execute_loop_us_per_wire": 1e6 * loop / wires, "speedup": loop / batched}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--wires", type=int, default=2000, help="Monte Carlo wires per shape")
    ap.add_argument("--seeds", type=int, default=5,
                    help="seeds of the main fit (seed 0 is the reported one; the others "
                         "give the fit's Monte Carlo spread)")
    ap.add_argument("--grid", type=int, default=7, help="coarse grid points per parameter")
    ap.add_argument("--out", type=Path, default=RESULTS, help="output folder")
    args = ap.parse_args(argv)
    t_start = time.perf_counter()
    paper = paper_table_i()
    wire = chord_implied_wire_sigma()
    true = chord_root_theta_rad()
    bar = tqdm(desc="MC evaluations", unit="eval", file=sys.stderr)

    def fit(seed: int, **kw):
        return fit_execution_noise(rng=np.random.default_rng(seed), n_wires=args.wires,
                                   grid_points=args.grid, progress=bar.update, **kw)

    timings = {}
    t0 = time.perf_counter()
    bias = bias_only_table()
    chord_only = simulate_table(
        ExecutionNoise(wire_theta_sigma_rad=wire.sigma_rad, feed_sigma_mm=FEED_SIGMA_MM),
        rng=np.random.default_rng(0), n_wires=args.wires, label="chord-only noise")
    t1 = time.perf_counter()
    main_fit = fit(0, label="fit A: pinch+roll, plan 6.89")
    timings["main_fit_s"] = time.perf_counter() - t1
    fits = {
        "A_pinch_roll_plan_6.89": main_fit,
        "A2_pinch_roll_plan_7.263": fit(0, plan_theta_rad=true,
                                        label="fit A2: pinch+roll, plan 7.263"),
        "B_pinch_camera_plan_6.89": fit(0, parameters=("pinch_theta_sigma_rad", MEASUREMENT),
                                        label="fit B: pinch+camera noise"),
        "S0_pinch_roll_no_wire_sigma": fit(0, wire_theta_sigma_rad=0.0,
                                           label="sens.: wire sigma 0"),
    }
    spread = [main_fit] + [fit(s, label=f"fit A seed {s}") for s in range(1, args.seeds)]
    bar.close()
    timings["tables_and_fits_s"] = time.perf_counter() - t0

    print(f"\nPaper Table I by simulation ({args.wires} wires per shape; camera-plane "
          f"errors at the n = 10 joints, mm)")
    print(f"plan theta {math.degrees(PAPER_THETA_RAD):.3f} deg (the paper's); wires bend "
          f"{math.degrees(true):.3f} deg per pinch on average (chord root at 18.7 mm)")
    print(f"wire-to-wire sigma from the chord: |dtheta/dC| * {PAPER_CHORD_SD_MM} mm = "
          f"{math.degrees(wire.sigma_rad):.3f} deg (95% CI with 2 dof: "
          f"{math.degrees(wire.sigma_ci95_rad[0]):.2f}-"
          f"{math.degrees(wire.sigma_ci95_rad[1]):.2f} deg)\n")
    columns = [("Paper (Table I)", paper), ("Bias only (no noise)", bias),
               ("Chord-only noise", chord_only), ("Fit A pinch+roll", main_fit.table)]
    print(format_table_i(columns, reference=paper))
    print()
    print(format_table_i([("Paper (Table I)", paper)]
                         + [(f.table.label.split(":")[0].replace("fit", "Fit")
                             + (" (plan 7.263)" if k.startswith("A2") else
                                " (pinch+cam)" if k.startswith("B") else
                                " (wire sd 0)" if k.startswith("S0") else ""), f.table)
                            for k, f in fits.items() if not k.startswith("A_")],
                         reference=paper))
    for key, f in fits.items():
        print(f"\n{key}:")
        print(format_fit(f))
    pinch = np.array([math.degrees(f.noise.pinch_theta_sigma_rad) for f in spread])
    roll = np.array([math.degrees(f.noise.roll_sigma_rad) for f in spread])
    resid = np.array([f.residual_rms_mm for f in spread])
    print(f"\nfit A over {len(spread)} seeds: pinch sigma {pinch.mean():.3f} +/- "
          f"{pinch.std(ddof=1) if pinch.size > 1 else 0:.3f} deg, roll sigma "
          f"{roll.mean():.2f} +/- {roll.std(ddof=1) if roll.size > 1 else 0:.2f} deg, "
          f"residual {resid.mean():.4f} +/- {resid.std(ddof=1) if resid.size > 1 else 0:.4f}"
          " mm (mean +/- sd)")
    bias_rms = table_rms(bias, paper)
    zero_rms = float(math.sqrt(np.mean(paper.vector() ** 2)))
    print(f"\nbias alone: RMS vs paper {bias_rms:.3f} mm (an all-zero table: {zero_rms:.3f} mm;"
          f" share of the paper's sum of squares explained: {1 - bias_rms**2 / zero_rms**2:.2f})"
          f"; fit A: {main_fit.residual_rms_mm:.3f} mm "
          f"({1 - main_fit.residual_rms_mm**2 / zero_rms**2:.2f})")
    c_sd = {k: float(f.table.stats["C"].chord_mm.std(ddof=1)) for k, f in fits.items()}
    print("chord sd on the C arc implied by each fitted model (paper: 0.21 mm, 95% CI "
          "0.11-1.32 mm): " + ", ".join(f"{k} {v:.2f} mm" for k, v in c_sd.items()))

    speed = _speed(min(args.wires, 250), main_fit.noise)
    total = time.perf_counter() - t_start
    print(f"\nspeed: batched CRN simulation {speed['batched_us_per_wire']:.1f} us/wire vs "
          f"plancore.execution.execute loop {speed['execute_loop_us_per_wire']:.1f} us/wire"
          f" (x{speed['speedup']:.0f}); main fit {timings['main_fit_s']:.2f} s "
          f"({main_fit.n_evaluations} evaluations of 4 x {args.wires} wires); "
          f"wall time {total:.1f} s")

    out = args.out
    figs = {
        "centerlines_png": str(plot_centerlines(main_fit.table,
                                                out / "bench_paper_centerlines.png")),
        "segment_errors_png": str(plot_segment_errors(
            main_fit.table, out / "bench_paper_segment_errors.png", reference=paper,
            bias_only=bias)),
    }
    doc = {
        "benchmark": "bench_paper",
        "paper": paper.to_dict(),
        "wire_sigma": wire.to_dict(),
        "plan_theta_deg": math.degrees(PAPER_THETA_RAD),
        "true_theta_deg": math.degrees(true),
        "n_wires": args.wires,
        "bias_only": bias.to_dict(),
        "bias_only_rms_vs_paper_mm": bias_rms,
        "all_zero_rms_vs_paper_mm": zero_rms,
        "chord_only": chord_only.to_dict(per_joint=False),
        "chord_only_rms_vs_paper_mm": table_rms(chord_only, paper),
        "fits": {k: f.to_dict(per_joint=k.startswith("A_")) for k, f in fits.items()},
        "fit_A_seed_spread": {"seeds": list(range(len(spread))),
                              "pinch_sigma_deg": pinch.tolist(),
                              "roll_sigma_deg": roll.tolist(),
                              "residual_rms_mm": resid.tolist()},
        "implied_chord_sd_mm": c_sd,
        "speed": speed,
        "timings_s": {**timings, "wall": total},
        "figures": figs,
    }
    path = write_atomic(out / "bench_paper.json", json.dumps(doc, indent=2))
    print(f"wrote {path}, {figs['centerlines_png']}, {figs['segment_errors_png']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

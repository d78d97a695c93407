"""Benchmark: exactly-once pinching over 500 seeded fault schedules.

One command::

    /work/.venv/bin/python benchmarks/bench_faults.py                 # 500 + 50 reboot
    /work/.venv/bin/python benchmarks/bench_faults.py --schedules 50  # quick

Each schedule streams one plan (the paper's five shapes with 1-3 pinches per segment,
and seeded random plans with 0-4 pinches) to the in-process virtual robot with seeded
execution noise, through a fault schedule that mixes per-byte drops, duplications and
corruptions in both directions, 1-3 cut connections right after a step executed (its
reply lost) and 1-2 host crashes (the host is restarted from the journal, as a user
re-running ``plan-tip send`` would). Checked for every schedule: the virtual robot's
pinch record equals the plan's, one for one (applied twice, skipped, out of order),
and the noisy wire equals ``plancore.execution.execute`` with the bench's generator
(so no feed or roll was repeated or lost either). A second set of schedules adds a
firmware reboot mid-job: the host must stop with the reboot error, never continue.

Baseline, same run: the same plans without faults, for the cost of the faults in host
writes and run time. Prints a table; writes benchmarks/results/bench_faults.json.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

import numpy as np
from tqdm import tqdm

import plancore
from plancore.execution import ExecutionNoise, execute
from plancore.fileio import write_atomic
from plancore.plandoc import seal
from robot import FaultSpec, Program, check_plan, compile_plan, load_profile, run_schedule

RESULTS = Path(__file__).resolve().parent / "results"
NOISE = ExecutionNoise(wire_theta_sigma_rad=0.004, pinch_theta_sigma_rad=0.003,
                       roll_sigma_rad=0.002, feed_sigma_mm=0.01)
KINDS = ("dropped_bytes", "duplicated_bytes", "corrupted_bytes", "cut_connections",
         "host_crashes", "reboots")


def _program(profile, commands: plancore.CommandSequence) -> Program:
    cal = profile.calibration()
    tip_mm = max(20.0, 2.0 * commands.n, sum(commands.feeds_mm))  # holds every feed
    doc = seal({"wire": plancore.Wire(tip_length_mm=tip_mm,
                                      n_segments=commands.n).to_dict(),
                "calibration": cal.to_dict(), "limits": profile.hardware_limits().to_dict(),
                "commands": commands.to_dict()})
    return compile_plan(check_plan(doc, profile), profile)


def plans(profile, count: int, rng: np.random.Generator) -> list[Program]:
    """The paper's shapes (pinches 1-3) and seeded random plans on the hardware grid."""
    out = [_program(profile, plancore.paper_shape(name, pinches=p))
           for name in plancore.SHAPE_NAMES for p in (1, 2, 3)]
    limits = profile.hardware_limits()
    while len(out) < count:
        n = int(rng.integers(2, 13))
        rolls = limits.quantize_roll(rng.uniform(-2 * np.pi, 2 * np.pi, n))
        counts = rng.integers(0, limits.max_pinches + 1, n)
        feeds = np.round(rng.uniform(limits.feed_min_mm, limits.feed_max_mm, n) * 320) / 320
        out.append(_program(profile, plancore.CommandSequence(tuple(rolls), tuple(counts),
                                                              tuple(feeds))))
    return out


def run(n_schedules: int, n_reboot: int, seed: int) -> dict:
    profile = load_profile()
    rng = np.random.default_rng(seed)
    progs = plans(profile, 40, rng)
    totals: Counter[str] = Counter()
    rows = {"schedules": 0, "completed": 0, "pinches_expected": 0, "pinches_applied": 0,
            "applied_twice": 0, "skipped": 0, "out_of_order": 0, "shape_mismatch": 0,
            "host_restarts": 0, "host_writes": 0, "baseline_host_writes": 0}
    t_faults = t_base = 0.0
    with tempfile.TemporaryDirectory() as tmp:
        journal = Path(tmp) / "plan.json.journal"
        for i in tqdm(range(n_schedules), desc="fault schedules", file=sys.stderr):
            s = seed * 100_000 + i
            prog = progs[i % len(progs)]
            spec = FaultSpec.random(np.random.default_rng(s), len(prog.steps))
            t0 = time.perf_counter()
            res = run_schedule(prog, spec, s, journal, noise=NOISE, window=1 + i % 4)
            t_faults += time.perf_counter() - t0
            t0 = time.perf_counter()
            base = run_schedule(prog, FaultSpec(), s, journal, noise=NOISE, window=1 + i % 4)
            t_base += time.perf_counter() - t0
            ref = execute(prog.plan.commands, prog.plan.calibration, NOISE,
                          np.random.default_rng(np.random.SeedSequence(s).spawn(4)[0]))
            rows["schedules"] += 1
            rows["completed"] += res.outcome == "completed"
            rows["pinches_expected"] += len(res.expected)
            rows["pinches_applied"] += len(res.applied)
            rows["applied_twice"] += res.applied_twice
            rows["skipped"] += res.skipped
            rows["out_of_order"] += res.out_of_order
            rows["shape_mismatch"] += not np.allclose(res.hardware.wire.shape(), ref.points,
                                                      rtol=0, atol=1e-9)
            rows["host_restarts"] += res.host_runs - 1
            rows["host_writes"] += res.host_writes
            rows["baseline_host_writes"] += base.host_writes
            totals.update(res.counts)
        reboot = {"schedules": 0, "rebooted": 0, "stopped_with_reboot_error": 0,
                  "pinches_after_reboot": 0, "applied_twice": 0, "skipped": 0,
                  "out_of_order": 0, "message_example": ""}
        for i in tqdm(range(n_reboot), desc="reboot schedules", file=sys.stderr):
            s = seed * 100_000 + 50_000 + i
            prog = progs[i % len(progs)]
            spec = FaultSpec.random(np.random.default_rng(s), len(prog.steps), reboot=True)
            res = run_schedule(prog, spec, s, journal, noise=NOISE)
            reboot["schedules"] += 1
            if res.counts["reboots"]:
                reboot["rebooted"] += 1
                stopped = res.outcome == "reboot-stopped"
                reboot["stopped_with_reboot_error"] += stopped
                if stopped and not reboot["message_example"]:
                    reboot["message_example"] = res.message
            reboot["pinches_after_reboot"] += res.pinches_after_reboot
            reboot["applied_twice"] += res.applied_twice
            reboot["skipped"] += res.skipped
            reboot["out_of_order"] += res.out_of_order
            totals.update({f"reboot_set_{k}": v for k, v in res.counts.items()})
    return {
        "command": "python benchmarks/bench_faults.py " + " ".join(sys.argv[1:]),
        "seed": seed, "noise": NOISE.to_dict(), "mixed": rows,
        "faults_injected": {k: int(totals[k]) for k in KINDS},
        "reboot": reboot,
        "reboot_set_faults": {k.removeprefix("reboot_set_"): int(v) for k, v in totals.items()
                              if k.startswith("reboot_set_")},
        "time_s": {"with_faults": t_faults, "baseline_no_faults": t_base,
                   "ratio": t_faults / t_base if t_base else None},
        "host_writes_ratio": rows["host_writes"] / max(1, rows["baseline_host_writes"]),
    }


def table(r: dict) -> str:
    m, f, b = r["mixed"], r["faults_injected"], r["reboot"]
    lines = [
        f"fault schedules run                  {m['schedules']:>10d}",
        f"  completed                          {m['completed']:>10d}",
        "faults injected by kind",
        *(f"  {k.replace('_', ' '):<34} {f[k]:>10d}" for k in KINDS if k != "reboots"),
        f"  host restarts from the journal     {m['host_restarts']:>10d}",
        f"pinches expected / applied           {m['pinches_expected']:>10d} / "
        f"{m['pinches_applied']}",
        f"pinches applied twice                {m['applied_twice']:>10d}",
        f"pinches skipped                      {m['skipped']:>10d}",
        f"records out of order                 {m['out_of_order']:>10d}",
        f"wire shapes != plancore execute      {m['shape_mismatch']:>10d}",
        f"cost of faults: host writes x{r['host_writes_ratio']:.2f}, run time "
        f"x{r['time_s']['ratio']:.2f} vs the same plans without faults "
        f"({r['time_s']['with_faults']:.1f} s vs {r['time_s']['baseline_no_faults']:.1f} s)",
        f"reboot schedules run                 {b['schedules']:>10d}",
        f"  firmware rebooted mid-job          {b['rebooted']:>10d}",
        f"  host stopped with the reboot error {b['stopped_with_reboot_error']:>10d}",
        f"  pinches applied after the reboot   {b['pinches_after_reboot']:>10d}",
        f"  applied twice / skipped            {b['applied_twice']:>10d} / {b['skipped']}",
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--schedules", type=int, default=500, help="mixed fault schedules (500)")
    p.add_argument("--reboots", type=int, default=50, help="reboot schedules (50)")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    result = run(args.schedules, args.reboots, args.seed)
    print(table(result))
    out = RESULTS / "bench_faults.json"
    write_atomic(out, json.dumps(result, indent=2) + "\n")
    print(f"wrote {out}")
    ok = (result["mixed"]["applied_twice"] == result["mixed"]["skipped"] == 0
          and result["mixed"]["completed"] == result["mixed"]["schedules"]
          and result["reboot"]["pinches_after_reboot"] == 0
          and result["reboot"]["stopped_with_reboot_error"] == result["reboot"]["rebooted"])
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())

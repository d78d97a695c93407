"""Benchmark of the inverse planner (issue 3): accuracy, baselines, exact gap, noise, speed.

One command::

    /work/.venv/bin/python benchmarks/bench_planner.py [--quick]

prints the tables and writes ``benchmarks/results/bench_planner.json``. Sections:

1. the paper's C / S / Angled / Hook / Helix round trips (n = 10, M = 3);
2. a seeded catalogue of smooth 20 mm targets the model cannot hit exactly (n = 10,
   l = 2 mm, M = 4, theta* = 7.263 deg): this planner, the relaxed optimum, baseline (a)
   the tube-bending XYZ -> LRA conversion (and its stronger variant that re-derives each
   roll from the bends executed), baseline (b) relax then naive rounding; plan times;
3. the same families at 12 mm (n = 6), where the exact mode finishes: the optimality gap;
4. round trips and count recovery of 200 seeded random command sequences (n = 10,
   M = 3) with noise sigma = 0, 0.02, 0.05, 0.1 mm on every point but the base;
5. speed: median / p95 plan time, and the relaxed stage against
   ``scipy.optimize.least_squares`` on the same objective and the same starts;
6. the reference set of issue 11 (``../shared/data/planner_reference``, 28 smooth 3D
   targets, n = 10, with best-known plans): per target the best known RMS, the first
   planner's rounding (``effort="legacy"``), the default and ``effort="thorough"``, their
   ratios to the best known and their plan times, all measured in this run. Plans are
   scored with the forward model and the best rotation about +z, as the set's README says;
7. the same set through the command line as a user runs it (``--cli``, or
   ``--reference-only --cli``, or ``--cli-only``): ``plan-tip --target pNN.csv
   --uniform-feeds --segments 10 --segment-length 2 --nominal``, each plan re-evaluated
   with an independent forward model (this file's own chain, exactly 2 mm feeds, the
   target resampled every 2 mm of its own length, the best rotation about +z) against
   reference.json's best known RMS. ``--nominal``: the planner's best fit, which is what the
   best known plans are (and plan-tip's default for a point target); with ``--cli-robust``
   section 7 passes ``--robust``: among its candidate plans the one the simulated wires
   execute best, whose model fit may be worse by design.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares
from tqdm import tqdm

from plancore import (
    SHAPE_NAMES,
    Calibration,
    HardwareLimits,
    forward_points,
    forward_points_bend_vectors,
    paper_shape,
)
from plancore.fileio import write_atomic
from plancore.planner import Planner, PlannerOptions, lra_commands
from plancore.planner._kernels import kernels_for
from plancore.planner._planner import _Run
from plancore.planner._rounding import Problem, snap_to_grid
from plancore.planner._target import prepare_target, rotation_to_z
from plancore.standard_tips import best_torque

THETA = math.radians(7.263)  # the paper's chord calibration, see docs/model.md
RESULTS = Path(__file__).resolve().parent / "results" / "bench_planner.json"
REFERENCE = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "planner_reference"
_DS = 0.05  # sampling step along the curve, mm


def _integrate(curvature: np.ndarray, torsion: np.ndarray, ds: float) -> np.ndarray:
    """Frenet-Serret integration (exact rotation per step) from tangent +z, normal -y."""
    frame = np.array([[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [-1.0, 0.0, 0.0]])  # T, N, B rows
    frame[2] = np.cross(frame[0], frame[1])
    pts = [np.zeros(3)]
    for k, t in zip(curvature, torsion, strict=True):
        # Darboux vector w = t T + k B; rotate the frame by |w| ds about it
        w = t * frame[0] + k * frame[2]
        a = float(np.linalg.norm(w)) * ds
        mid = frame[0]
        if a > 0:
            axis = w / np.linalg.norm(w)
            # midpoint tangent for second-order position accuracy
            half = _rotate(frame, axis, a / 2)[0]
            frame = _rotate(frame, axis, a)
            mid = half
        pts.append(pts[-1] + ds * mid)
    return np.array(pts)


def _rotate(frame: np.ndarray, axis: np.ndarray, angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return frame * c + np.cross(axis, frame) * s + np.outer(frame @ axis, axis) * (1 - c)


def _piecewise(pieces: list[tuple[float, float, float]]) -> np.ndarray:
    """Curve from (length mm, curvature 1/mm, torsion 1/mm) pieces."""
    k, t = [], []
    for length, kappa, tau in pieces:
        steps = max(1, round(length / _DS))
        k += [kappa] * steps
        t += [tau] * steps
    return _integrate(np.array(k), np.array(t), _DS)


def arc(radius: float, length: float) -> np.ndarray:
    return _piecewise([(length, 1.0 / radius, 0.0)])


def j_tip(straight: float, angle_deg: float, length: float) -> np.ndarray:
    rest = length - straight
    return _piecewise([(straight, 0.0, 0.0), (rest, math.radians(angle_deg) / rest, 0.0)])


def s_curve(radius: float, length: float) -> np.ndarray:
    half = length / 2
    # proximal arc one way; a torsion spike would be needed to flip the plane, so the
    # flip is a curvature sign change in the same plane
    return _piecewise([(half, 1.0 / radius, 0.0), (half, -1.0 / radius, 0.0)])


def shepherds_hook(straight: float, angle_deg: float, length: float) -> np.ndarray:
    return j_tip(straight, angle_deg, length)


def helix(radius: float, pitch: float, length: float) -> np.ndarray:
    """Helix of the given radius and pitch (mm), right-handed, turned to start along +z."""
    b = pitch / (2 * math.pi)
    speed = math.hypot(radius, b)
    t = np.arange(0.0, length / speed + 1e-12, _DS / speed)
    t = np.append(t[t < length / speed], length / speed)
    p = np.column_stack([radius * np.cos(t) - radius, radius * np.sin(t), b * t])
    tangent0 = np.array([0.0, radius, b]) / speed
    return p @ rotation_to_z(tangent0).T


def random_smooth(rng: np.random.Generator, length: float, max_curvature: float = 0.28
                  ) -> np.ndarray:
    """Smooth random 3D curve: curvature and torsion as random low-order Fourier series."""
    steps = round(length / _DS)
    s = np.arange(steps) * _DS / length
    def series(scale: float) -> np.ndarray:
        a = rng.normal(0, 1, 4)
        ph = rng.uniform(0, 2 * math.pi, 4)
        return scale * sum(a[i] * np.cos((i + 1) * math.pi * s + ph[i]) for i in range(4)) / 2
    kappa = np.clip(0.12 + series(0.08), 0.0, max_curvature)
    tau = series(0.15)
    return _integrate(kappa, tau, _DS)


def catalogue(length: float, rng: np.random.Generator, n_random: int = 8
              ) -> list[tuple[str, np.ndarray]]:
    """The named targets of the benchmark for one tip length (mm)."""
    s = length / 20.0  # scale lengths from the 20 mm design
    out: list[tuple[str, np.ndarray]] = []
    for r in (4, 6, 8, 12, 20):
        out.append((f"arc R{r}", arc(r * s, length)))
    for a in (45, 90, 135):
        out.append((f"J {a}deg", j_tip(8 * s, a, length)))
    for r in (8, 12):
        out.append((f"S R{r}", s_curve(r * s, length)))
    for a, st in ((180, 8), (200, 6)):
        out.append((f"hook {a}deg", shepherds_hook(st * s, a, length)))
    for r, c in ((2, 10), (3, 15), (4, 20), (5, 30)):
        out.append((f"helix r{r} p{c}", helix(r * s, c * s, length)))
    for i in range(n_random):
        out.append((f"random {i}", random_smooth(rng, length)))
    return out


# ---------------------------------------------------------------------------- helpers --
def rms(pred: np.ndarray, target: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum((pred[1:] - target[1:]) ** 2, axis=1))))


def lra_rms(target: np.ndarray, feeds: np.ndarray, m: int, limits: HardwareLimits,
            rederive: bool) -> float:
    """Baseline (a): LRA conversion, counts rounded, rolls on the grid (gauge as planner)."""
    rolls, counts = lra_commands(target, THETA, m, rederive=rederive)
    prob = Problem(kernels_for(feeds.size), target, feeds, THETA, m)
    snapped = snap_to_grid(prob, counts, rolls, limits.roll_step_rad, free_gauge=True,
                           max_passes=0)
    return math.sqrt(max(snapped.cost, 0.0))


def scipy_relaxed(target: np.ndarray, feeds: np.ndarray, starts: list[np.ndarray], m: int
                  ) -> tuple[float, float]:
    """The relaxed problem with scipy least_squares from the same starts: (s, RMS mm).

    Same objective (mean squared point deviation), numpy forward model, 2-point
    Jacobian, box bounds |u_kx|, |u_ky| <= M, then projection onto |u_k| <= M.
    """
    n = feeds.size
    scale = 1.0 / math.sqrt(n)

    def res(x: np.ndarray) -> np.ndarray:
        return ((forward_points_bend_vectors(x.reshape(n, 2), THETA, feeds) - target)[1:]
                .ravel() * scale)

    t0 = time.perf_counter()
    best = math.inf
    for u0 in starts:
        x0 = np.clip(np.asarray(u0, dtype=float).ravel(), -m + 1e-9, m - 1e-9)
        u = least_squares(res, x0, bounds=(-m, m)).x.reshape(n, 2)
        norm = np.hypot(u[:, 0], u[:, 1])
        u[norm > m] *= (m / norm[norm > m])[:, None]
        best = min(best, float(np.sum(res(u.ravel()) ** 2)))
    return time.perf_counter() - t0, math.sqrt(best)


def percentile(values: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(values), q))


# --------------------------------------------------------------------------- sections --
def paper_round_trips(planner: Planner) -> list[dict]:
    rows = []
    for name in SHAPE_NAMES:
        cmd = paper_shape(name)
        target = forward_points(np.array(cmd.rolls_rad), np.array(cmd.counts) * THETA,
                                np.array(cmd.feeds_mm))
        plan = planner.plan(target)
        rows.append({"shape": name, "counts_recovered": plan.counts == cmd.counts,
                     "rms_mm": plan.rms_mm, "time_s": plan.wall_time_s})
    return rows


def catalogue_section(targets: list[tuple[str, np.ndarray]], m: int, repeats: int,
                      exact: bool, desc: str) -> tuple[list[dict], list[float]]:
    limits = HardwareLimits(max_pinches=m)
    planner = Planner(Calibration(THETA), limits)
    rows, times = [], []
    for name, pts in tqdm(targets, desc=desc, file=sys.stderr, leave=False):
        plan = None
        for r in range(repeats):
            plan = planner.plan(pts, rng=np.random.default_rng(r))
            times.append(plan.wall_time_s)
        t = [plan.wall_time_s]
        target, feeds = plan.target_points_mm, np.array(plan.feeds_mm)
        row = {
            "target": name, "n": plan.n, "counts": list(plan.counts),
            "rms_mm": plan.rms_mm, "mean_mm": plan.errors.mean, "max_mm": plan.errors.max,
            "relaxed_rms_mm": plan.relaxed_rms_mm,
            "lra_rms_mm": lra_rms(target, feeds, m, limits, rederive=False),
            "lra_rederived_rms_mm": lra_rms(target, feeds, m, limits, rederive=True),
            "naive_rms_mm": plan.rounding["naive_rms_mm"],
            "naive_polished_rms_mm": plan.rounding["naive_polished_rms_mm"],
            "time_s": t[0], "ipopt_status": plan.solver.status,
        }
        if exact:
            ex = planner.plan(pts, exact=True)
            row["exact_rms_mm"] = ex.rounding["exact_objective_rms_mm"]
            row["heuristic_rms_mm"] = ex.rounding["heuristic_objective_rms_mm"]
            row["exact_time_s"] = ex.solver.stage_times_s["exact"]
            e, h = row["exact_rms_mm"], row["heuristic_rms_mm"]
            row["gap_pct"] = 100 * (h / e - 1) if e > 0 else 0.0
            row["within_1pct_or_2um"] = h <= max(1.01 * e, e + 0.002)
        rows.append(row)
    return rows, times


def speed_vs_scipy(targets: list[tuple[str, np.ndarray]], m: int) -> list[dict]:
    """Relaxed stage: compiled IPOPT vs scipy least_squares, same starts, same objective."""
    limits = HardwareLimits(max_pinches=m)
    planner = Planner(Calibration(THETA), limits)
    rows = []
    for name, pts in tqdm(targets, desc="scipy baseline", file=sys.stderr, leave=False):
        prep = prepare_target(pts, segment_length_mm=2.0, tip_length_mm=20.0, limits=limits)
        run = _Run(planner, prep, np.random.default_rng(0))
        starts = run._starts(prep.points_mm)
        t0 = time.perf_counter()
        best = math.inf
        for u0 in starts:  # every start, as scipy does (no early exit)
            sol = run.nlp.solve(u0, prep.points_mm, prep.feeds_mm, THETA, m)
            best = min(best, run._cost_u(sol.u, prep.points_mm))
        t_ipopt = time.perf_counter() - t0
        t_scipy, rms_scipy = scipy_relaxed(prep.points_mm, prep.feeds_mm, starts, m)
        rows.append({"target": name, "ipopt_s": t_ipopt, "ipopt_rms_mm": math.sqrt(best),
                     "scipy_s": t_scipy, "scipy_rms_mm": rms_scipy,
                     "ratio": t_scipy / t_ipopt})
    return rows


def noise_section(cases: int, sigmas: tuple[float, ...], joints: bool) -> list[dict]:
    """Count recovery under noise; ``joints``: the noisy points are taken as the joints
    (no arc-length resampling), else resampled as any target (default planner mode)."""
    n, m = 10, 3
    planner = Planner(Calibration(THETA), HardwareLimits(max_pinches=m))
    rng = np.random.default_rng(7)
    seqs = [(rng.uniform(-math.pi, math.pi, n), rng.integers(0, m + 1, n))
            for _ in range(cases)]
    rows = []
    for sigma in sigmas:
        noise_rng = np.random.default_rng(2024)
        same, exact_shape, times = 0, 0, []
        for rolls, counts in tqdm(seqs, desc=f"noise {sigma}", file=sys.stderr, leave=False):
            target = forward_points(rolls, counts * THETA, np.full(n, 2.0))
            if sigma > 0:
                target = target + np.vstack([np.zeros(3),
                                             noise_rng.normal(0, sigma, (n, 3))])
            plan = planner.plan(target, joints=joints)
            same += plan.counts == tuple(int(c) for c in counts)
            exact_shape += plan.rms_mm <= 1e-6
            times.append(plan.wall_time_s)
        rows.append({"sigma_mm": sigma, "joints": joints, "cases": cases,
                     "same_counts": same,
                     "rate": same / cases, "rms_le_1e-6": exact_shape,
                     "median_time_s": statistics.median(times)})
    return rows


def _best_rotation_rms(pred: np.ndarray, target: np.ndarray) -> float:
    """RMS over the joints (base excluded) after the best rotation of pred about +z."""
    a, b = pred[1:], target[1:]
    g = best_torque(pred, target)  # the 2D Procrustes angle
    c, s = math.cos(g), math.sin(g)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return float(np.sqrt(np.mean(np.sum((a @ rot.T - b) ** 2, axis=1))))


def reference_section(folder: Path, repeats: int, names: list[str] | None = None
                      ) -> list[dict]:
    """Best known vs legacy / default / thorough on the reference set, one run.

    The efforts are interleaved per target (legacy, default, thorough, repeated), so that
    load on the machine hits them alike; the time of a plan is its median over repeats.
    """
    ref = json.loads((folder / "reference.json").read_text())
    theta = math.radians(ref["theta_per_pinch_deg"])
    limits = HardwareLimits(max_pinches=ref["max_pinches"])
    efforts = ("legacy", "default", "thorough")
    planners = {e: Planner(Calibration(theta), limits, PlannerOptions(effort=e))
                for e in efforts}
    names = sorted(ref["targets"]) if names is None else names
    first = np.loadtxt(folder / f"{names[0]}.csv", delimiter=",", skiprows=1)
    for e in efforts:  # warm-up: compiled solvers and kernels
        planners[e].plan(first, segment_length_mm=ref["segment_length_mm"])
    rows = []
    for name in tqdm(names, desc="reference set", file=sys.stderr, leave=False):
        pts = np.loadtxt(folder / f"{name}.csv", delimiter=",", skiprows=1)
        best = ref["targets"][name]["rms_mm"]
        row: dict = {"target": name, "best_known_rms_mm": best,
                     "planar": bool(ref["targets"][name].get("planar", False)),
                     "best_known_counts": ref["targets"][name]["counts"]}
        times: dict[str, list[float]] = {e: [] for e in efforts}
        for _ in range(repeats):
            for e in efforts:
                plan = planners[e].plan(pts, segment_length_mm=ref["segment_length_mm"])
                times[e].append(plan.wall_time_s)
                pred = forward_points(np.array(plan.commands.rolls_rad),
                                      np.array(plan.counts, dtype=float) * theta,
                                      np.array(plan.feeds_mm))
                got = _best_rotation_rms(pred, plan.target_points_mm)
                row[f"{e}_rms_mm"] = got
                row[f"{e}_ratio"] = got / best
                row[f"{e}_counts"] = list(plan.counts)
        for e in efforts:
            row[f"{e}_time_s"] = statistics.median(times[e])
        rows.append(row)
    return rows


# ------------------------------------------------------- the set through the CLI --
def _rot(axis: int, angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    i, j = [k for k in range(3) if k != axis]
    r = np.eye(3)
    r[i, i], r[i, j], r[j, i], r[j, j] = c, -s, s, c
    return r


def independent_points(counts: list[int], rolls_rad: list[float], theta_rad: float,
                       feed_mm: float) -> np.ndarray:
    """The chain of docs/conventions.md written out here (not plancore's): bend
    ``B_k = Rz(phi_k) Rx(m_k theta) Rz(-phi_k)``, ``R_k = B_n ... B_k``, ``p_(n+1) = 0``,
    ``p_k = p_(k+1) + feed R_k e3``; (n+1, 3) mm, base first."""
    n = len(counts)
    rot = np.eye(3)
    pts = [np.zeros(3)]
    for k in range(n - 1, -1, -1):  # segment n (at the base) first
        bend = _rot(2, rolls_rad[k]) @ _rot(0, counts[k] * theta_rad) @ _rot(2, -rolls_rad[k])
        rot = rot @ bend
        pts.append(pts[-1] + feed_mm * rot[:, 2])
    return np.array(pts)


def target_every(points: np.ndarray, step_mm: float, n: int) -> np.ndarray:
    """The target polyline at arc lengths 0, step, ..., n step (linear), (n+1, 3)."""
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    q = np.minimum(np.arange(n + 1) * step_mm, s[-1])
    return np.column_stack([np.interp(q, s, points[:, k]) for k in range(3)])


def rms_best_z_rotation(pred: np.ndarray, target: np.ndarray) -> float:
    """RMS over the joints (base excluded) after the rotation of ``pred`` about +z that
    fits best (closed form: the angle of sum(a x b)_z over sum(a . b)_xy)."""
    a, b = pred[1:], target[1:]
    g = math.atan2(float(np.sum(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])),
                   float(np.sum(a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1])))
    return float(np.sqrt(np.mean(np.sum((a @ _rot(2, g).T - b) ** 2, axis=1))))


CLI_ARGS = ("--uniform-feeds", "--segments", "10", "--segment-length", "2")


def cli_reference_section(folder: Path, names: list[str] | None = None, *,
                          nominal: bool = True) -> list[dict]:
    """Every target of the set planned by ``plan-tip`` in a fresh process, as a user runs
    it, and re-evaluated independently with exactly 2 mm feeds (``nominal``: with
    ``--nominal``, the planner's best fit; else the default robust choice)."""
    ref = json.loads((folder / "reference.json").read_text())
    theta = math.radians(ref["theta_per_pinch_deg"])
    n, step = ref["segments"], ref["segment_length_mm"]
    names = sorted(ref["targets"]) if names is None else names
    repo = Path(__file__).resolve().parents[1]
    env = {**os.environ, "PYTHONPATH": str(repo)}
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench_planner_cli_") as tmp:
        for name in tqdm(names, desc="reference set (CLI)", file=sys.stderr, leave=False):
            out = Path(tmp) / name
            cmd = [sys.executable, "-m", "tipplan_cli.main", "--target",
                   str(folder / f"{name}.csv"), *CLI_ARGS,
                   *(["--nominal"] if nominal else ["--robust"]), "--out", str(out)]
            t0 = time.perf_counter()
            proc = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=repo,
                                  check=False)
            wall = time.perf_counter() - t0
            if proc.returncode != 0:
                raise RuntimeError(f"{' '.join(cmd)} failed: {proc.stderr.strip()}")
            doc = json.loads((out / "plan.json").read_text())
            c = doc["commands"]
            pts = np.loadtxt(folder / f"{name}.csv", delimiter=",", skiprows=1)
            pred = independent_points(c["counts"], c["rolls_rad"], theta, step)
            got = rms_best_z_rotation(pred, target_every(pts, step, n))
            best = ref["targets"][name]["rms_mm"]
            rows.append({"target": name, "best_known_rms_mm": best, "cli_rms_mm": got,
                         "ratio": got / best, "plan_own_rms_mm": doc["errors"]["rms_mm"],
                         "feeds_mm": c["feeds_mm"], "counts": c["counts"],
                         "wall_s": wall})
    return rows


def cli_reference_summary(rows: list[dict], nominal: bool = True) -> dict:
    ratios = [r["ratio"] for r in rows]
    feeds = {f for r in rows for f in r["feeds_mm"]}
    return {"targets": len(rows), "nominal": nominal, "median_ratio": statistics.median(ratios),
            "max_ratio": max(ratios), "worse_than_1pct": sum(x > 1.01 for x in ratios),
            "better_than_best_known": sum(x < 1 - 1e-4 for x in ratios),
            "feeds_mm": sorted(feeds),
            "max_own_vs_independent_mm": max(abs(r["plan_own_rms_mm"] - r["cli_rms_mm"])
                                             for r in rows),
            # at the goal's two decimals: the same counts and rolls as the best known
            # plan score 1.00001, the profile's theta* being 7.263 deg and the set's 7.2632
            "goal": "median ratio <= 1.00, max <= 1.03 (two decimals)",
            "goal_met": round(statistics.median(ratios), 2) <= 1.00
            and round(max(ratios), 2) <= 1.03}


def cli_reference_report(rows: list[dict], s: dict) -> str:
    parts = ["\n7. reference set through the CLI: plan-tip --target pNN.csv "
             + " ".join(CLI_ARGS) + (" --nominal" if s.get("nominal", True) else " --robust")
             + "; re-evaluated independently with exactly 2 mm feeds "
             "(RMS over the joints after the best rotation about +z, mm)"]
    parts.append(_fmt_table(
        ["target", "best known", "CLI", "ratio", "plan's own RMS", "s"],
        [[r["target"], f"{r['best_known_rms_mm']:.5f}", f"{r['cli_rms_mm']:.5f}",
          f"{r['ratio']:.4f}", f"{r['plan_own_rms_mm']:.5f}", f"{r['wall_s']:.1f}"]
         for r in rows]))
    parts.append(f"median ratio {s['median_ratio']:.4f}, max {s['max_ratio']:.4f} "
                 f"({s['goal']}: {'met' if s['goal_met'] else 'NOT met'}); "
                 f"{s['worse_than_1pct']}/{s['targets']} more than 1 % worse, "
                 f"{s['better_than_best_known']} better than the best known; feeds planned "
                 f"{', '.join(f'{f:g}' for f in s['feeds_mm'])} mm; plan's own RMS vs the "
                 f"independent one: at most {s['max_own_vs_independent_mm']:.2e} mm apart")
    return "\n".join(parts)


def reference_summary(rows: list[dict]) -> dict:
    out: dict = {"targets": len(rows)}
    for e in ("legacy", "default", "thorough"):
        ratios = [r[f"{e}_ratio"] for r in rows]
        out[e] = {"median_ratio": statistics.median(ratios), "max_ratio": max(ratios),
                  "worse_than_1pct": sum(x > 1.01 for x in ratios),
                  "better_than_best_known": sum(x < 1 - 1e-4 for x in ratios),
                  "median_time_s": statistics.median(r[f"{e}_time_s"] for r in rows),
                  "max_time_s": max(r[f"{e}_time_s"] for r in rows)}
    out["default_speed_vs_legacy"] = (out["legacy"]["median_time_s"]
                                      / out["default"]["median_time_s"])
    out["thorough_time_vs_legacy"] = (out["thorough"]["median_time_s"]
                                      / out["legacy"]["median_time_s"])
    out["best_improvement"] = sorted(
        ((r["target"], 100 * (1 - min(r["default_ratio"], r["thorough_ratio"])))
         for r in rows if min(r["default_ratio"], r["thorough_ratio"]) < 1 - 1e-4),
        key=lambda x: -x[1])
    return out


def reference_report(rows: list[dict], s: dict) -> str:
    parts = ["\n6. reference set (issue 11): n = 10, l = 2 mm, M = 4; RMS in mm over the "
             "joints after the best rotation about +z; ratio = RMS / best known"]
    parts.append(_fmt_table(
        ["target", "best known", "legacy", "ratio", "ms", "default", "ratio", "ms",
         "thorough", "ratio", "ms"],
        [[r["target"], f"{r['best_known_rms_mm']:.5f}",
          f"{r['legacy_rms_mm']:.5f}", f"{r['legacy_ratio']:.3f}",
          f"{1e3 * r['legacy_time_s']:.0f}",
          f"{r['default_rms_mm']:.5f}", f"{r['default_ratio']:.3f}",
          f"{1e3 * r['default_time_s']:.0f}",
          f"{r['thorough_rms_mm']:.5f}", f"{r['thorough_ratio']:.3f}",
          f"{1e3 * r['thorough_time_s']:.0f}"] for r in rows]))
    parts.append(_fmt_table(
        ["effort", "median ratio", "max ratio", "> 1 % worse", "beats best known",
         "median ms", "max ms"],
        [[e, f"{s[e]['median_ratio']:.4f}", f"{s[e]['max_ratio']:.4f}",
          f"{s[e]['worse_than_1pct']}/{s['targets']}",
          f"{s[e]['better_than_best_known']}", f"{1e3 * s[e]['median_time_s']:.1f}",
          f"{1e3 * s[e]['max_time_s']:.0f}"] for e in ("legacy", "default", "thorough")]))
    parts.append(f"median time legacy / default: {s['default_speed_vs_legacy']:.2f}x "
                 f"(goal >= 1); thorough / legacy: {s['thorough_time_vs_legacy']:.1f}x; "
                 "goals: default median <= 1.00, max <= 1.03; thorough max <= 1.01, "
                 "<= 2 s per plan")
    if s["best_improvement"]:
        parts.append("better than the best known: " + ", ".join(
            f"{t} by {p:.2f} %" for t, p in s["best_improvement"]))
    return "\n".join(parts)


# ------------------------------------------------------------------------------ table --
def _fmt_table(headers: list[str], rows: list[list[str]]) -> str:
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(headers)]
    line = "  ".join(h.rjust(w) for h, w in zip(headers, widths, strict=True))
    out = [line, "-" * len(line)]
    out += ["  ".join(c.rjust(w) for c, w in zip(r, widths, strict=True)) for r in rows]
    return "\n".join(out)


def report(res: dict) -> str:
    parts = []
    parts.append("1. paper shapes, round trip (n = 10, M = 3)")
    parts.append(_fmt_table(["shape", "counts", "RMS mm", "ms"], [
        [r["shape"], "same" if r["counts_recovered"] else "DIFF", f"{r['rms_mm']:.1e}",
         f"{1e3 * r['time_s']:.1f}"] for r in res["paper"]]))
    cat = res["catalogue"]
    parts.append("\n2. catalogue, 20 mm (n = 10, l = 2 mm, M = 4, theta* = 7.263 deg); "
                 "RMS in mm")
    parts.append(_fmt_table(
        ["target", "planner", "relaxed", "(a) LRA", "LRA re-der.", "(b) naive",
         "naive+pol", "/ (a)", "ms"],
        [[r["target"], f"{r['rms_mm']:.4f}", f"{r['relaxed_rms_mm']:.4f}",
          f"{r['lra_rms_mm']:.4f}", f"{r['lra_rederived_rms_mm']:.4f}",
          f"{r['naive_rms_mm']:.4f}", f"{r['naive_polished_rms_mm']:.4f}",
          f"{r['rms_mm'] / r['lra_rms_mm']:.2f}", f"{1e3 * r['time_s']:.0f}"] for r in cat]))
    s = res["summary"]
    parts.append(
        f"median RMS: planner {s['median_rms_mm']:.4f}, (a) LRA {s['median_lra_rms_mm']:.4f}"
        f" -> ratio of medians {s['median_ratio_vs_lra']:.3f} (median per-target ratio "
        f"{s['median_per_target_ratio_vs_lra']:.3f}; vs re-derived LRA "
        f"{s['median_per_target_ratio_vs_lra_rederived']:.3f}); never worse than (b): "
        f"{s['never_worse_than_b']}")
    parts.append("\n3. exact mode, 12 mm (n = 6, M = 4): objective RMS in mm")
    parts.append(_fmt_table(
        ["target", "planner", "exact", "gap %", "ok", "exact s"],
        [[r["target"], f"{r['heuristic_rms_mm']:.4f}", f"{r['exact_rms_mm']:.4f}",
          f"{r['gap_pct']:.2f}", "yes" if r["within_1pct_or_2um"] else "NO",
          f"{r['exact_time_s']:.1f}"] for r in res["exact"]]))
    parts.append(f"within 1 % or 0.002 mm of exact: {s['exact_within']} of "
                 f"{len(res['exact'])}; max gap {s['exact_max_gap_pct']:.2f} %")
    parts.append("\n4. random command sequences (n = 10, M = 3), noise on every point but "
                 "the base")
    parts.append("   (target as: 'resampled' = default arc-length resampling; 'joints' = the "
                 "noisy points taken as the joints)")
    parts.append(_fmt_table(["sigma mm", "target as", "same counts", "rate", "RMS<=1e-6",
                             "median ms"], [
        [f"{r['sigma_mm']:g}", "joints" if r["joints"] else "resampled",
         f"{r['same_counts']}/{r['cases']}", f"{100 * r['rate']:.1f}%",
         f"{r['rms_le_1e-6']}", f"{1e3 * r['median_time_s']:.1f}"] for r in res["noise"]]))
    parts.append("\n5. speed (n = 10, M = 4)")
    parts.append(f"plan time over the catalogue ({s['plan_time_runs']} runs): median "
                 f"{1e3 * s['median_plan_time_s']:.1f} ms, p95 {1e3 * s['p95_plan_time_s']:.1f}"
                 f" ms (target: median < 50 ms)")
    sp = res["scipy"]
    parts.append(_fmt_table(
        ["target", "IPOPT ms", "RMS", "scipy ms", "RMS", "scipy/IPOPT"],
        [[r["target"], f"{1e3 * r['ipopt_s']:.1f}", f"{r['ipopt_rms_mm']:.4f}",
          f"{1e3 * r['scipy_s']:.1f}", f"{r['scipy_rms_mm']:.4f}", f"{r['ratio']:.1f}"]
         for r in sp]))
    parts.append(f"relaxed stage, same starts: median time ratio scipy / IPOPT "
                 f"{s['median_scipy_ratio']:.1f}x; IPOPT RMS <= scipy RMS (+1e-6) on "
                 f"{s['ipopt_equal_or_better']} of {len(sp)}")
    return "\n".join(parts)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true",
                    help="fewer targets and cases (a smoke run, not the reported numbers)")
    ap.add_argument("--reference-only", action="store_true",
                    help="only section 6, the reference set of issue 11")
    ap.add_argument("--reference", type=Path, default=REFERENCE, metavar="DIR",
                    help="the reference set folder (default ../shared/data/"
                         "planner_reference beside the repository)")
    ap.add_argument("--cli", action="store_true",
                    help="also section 7: the reference set through plan-tip, one process "
                         "per target (with --reference-only: sections 6 and 7)")
    ap.add_argument("--cli-only", action="store_true",
                    help="only section 7")
    ap.add_argument("--cli-robust", action="store_true",
                    help="section 7 with --robust (the robust choice) instead of --nominal")
    args = ap.parse_args(argv)
    if args.cli_only:
        return _cli_main(args)
    if args.reference_only:
        return _reference_main(args)
    n_random = 3 if args.quick else 8
    cases = 20 if args.quick else 200
    repeats = 1 if args.quick else 3
    cat20 = catalogue(20.0, np.random.default_rng(2024), n_random=n_random)
    cat12 = catalogue(12.0, np.random.default_rng(7), n_random=n_random)
    if args.quick:
        cat12 = cat12[::3]
    # warm up the compiled solvers (built once per n) so that times are steady-state
    warm = Planner(Calibration(THETA), HardwareLimits(max_pinches=4))
    for _, pts in cat20[:2] + cat12[:1]:
        warm.plan(pts)
    t_start = time.perf_counter()
    res: dict = {"paper": paper_round_trips(Planner(Calibration(THETA),
                                                    HardwareLimits(max_pinches=3)))}
    res["catalogue"], times = catalogue_section(cat20, 4, repeats, False, "catalogue 20 mm")
    res["exact"], _ = catalogue_section(cat12, 4, 1, True, "exact 12 mm")
    res["noise"] = (noise_section(cases, (0.0, 0.02), joints=False)
                    + noise_section(cases, (0.02, 0.05, 0.1), joints=True))
    res["scipy"] = speed_vs_scipy(cat20, 4)
    if (args.reference / "reference.json").is_file():
        res["reference"] = reference_section(args.reference, 1 if args.quick else 3)
        res["reference_summary"] = reference_summary(res["reference"])
        if args.cli:
            res["reference_cli"] = cli_reference_section(args.reference,
                                                         nominal=not args.cli_robust)
            res["reference_cli_summary"] = cli_reference_summary(res["reference_cli"],
                                                                 not args.cli_robust)
    else:
        print(f"reference set not found at {args.reference}: section 6 skipped",
              file=sys.stderr)
    cat = res["catalogue"]
    ratios = [r["rms_mm"] / r["lra_rms_mm"] for r in cat]
    res["summary"] = {
        "median_rms_mm": statistics.median(r["rms_mm"] for r in cat),
        "median_lra_rms_mm": statistics.median(r["lra_rms_mm"] for r in cat),
        "median_ratio_vs_lra": statistics.median(r["rms_mm"] for r in cat)
        / statistics.median(r["lra_rms_mm"] for r in cat),
        "median_per_target_ratio_vs_lra": statistics.median(ratios),
        "median_per_target_ratio_vs_lra_rederived": statistics.median(
            r["rms_mm"] / r["lra_rederived_rms_mm"] for r in cat),
        "never_worse_than_b": all(r["rms_mm"] <= r["naive_rms_mm"] + 1e-12 for r in cat),
        "exact_within": sum(r["within_1pct_or_2um"] for r in res["exact"]),
        "exact_max_gap_pct": max(r["gap_pct"] for r in res["exact"]),
        "plan_time_runs": len(times),
        "median_plan_time_s": statistics.median(times),
        "p95_plan_time_s": percentile(times, 95),
        "median_scipy_ratio": statistics.median(r["ratio"] for r in res["scipy"]),
        "ipopt_equal_or_better": sum(r["ipopt_rms_mm"] <= r["scipy_rms_mm"] + 1e-6
                                     for r in res["scipy"]),
    }
    res["meta"] = {"quick": args.quick, "python": platform.python_version(),
                   "machine": platform.machine(), "cpus": os.cpu_count(),
                   "wall_time_s": time.perf_counter() - t_start,
                   "theta_per_pinch_deg": math.degrees(THETA),
                   "command": "python benchmarks/bench_planner.py"
                   + (" --quick" if args.quick else "")}
    print(report(res))
    if "reference" in res:
        print(reference_report(res["reference"], res["reference_summary"]))
    if "reference_cli" in res:
        print(cli_reference_report(res["reference_cli"], res["reference_cli_summary"]))
    write_atomic(RESULTS, json.dumps(res, indent=2, default=_json_default) + "\n")
    print(f"\nwrote {RESULTS}")
    return 0


def _reference_main(args: argparse.Namespace) -> int:
    if not (args.reference / "reference.json").is_file():
        print(f"bench_planner: no reference.json in {args.reference}; pass --reference DIR",
              file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    rows = reference_section(args.reference, 1 if args.quick else 3)
    res = {"reference": rows, "reference_summary": reference_summary(rows)}
    if args.cli:
        res["reference_cli"] = cli_reference_section(args.reference,
                                                     nominal=not args.cli_robust)
        res["reference_cli_summary"] = cli_reference_summary(res["reference_cli"],
                                                             not args.cli_robust)
    res["meta"] = {"quick": args.quick, "python": platform.python_version(),
                   "cpus": os.cpu_count(), "wall_time_s": time.perf_counter() - t0,
                   "command": "python benchmarks/bench_planner.py --reference-only"
                   + (" --quick" if args.quick else "") + (" --cli" if args.cli else "")}
    print(reference_report(rows, res["reference_summary"]))
    if "reference_cli" in res:
        print(cli_reference_report(res["reference_cli"], res["reference_cli_summary"]))
    out = RESULTS.with_name("bench_planner_reference.json")
    write_atomic(out, json.dumps(res, indent=2, default=_json_default) + "\n")
    print(f"\nwrote {out}")
    return 0


def _cli_main(args: argparse.Namespace) -> int:
    if not (args.reference / "reference.json").is_file():
        print(f"bench_planner: no reference.json in {args.reference}; pass --reference DIR "
              "(section 7 skipped)", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    rows = cli_reference_section(args.reference, nominal=not args.cli_robust)
    res = {"reference_cli": rows,
           "reference_cli_summary": cli_reference_summary(rows, not args.cli_robust),
           "meta": {"python": platform.python_version(), "cpus": os.cpu_count(),
                    "wall_time_s": time.perf_counter() - t0,
                    "command": "python benchmarks/bench_planner.py --cli-only"
                    + (" --cli-robust" if args.cli_robust else "")}}
    print(cli_reference_report(rows, res["reference_cli_summary"]))
    out = RESULTS.with_name("bench_planner_cli" + ("_robust" if args.cli_robust else "")
                            + ".json")
    write_atomic(out, json.dumps(res, indent=2, default=_json_default) + "\n")
    print(f"\nwrote {out}")
    return 0


def _json_default(o):
    if isinstance(o, np.integer | np.bool_):
        return o.item()
    if isinstance(o, np.floating):
        return float(o)
    raise TypeError(type(o).__name__)


if __name__ == "__main__":
    sys.exit(main())

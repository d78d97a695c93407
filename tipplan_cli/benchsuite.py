"""Batch benchmarks behind ``plan-tip bench``, callable from Python.

Three parts, each a plain function returning JSON-ready data:

- :func:`round_trips`: plan the model's own shapes (C, S, Angled, Hook, Helix); the
  planner should recover the commands, with error ~0;
- :func:`open_loop`: the paper's Table I by simulated open-loop execution
  (:mod:`plancore.paper_validation`): the execution-noise model fitted to the table,
  beside the paper's numbers and the bias-only table;
- :func:`anatomy_targets`: plan the tips of the phantom's named paths and of the real
  meshes' port-to-port paths, with the wall-clearance check.

Work items are top-level functions of picklable arguments so that ``map_fn`` can be a
process pool's ``map`` (``plan-tip bench --jobs N``).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from plancore import (
    Calibration,
    HardwareLimits,
    TipplanError,
    Wire,
    paper_shape,
    predict_shape,
)
from plancore.paper_validation import (
    bias_only_table,
    fit_execution_noise,
    format_fit,
    format_table_i,
    paper_table_i,
    table_rms,
)
from plancore.planner import plan_tip

MapFn = Callable[[Callable[[Any], Any], Iterable[Any]], Iterable[Any]]
ProgressFn = Callable[[int], Any]


def map_with_progress(fn: Callable[[Any], Any], items: Iterable[Any], map_fn: MapFn = map,
                      progress: ProgressFn | None = None) -> list[Any]:
    """``list(map_fn(fn, items))``, calling ``progress(1)`` as each result arrives."""
    out = []
    for r in map_fn(fn, list(items)):
        out.append(r)
        if progress is not None:
            progress(1)
    return out

ROUND_TRIP_SHAPES = ("C", "S", "Angled", "Hook", "Helix")
# every named path of the phantom, both sides: ICA to each branch, basilar to PCA
PHANTOM_PATHS = tuple(
    [f"ica{s}_{b}{s}" for s in ("", "-r")
     for b in ("pcom", "mca", "aca", "pca", "ophthalmic", "acha")]
    + ["basilar_pca", "basilar_pca-r"])
# the outlet paths of ../shared/data/meshes/cerebral_ica_tree.stl, from its inlet
TREE_OUTLET_PATHS = tuple(f"port0_port{j}" for j in range(1, 9))


def path_cases(tree: Path | None) -> list[tuple[str, Path | None, str]]:
    """(mesh label, mesh (None: the phantom), path) of the benchmarks over named paths:
    every phantom path, then cerebral_ica_tree's outlets when ``tree`` is given."""
    cases: list[tuple[str, Path | None, str]] = [("phantom", None, p) for p in PHANTOM_PATHS]
    if tree is not None:
        cases += [("cerebral_ica_tree", tree, p) for p in TREE_OUTLET_PATHS]
    return cases
# the real meshes of ../shared/data/meshes and their units (the README there says which)
REAL_MESH_UNITS = {
    "cerebral_ica_tree.stl": "mm",
    "aneurisk_c0015_artery.stl": "mm",
    "aorta_open_ends.stl": "mm",
    "carotid_bifurcation_metres.stl": "m",
}


# ---------------------------------------------------------------- model round trips --
@dataclass(frozen=True)
class _RoundTripTask:
    shape: str
    calibration: Calibration
    limits: HardwareLimits
    n: int
    pinches: int
    segment_length_mm: float


def _round_trip(task: _RoundTripTask) -> dict[str, Any]:
    commands = paper_shape(task.shape, n=task.n, pinches=task.pinches,
                           segment_length_mm=task.segment_length_mm)
    target = predict_shape(commands, task.calibration)
    plan = plan_tip(target, calibration=task.calibration, limits=task.limits,
                    segment_length_mm=task.segment_length_mm)
    e = plan.errors
    return {"shape": task.shape, "counts_planned": list(commands.counts),
            "counts_found": list(plan.counts), "same_counts": plan.counts == commands.counts,
            "min_mm": e.min, "max_mm": e.max, "mean_mm": e.mean, "rms_mm": e.rms,
            "plan_time_s": plan.wall_time_s}


def round_trips(calibration: Calibration, limits: HardwareLimits, *,
                shapes: Sequence[str] = ROUND_TRIP_SHAPES, n: int = 10, pinches: int = 1,
                segment_length_mm: float = 2.0, map_fn: MapFn = map,
                progress: ProgressFn | None = None) -> list[dict[str, Any]]:
    """Plan each paper shape's own predicted polyline; one result row per shape."""
    tasks = [_RoundTripTask(s, calibration, limits, n, pinches, segment_length_mm)
             for s in shapes]
    rows = map_with_progress(_round_trip, tasks, map_fn, progress)
    return rows


# ------------------------------------------------------------ simulated open loop ----
def _fit_seed(args: tuple[int, int, tuple[str, ...]]) -> Any:
    seed, n_wires, shapes = args
    paper = paper_table_i()
    target = replace(paper, rows={s: paper.rows[s] for s in shapes})
    return fit_execution_noise(target, rng=np.random.default_rng(seed), n_wires=n_wires,
                               shapes=list(shapes), label=f"fit seed {seed}")


def open_loop(*, seeds: Sequence[int] = (0,), n_wires: int = 1000,
              shapes: Sequence[str] = ("C", "S", "Angled", "Hook"), map_fn: MapFn = map,
              progress: ProgressFn | None = None) -> dict[str, Any]:
    """Fit the execution noise to Table I (one fit per seed) and compare with the paper.

    Returns a dict with the paper's table, the bias-only table, the first seed's fit
    (``fit``, a :class:`plancore.paper_validation.NoiseFit`), the spread of the fitted
    parameters over seeds, and the text tables.
    """
    paper = paper_table_i()
    table_shapes = tuple(s for s in shapes if s in ("C", "S", "Angled", "Hook"))
    if not table_shapes:
        raise TipplanError("bench: the open-loop part needs at least one of C, S, Angled, "
                           "Hook in --shapes")
    if set(table_shapes) != set(paper.shapes):  # compare on the shapes asked for
        paper = replace(paper, rows={s: paper.rows[s] for s in table_shapes})
    bias = bias_only_table(shapes=table_shapes)
    fits = map_with_progress(_fit_seed, [(int(s), int(n_wires), table_shapes) for s in seeds],
                             map_fn, progress)
    main = fits[0]
    pinch = np.degrees([f.noise.pinch_theta_sigma_rad for f in fits])
    roll = np.degrees([f.noise.roll_sigma_rad for f in fits])
    resid = np.array([f.residual_rms_mm for f in fits])
    text = format_table_i([("Paper (Table I)", paper), ("Bias only (no noise)", bias),
                           ("Simulated (fitted)", main.table)], reference=paper)
    return {
        "paper": paper, "bias": bias, "fit": main, "fits": fits,
        "bias_rms_vs_paper_mm": table_rms(bias, paper),
        "fit_rms_vs_paper_mm": main.residual_rms_mm,
        "seed_spread": {"seeds": [int(s) for s in seeds], "pinch_sigma_deg": pinch.tolist(),
                        "roll_sigma_deg": roll.tolist(), "residual_rms_mm": resid.tolist()},
        "table_text": text, "fit_text": format_fit(main),
        "ordering": main.table.ordering(),
    }


# --------------------------------------------------------------- anatomy targets -----
@dataclass(frozen=True)
class _AnatomyTask:
    label: str
    mesh: str | None
    path: str
    units: str
    profile_path: str | None
    calibration: Calibration
    limits: HardwareLimits
    tip_length_mm: float
    wire_diameter_mm: float


def _anatomy(task: _AnatomyTask) -> dict[str, Any]:
    import robot

    from .pipeline import plan_from_vessel

    row: dict[str, Any] = {"case": task.label, "mesh": task.mesh or "phantom (bundled)",
                           "path": task.path}
    t0 = time.perf_counter()
    try:
        result = plan_from_vessel(
            task.mesh, task.path, profile=robot.load_profile(task.profile_path),
            calibration=task.calibration, limits=task.limits,
            wire=Wire(tip_length_mm=task.tip_length_mm, diameter_mm=task.wire_diameter_mm),
            anatomy_options={"units": task.units}, progress=False)
    except TipplanError as exc:
        return {**row, "status": "refused", "reason": str(exc)}
    plan, fit = result.plan, result.fit
    e = plan.errors
    free = plan.extras.get("unconstrained", {})
    return {**row, "status": "ok", "n": plan.n, "counts": list(plan.counts),
            "feeds_mm": list(plan.feeds_mm),
            "min_mm": e.min, "max_mm": e.max, "mean_mm": e.mean, "rms_mm": e.rms,
            "relaxed_rms_mm": plan.relaxed_rms_mm,
            "min_clearance_mm": fit.min_clearance_mm, "penetrates": bool(fit.penetrates),
            "feasible": plan.feasible,
            "unconstrained_rms_mm": free.get("rms_mm"),
            "unconstrained_min_clearance_mm": free.get("min_clearance_mm"),
            "wall_time_s": time.perf_counter() - t0, "plan_time_s": plan.wall_time_s,
            "plan_cpu_s": plan.solver.cpu_time_s}


def anatomy_tasks(calibration: Calibration, limits: HardwareLimits, *,
                  profile_path: str | None = None,
                  phantom_paths: Sequence[str] = PHANTOM_PATHS,
                  meshes_dir: Path | None = None, tip_length_mm: float = 20.0,
                  wire_diameter_mm: float = 0.64) -> list[_AnatomyTask]:
    """The phantom's named paths, and inlet-to-outlet paths of each real mesh found."""
    tasks = [_AnatomyTask(f"phantom {p}", None, p, "mm", profile_path, calibration, limits,
                          tip_length_mm, wire_diameter_mm) for p in phantom_paths]
    if meshes_dir is not None and meshes_dir.is_dir():
        import anatomy

        for name, units in REAL_MESH_UNITS.items():
            mesh = meshes_dir / name
            if not mesh.is_file():
                continue
            try:
                ports = anatomy.load_vessel(mesh, units=units).ports
            except TipplanError:  # a row that says why, not a silent skip
                ports = [None, None]
            for j in range(1, len(ports)):
                tasks.append(_AnatomyTask(f"{name} port0_port{j}", str(mesh), f"port0_port{j}",
                                          units, profile_path, calibration, limits,
                                          tip_length_mm, wire_diameter_mm))
    return tasks


def anatomy_targets(tasks: Sequence[_AnatomyTask], *, map_fn: MapFn = map,
                    progress: ProgressFn | None = None) -> list[dict[str, Any]]:
    """Run anatomy tasks; one row per target (refused ones say why)."""
    rows = map_with_progress(_anatomy, tasks, map_fn, progress)
    return rows


# ------------------------------------------------------------------- text tables ----
def format_round_trips(rows: list[dict[str, Any]]) -> str:
    """Table I format: min-max and mean per shape, plus RMS and whether counts match."""
    lines = ["Shape    Error (min-max) [mm]     Average [mm]  RMS [mm]    counts  time [ms]",
             "-" * 78]
    for r in rows:
        lines.append(f"{r['shape']:<8} {r['min_mm']:.1e}-{r['max_mm']:.1e}        "
                     f"{r['mean_mm']:.1e}       {r['rms_mm']:.1e}   "
                     f"{'same' if r['same_counts'] else 'DIFFER':>6}  "
                     f"{1e3 * r['plan_time_s']:8.1f}")
    if rows:
        lines.append("-" * 78)
        lines.append(f"{'Average':<8} {'--':<24} {np.mean([r['mean_mm'] for r in rows]):.1e}")
    return "\n".join(lines)


def _f(v: float | None, width: int = 7, prec: int = 3) -> str:
    return f"{'-':>{width}}" if v is None else f"{v:{width}.{prec}f}"


def format_anatomy(rows: list[dict[str, Any]]) -> str:
    """Per path: RMS and min clearance along the whole wire without and with the lumen
    constraint, wall penetration and plan time (constrained plan)."""
    lines = [f"{'case':<44} {'n':>3} {'RMS free':>8} {'RMS lumen':>9} {'clear free':>10} "
             f"{'clear lumen':>11} {'wall':>5} {'plan s':>7} {'cpu s':>6}", "-" * 111]
    for r in rows:
        if r["status"] != "ok":
            lines.append(f"{r['case']:<44} refused: {r['reason'][:60]}")
            continue
        wall = "HIT" if r["penetrates"] else ("ok" if r.get("feasible", True) else "tight")
        lines.append(f"{r['case']:<44} {r['n']:>3} {_f(r.get('unconstrained_rms_mm'), 8)} "
                     f"{r['rms_mm']:9.3f} {_f(r.get('unconstrained_min_clearance_mm'), 10)} "
                     f"{r['min_clearance_mm']:11.3f} {wall:>5} {r['plan_time_s']:7.2f} "
                     f"{r.get('plan_cpu_s', 0.0):6.2f}")
    ok = [r for r in rows if r["status"] == "ok"]
    if ok:
        lines.append("-" * 111)
        free = [r["unconstrained_rms_mm"] for r in ok if r.get("unconstrained_rms_mm") is not None]
        lines.append(f"{'mean over ' + str(len(ok)) + ' targets':<44} {'':>3} "
                     f"{_f(float(np.mean(free)) if free else None, 8)} "
                     f"{np.mean([r['rms_mm'] for r in ok]):9.3f}")
        phantom = [r for r in ok if r["mesh"].startswith("phantom")]
        hits = sum(bool(r["penetrates"]) for r in ok)
        lines.append(f"wall penetrations: {hits} of {len(ok)}; median plan time "
                     + (f"{np.median([r['plan_time_s'] for r in phantom]):.2f} s wall, "
                        f"{np.median([r.get('plan_cpu_s', 0.0) for r in phantom]):.2f} s CPU "
                        f"on the {len(phantom)} phantom paths; " if phantom else "")
                     + f"{np.median([r['plan_time_s'] for r in ok]):.2f} s wall over all")
    return "\n".join(lines)


def theta_deg(calibration: Calibration) -> float:
    return math.degrees(calibration.theta_per_pinch_rad)

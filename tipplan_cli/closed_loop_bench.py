"""``plan-tip bench --closed-loop``: open vs closed loop on the same simulated wires.

For each execution-error model (the noise fitted to Table I, and per-wire bias with
roll backlash) and each target (the paper's four shapes, planned at its 6.89 deg and
executed on wires of the chord's 7.263 deg; anatomy targets of the phantom, planned
with the profile), the same wires are shaped open loop and closed loop
(:mod:`plancore.closed_loop`), with a simulated camera (``--camera-sigma``, mm per
point and axis). Prints Table I for both, the estimate's convergence and the re-plan
times; writes JSON and two figures.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from plancore import Calibration, HardwareLimits, TipplanError, Wire, paper_shape, predict_shape
from plancore.closed_loop import (
    ClosedLoopOptions,
    ExecutionModel,
    PairResult,
    PairTask,
    bias_backlash_model,
    fitted_model,
    run_pair_task,
)
from plancore.paper_validation import (
    PAPER_THETA_RAD,
    TABLE_SHAPES,
    chord_implied_wire_sigma,
    chord_root_theta_rad,
    fit_execution_noise,
    paper_table_i,
)

from .benchsuite import MapFn, map_with_progress

ANATOMY_PATHS = ("ica_pcom", "ica_mca")


def execution_models(*, fit_wires: int = 1000, seed: int = 0, trim_level_factor: float = 1.0,
                     trim_scatter_share: float | None = None) -> list[ExecutionModel]:
    """The Table I fit (re-fitted, seeded) and the bias-backlash alternative.

    ``trim_level_factor``, ``trim_scatter_share``: the simulated trim's own model
    (:class:`plancore.closed_loop.ExecutionModel`), the same for both.
    """
    fit = fit_execution_noise(paper_table_i(), rng=np.random.default_rng(seed),
                              n_wires=fit_wires)
    wire_sigma = chord_implied_wire_sigma().sigma_rad
    trim = {"trim_level_factor": trim_level_factor, "trim_scatter_share": trim_scatter_share}
    return [dataclasses.replace(fitted_model(fit.noise, "fitted (Table I)"), **trim),
            dataclasses.replace(bias_backlash_model(wire_sigma), **trim)]


def paper_tasks(models: Sequence[ExecutionModel], limits: HardwareLimits, *, n_wires: int,
                entropy: int, camera_sigma_mm: float, camera_mode: str,
                options: ClosedLoopOptions, shapes: Sequence[str] = TABLE_SHAPES
                ) -> list[PairTask]:
    """The paper's shapes: planned at 6.89 deg (prior sd = the chord interval half-width)."""
    half_width = chord_implied_wire_sigma().sigma_rad
    cal = Calibration(PAPER_THETA_RAD, theta_std_rad=half_width, method="manual")
    tasks = []
    for model in models:
        for s in shapes:
            cmds = paper_shape(s)
            tasks.append(PairTask(s, predict_shape(cmds, cal), cmds, cal, limits, model,
                                  chord_root_theta_rad(), n_wires, entropy, camera_sigma_mm,
                                  camera_mode, options))
    return tasks


def anatomy_tasks(models: Sequence[ExecutionModel], profile: Any, calibration: Calibration,
                  limits: HardwareLimits, *, n_wires: int, entropy: int,
                  camera_sigma_mm: float, options: ClosedLoopOptions,
                  paths: Sequence[str] = ANATOMY_PATHS) -> list[PairTask]:
    """Phantom targets planned with the profile; wires of the profile's mean bend (3D camera)."""
    from .pipeline import plan_from_vessel

    tasks = []
    for p in paths:
        try:
            res = plan_from_vessel(None, p, profile=profile, calibration=calibration,
                                   limits=limits, wire=Wire(), progress=False)
        except TipplanError as exc:
            raise TipplanError(f"bench --closed-loop: anatomy target {p}: {exc}") from None
        plan = res.plan
        for model in models:
            tasks.append(PairTask(f"phantom {p}", plan.target_points_mm, plan.commands,
                                  calibration, limits, model,
                                  calibration.theta_per_pinch_rad, n_wires, entropy,
                                  camera_sigma_mm, "3d", options))
    return tasks


def run(tasks: Sequence[PairTask], *, map_fn: MapFn = map,
        progress: Callable[[int], Any] | None = None) -> list[PairResult]:
    return map_with_progress(run_pair_task, tasks, map_fn, progress)


def format_table(results: Sequence[PairResult], model: str) -> str:
    """Table I style, open and closed loop side by side (camera plane, mm)."""
    head = (f"{'target':<20} {'open min-max':>13} {'open mean':>9}  {'closed min-max':>14} "
            f"{'closed mean':>11} {'ratio':>6} {'3D open/closed':>15} {'conv.':>6} "
            f"{'dpinch':>6} {'trims':>6}")
    lines = [f"model: {model}", head, "-" * len(head)]
    for r in results:
        s = r.summary()
        o, c = s["open_plane"], s["closed_plane"]
        lines.append(
            f"{r.label:<20} {o['min_mm']:5.2f}-{o['max_mm']:<7.2f} {o['mean_mm']:9.3f}  "
            f"{c['min_mm']:6.2f}-{c['max_mm']:<7.2f} {c['mean_mm']:11.3f} "
            f"{s['mean_ratio_plane']:6.2f} {s['open_3d']['mean_mm']:7.3f}/"
            f"{s['closed_3d']['mean_mm']:<7.3f} {100 * s['converged_half']:5.0f}% "
            f"{s['extra_pinches_per_wire']:+6.2f} {s['trims_per_wire']:6.2f}")
    paper = [r for r in results if r.label in TABLE_SHAPES]
    if paper:
        om = np.mean([r.open_plane.mean() for r in paper])
        cm = np.mean([r.closed_plane.mean() for r in paper])
        lines.append("-" * len(head))
        lines.append(f"{'paper shapes':<20} {'':>13} {om:9.3f}  {'':>14} {cm:11.3f} "
                     f"{cm / om:6.2f}")
    return "\n".join(lines)


def summary(results: Sequence[PairResult], models: Sequence[ExecutionModel]) -> dict[str, Any]:
    """JSON-ready: per model and target the paired statistics, plus the Done-when checks."""
    out: dict[str, Any] = {"models": {}}
    per_model: dict[str, list[PairResult]] = {m.name: [] for m in models}
    for r in results:
        per_model.setdefault(r.model_name, []).append(r)
    replan = np.concatenate([r.replan_s for r in results]) if results else np.zeros(1)
    cpu = np.concatenate([r.replan_cpu_s for r in results]) if results else np.zeros(1)
    for m in models:
        rs = per_model[m.name]
        paper = [r for r in rs if r.label in TABLE_SHAPES]
        entry: dict[str, Any] = {"model": m.to_dict(), "targets": [r.summary() for r in rs]}
        if paper:
            om = float(np.mean([r.open_plane.mean() for r in paper]))
            cm = float(np.mean([r.closed_plane.mean() for r in paper]))
            entry["paper_shapes"] = {
                "open_mean_mm": om, "closed_mean_mm": cm, "ratio": cm / om,
                "half_or_better": cm <= 0.5 * om,
                "max_lower_every_shape": all(
                    r.closed_plane.max(axis=1).mean() < r.open_plane.max(axis=1).mean()
                    for r in paper),
                "converged_half_min": min(r.converged_fraction() for r in paper),
                "converged_half": {r.label: r.converged_fraction() for r in paper},
                "converged_half_oracle": {r.label: r.oracle_converged_fraction()
                                          for r in paper},
            }
        out["models"][m.name] = entry
    out["replan_ms"] = {"median": 1e3 * float(np.median(replan)),
                        "p95": 1e3 * float(np.quantile(replan, 0.95)),
                        "max": 1e3 * float(replan.max()), "count": int(replan.size)}
    out["replan_cpu_ms"] = {"median": 1e3 * float(np.median(cpu)),
                            "p95": 1e3 * float(np.quantile(cpu, 0.95)),
                            "max": 1e3 * float(cpu.max())}
    return out


def run_bench(*, profile: Any, calibration: Calibration, limits: HardwareLimits,
              n_wires: int, camera_sigma_mm: float, camera_mode: str, out: Path,
              anatomy: bool = True, shapes: Sequence[str] = TABLE_SHAPES, seed: int = 0,
              trims: bool = True, map_fn: MapFn = map,
              progress: Callable[[int], Any] | None = None,
              total: Callable[[int], Any] | None = None, trim_level_factor: float = 1.0,
              trim_scatter_share: float | None = None) -> dict[str, Any]:
    """The whole closed-loop benchmark: tables, JSON-ready result and figures.

    ``trims``: the loop trims with the profile's light pinch level (when it has one);
    False = full corrective pinches only. ``trim_level_factor``, ``trim_scatter_share``:
    the simulated wire's trims (:func:`execution_models`), whatever the loop assumes.
    """
    import json

    from plancore.closed_loop_plots import plot_error_along_wire, plot_estimate_convergence
    from plancore.fileio import write_atomic
    from robot import closed_loop_options

    models = execution_models(seed=seed, trim_level_factor=trim_level_factor,
                              trim_scatter_share=trim_scatter_share)
    base = ClosedLoopOptions(max_trims=ClosedLoopOptions().max_trims if trims else 0)

    def options_for(theta_rad: float) -> ClosedLoopOptions:
        return closed_loop_options(profile, theta_rad, base) if trims else base

    options = options_for(PAPER_THETA_RAD)
    tasks = paper_tasks(models, limits, n_wires=n_wires, entropy=seed,
                        camera_sigma_mm=camera_sigma_mm, camera_mode=camera_mode,
                        options=options, shapes=shapes)
    if anatomy:
        tasks += anatomy_tasks(models, profile, calibration, limits, n_wires=n_wires,
                               entropy=seed, camera_sigma_mm=camera_sigma_mm,
                               options=options_for(calibration.theta_per_pinch_rad))
    if total is not None:
        total(len(tasks))
    results = run(tasks, map_fn=map_fn, progress=progress)
    result = summary(results, models)
    result.update({"benchmark": "plan-tip bench --closed-loop", "n_wires": n_wires,
                   "camera_sigma_mm": camera_sigma_mm, "camera_mode": camera_mode,
                   "seed": seed, "options": options.to_dict(),
                   "sim_trim": {"level_factor": trim_level_factor,
                                "scatter_share": trim_scatter_share}})
    texts, figures = [], {}
    for i, m in enumerate(models):
        rs = [r for r in results if r.model_name == m.name]
        texts.append(format_table(rs, m.name))
        slug = "fitted" if i == 0 else "bias_backlash"
        figures[f"error_along_wire_{slug}"] = str(plot_error_along_wire(
            rs, out / f"closed_loop_error_along_wire_{slug}.png",
            title=f"open vs closed loop, {m.name}, camera {camera_sigma_mm} mm"))
        figures[f"estimate_{slug}"] = str(plot_estimate_convergence(
            rs, out / f"closed_loop_estimate_{slug}.png",
            title=f"bend per pinch estimate, {m.name}"))
    result["figures"] = figures
    result["tables_text"] = texts
    write_atomic(out / "closed_loop.json", json.dumps(result, indent=2, default=float) + "\n")
    return result

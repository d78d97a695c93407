"""Open loop vs closed loop on the same simulated wires (paired), for one target.

For each wire i, one set of draws (:class:`WireDraws`) is executed twice: the plan
open loop, and the plan run by a :class:`ClosedLoopController` fed by a simulated camera
(noise ``camera_sigma_mm`` per point and axis). Errors are the paper's: at the n
joints, against the target, in the camera plane (line of sight x, Table I) and in 3D.

Per-target work is a picklable :class:`PairTask` run by the top-level
:func:`run_pair_task`, so a caller can use a process pool.
"""

from __future__ import annotations

import dataclasses
import math
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..paper_validation._camera import joint_errors
from ..types import Calibration, CommandSequence, HardwareLimits
from ._controller import (
    ClosedLoopController,
    ClosedLoopOptions,
    CycleReport,
    ImplausibleMeasurementError,
)
from ._measurement import simulate_measurement
from ._wiresim import ExecutionModel, SimWire, WireDraws, execute_open_loop


@dataclass(frozen=True)
class PairTask:
    """One target's paired Monte Carlo run (picklable).

    Attributes
    ----------
    label : str, e.g. ``"C"`` or ``"phantom ica_pcom"``
    target_mm : (n+1, 3) float, mm, target joints (plan frame, base first)
    plan : CommandSequence, the open-loop plan
    calibration : Calibration, the plan's (the loop's prior)
    limits : HardwareLimits
    model : ExecutionModel
    true_theta_rad : float, rad, population mean bend per pinch of the wires
    n_wires : int
    entropy : int, run seed
    camera_sigma_mm : float, mm
    camera_mode : str
    options : ClosedLoopOptions
    """

    label: str
    target_mm: np.ndarray
    plan: CommandSequence
    calibration: Calibration
    limits: HardwareLimits
    model: ExecutionModel
    true_theta_rad: float
    n_wires: int
    entropy: int
    camera_sigma_mm: float = 0.05
    camera_mode: str = "3d"
    options: ClosedLoopOptions = field(default_factory=ClosedLoopOptions)


@dataclass(frozen=True)
class PairResult:
    """Paired errors and the loop's traces for one target.

    Attributes
    ----------
    label : str
    open_plane, closed_plane : (N, n) float, mm, camera-plane joint errors, base to tip
    open_3d, closed_3d : (N, n) float, mm, 3D joint errors
    true_theta_rad : (N,) float, rad, each wire's bend per pinch
    theta_trace_rad, theta_sd_trace_rad : (N, n) float, rad, estimate after each segment
    sigma_trace_rad : (N, n) float, rad, posterior mean of the spread after each segment
    replan_s : (M,) float, s, wall time of every re-plan (M = frames)
    replan_cpu_s : (M,) float, s, its process CPU time
    extra_pinches : (N,) int, full pinches per wire beyond the plan's (negative: fewer)
    trims : (N,) int, trims per wire
    stopped : int, wires the plausibility check stopped (left out of the arrays)
    examples_open, examples_closed : (k, n+1, 3) float, mm, a few finished wires
    target_mm : (n+1, 3) float, mm
    prior_sd_rad : float, rad, the calibration's sd (half-width of its interval)
    model_name : str, the execution-error model
    oracle_half_rad : (N,) float, rad, the best estimate possible after n // 2 segments:
        the posterior mean from the same prior given the exact bend of every full pinch
        the loop applied by then, with the model's true spread (no camera noise)
    """

    label: str
    open_plane: np.ndarray
    closed_plane: np.ndarray
    open_3d: np.ndarray
    closed_3d: np.ndarray
    true_theta_rad: np.ndarray
    theta_trace_rad: np.ndarray
    theta_sd_trace_rad: np.ndarray
    sigma_trace_rad: np.ndarray
    replan_s: np.ndarray
    extra_pinches: np.ndarray
    examples_open: np.ndarray
    examples_closed: np.ndarray
    target_mm: np.ndarray
    prior_sd_rad: float
    model_name: str = ""
    replan_cpu_s: np.ndarray | None = None
    oracle_half_rad: np.ndarray | None = None
    trims: np.ndarray | None = None
    stopped: int = 0

    @property
    def n_wires(self) -> int:
        return int(self.open_plane.shape[0])

    def converged_fraction(self, after_segments: int | None = None,
                           tolerance_rad: float | None = None) -> float:
        """Share of wires whose estimate is within ``tolerance_rad`` (default the prior
        sd / 3) of their true bend per pinch after ``after_segments`` (default n // 2)."""
        n = self.theta_trace_rad.shape[1]
        k = (n // 2 if after_segments is None else after_segments) - 1
        tol = self.prior_sd_rad / 3 if tolerance_rad is None else tolerance_rad
        return float(np.mean(np.abs(self.theta_trace_rad[:, k] - self.true_theta_rad) <= tol))

    def oracle_converged_fraction(self, tolerance_rad: float | None = None) -> float:
        """The same share for the oracle estimate (:attr:`oracle_half_rad`): the bound."""
        if self.oracle_half_rad is None:
            return float("nan")
        tol = self.prior_sd_rad / 3 if tolerance_rad is None else tolerance_rad
        return float(np.mean(np.abs(self.oracle_half_rad - self.true_theta_rad) <= tol))

    def summary(self) -> dict[str, Any]:
        def stats(e: np.ndarray) -> dict[str, float]:
            return {"min_mm": float(e.min(axis=1).mean()),
                    "max_mm": float(e.max(axis=1).mean()), "mean_mm": float(e.mean()),
                    "rms_mm": float(np.sqrt((e**2).mean(axis=1)).mean()),
                    "worst_max_mm": float(e.max())}
        return {
            "label": self.label, "model": self.model_name, "n_wires": self.n_wires,
            "open_plane": stats(self.open_plane), "closed_plane": stats(self.closed_plane),
            "open_3d": stats(self.open_3d), "closed_3d": stats(self.closed_3d),
            "mean_ratio_plane": float(self.closed_plane.mean() / self.open_plane.mean()),
            "converged_half": self.converged_fraction(),
            "converged_half_oracle": self.oracle_converged_fraction(),
            "converged_half_95": self.converged_fraction(
                tolerance_rad=1.96 * self.prior_sd_rad / 3),
            "converged_half_95_oracle": self.oracle_converged_fraction(
                tolerance_rad=1.96 * self.prior_sd_rad / 3),
            "estimate_error_half_rms_deg": math.degrees(float(np.sqrt(np.mean(
                (self.theta_trace_rad[:, self.theta_trace_rad.shape[1] // 2 - 1]
                 - self.true_theta_rad) ** 2)))),
            "replan_ms": {"median": 1e3 * float(np.median(self.replan_s)),
                          "p95": 1e3 * float(np.quantile(self.replan_s, 0.95)),
                          "max": 1e3 * float(self.replan_s.max())},
            "replan_cpu_ms": {"median": 1e3 * float(np.median(self.replan_cpu_s)),
                              "p95": 1e3 * float(np.quantile(self.replan_cpu_s, 0.95)),
                              "max": 1e3 * float(self.replan_cpu_s.max())},
            "extra_pinches_per_wire": float(self.extra_pinches.mean()),
            "trims_per_wire": 0.0 if self.trims is None else float(self.trims.mean()),
            "stopped_by_plausibility_check": self.stopped,
            "per_joint_mean_mm": {"open_plane": self.open_plane.mean(axis=0).tolist(),
                                  "closed_plane": self.closed_plane.mean(axis=0).tolist()},
        }


def task_seed(entropy: int, label: str, model: str) -> np.random.SeedSequence:
    """The random stream of one (target, model): independent of run order."""
    return np.random.SeedSequence([int(entropy), zlib.crc32(label.encode()),
                                   zlib.crc32(model.encode())])


def run_closed_loop(wire: SimWire, controller: ClosedLoopController, camera_sigma_mm: float,
                    camera_mode: str, rng: np.random.Generator,
                    on_report: Callable[[CycleReport], None] | None = None) -> np.ndarray:
    """Shape ``wire`` under ``controller``: the finished shape (n+1, 3), material frame.

    ``on_report`` sees every cycle's report before the robot acts on it (the
    controller's state is then the one the decision was made on).
    """
    while not controller.done:
        cmd = controller.propose_segment()
        wire.feed(cmd.feed_mm)
        wire.roll_to(cmd.roll_rad)
        for _ in range(cmd.count):
            wire.pinch()
        controller.start_segment(cmd)
        report = controller.observe(simulate_measurement(wire.lab_points(), camera_sigma_mm,
                                                         camera_mode, rng))
        if on_report is not None:
            on_report(report)
        while report.wants_more:
            if report.extra_pinch:
                wire.pinch()
                controller.add_pinch()
            else:
                wire.trim(report.trim_roll_rad, controller.options.trim_theta_rad
                          / controller.prior_mean)
                controller.add_trim(report.trim_roll_rad)
            report = controller.observe(simulate_measurement(
                wire.lab_points(), camera_sigma_mm, camera_mode, rng))
            if on_report is not None:
                on_report(report)
        controller.finish_segment()
    return wire.shape()


def run_pair_task(task: PairTask) -> PairResult:
    """Run one target's paired Monte Carlo (top-level for process pools)."""
    n = task.plan.n
    slots = task.limits.max_pinches + 1
    rng = np.random.default_rng(task_seed(task.entropy, task.label, task.model.name))
    target = np.asarray(task.target_mm, dtype=float)
    n_w = task.n_wires
    out = {k: np.zeros((n_w, n)) for k in ("op", "cp", "o3", "c3", "th", "sd", "sg")}
    true = np.zeros(n_w)
    extra = np.zeros(n_w, dtype=int)
    replan: list[float] = []
    replan_cpu: list[float] = []
    ex_o, ex_c = [], []
    oracle = np.zeros(n_w)
    n_trims = np.zeros(n_w, dtype=int)
    stopped = np.zeros(n_w, dtype=bool)
    prior_sd = task.calibration.theta_std_rad or 0.1 * task.calibration.theta_per_pinch_rad
    for i in range(n_w):
        draws = WireDraws.draw(n, slots, rng)
        cam_rng = np.random.default_rng(rng.integers(0, 2**63 - 1))
        # trims from a stream of their own: the open-loop draws do not depend on them
        trim_rng = np.random.default_rng(rng.integers(0, 2**63 - 1))
        draws = dataclasses.replace(
            draws, trim_pinch=trim_rng.standard_normal((n, task.options.max_trims)),
            trim_roll=trim_rng.standard_normal((n, task.options.max_trims)))
        open_wire = SimWire(task.model, task.true_theta_rad, draws)
        shape_o = execute_open_loop(open_wire, task.plan)
        ctrl = ClosedLoopController(target, task.plan, task.calibration, task.limits,
                                    task.options)
        closed_wire = SimWire(task.model, task.true_theta_rad, draws)
        try:
            shape_c = run_closed_loop(closed_wire, ctrl, task.camera_sigma_mm,
                                      task.camera_mode, cam_rng)
        except ImplausibleMeasurementError:
            stopped[i] = True  # a false alarm of the plausibility check: reported, left out
            continue
        out["op"][i] = joint_errors(target, shape_o)
        out["cp"][i] = joint_errors(target, shape_c)
        out["o3"][i] = np.linalg.norm(shape_o[1:] - target[1:], axis=1)
        out["c3"][i] = np.linalg.norm(shape_c[1:] - target[1:], axis=1)
        true[i] = open_wire.theta_rad
        last = {}
        for rep in ctrl.reports:
            last[rep.segment] = rep
            replan.append(rep.replan_time_s)
            replan_cpu.append(rep.replan_cpu_s)
        for s in range(1, n + 1):
            out["th"][i, s - 1] = last[s].posterior.theta_mean_rad
            out["sd"][i, s - 1] = last[s].posterior.theta_sd_rad
            out["sg"][i, s - 1] = last[s].posterior.sigma_mean_rad
        n_trims[i] = len(ctrl.trims)
        extra[i] = closed_wire.pinches - n_trims[i] - sum(task.plan.counts)
        oracle[i] = oracle_estimate(
            [t for seg, t in closed_wire.full_pinches if seg < n // 2],
            task.calibration.theta_per_pinch_rad, prior_sd, task.model.pinch_theta_sigma_rad)
        if i < 5:
            ex_o.append(shape_o)
            ex_c.append(shape_c)
    keep = ~stopped
    out = {k: v[keep] for k, v in out.items()}
    return PairResult(task.label, out["op"], out["cp"], out["o3"], out["c3"], true[keep],
                      out["th"], out["sd"], out["sg"], np.array(replan), extra[keep],
                      np.array(ex_o), np.array(ex_c), target, prior_sd, task.model.name,
                      np.array(replan_cpu), oracle[keep], n_trims[keep], int(stopped.sum()))


def oracle_estimate(bends_rad: list[float], prior_mean_rad: float, prior_sd_rad: float,
                    sigma_p_rad: float) -> float:
    """Posterior mean of the wire's bend per pinch given exact pinch bends, rad.

    The conjugate normal update: prior ``N(prior_mean, prior_sd^2)``, each pinch
    ``N(theta_w, sigma_p^2)``; with ``sigma_p = 0`` one pinch tells ``theta_w`` exactly.
    """
    if not bends_rad:
        return float(prior_mean_rad)
    b = np.asarray(bends_rad, dtype=float)
    if sigma_p_rad <= 0:
        return float(b.mean())
    w0, w = 1.0 / prior_sd_rad**2, b.size / sigma_p_rad**2
    return float((w0 * prior_mean_rad + w * b.mean()) / (w0 + w))


def fitted_model(noise: Any, name: str = "fitted") -> ExecutionModel:
    """The Table I fit (a :class:`plancore.execution.ExecutionNoise`) as a model."""
    return ExecutionModel(name, noise.wire_theta_sigma_rad, noise.pinch_theta_sigma_rad,
                          noise.roll_sigma_rad, noise.feed_sigma_mm)


def bias_backlash_model(wire_theta_sigma_rad: float, *, name: str = "bias-backlash",
                        pinch_sigma_deg: float = 0.5, roll_sigma_deg: float = 2.0,
                        backlash_mean_deg: float = 10.0, backlash_sd_deg: float = 3.0,
                        feed_sigma_mm: float = 0.003) -> ExecutionModel:
    """Per-wire bias, small pinch scatter and roll backlash on direction reversals."""
    return ExecutionModel(name, wire_theta_sigma_rad, math.radians(pinch_sigma_deg),
                          math.radians(roll_sigma_deg), feed_sigma_mm,
                          math.radians(backlash_mean_deg), math.radians(backlash_sd_deg))

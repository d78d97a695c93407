"""The closed loop, one segment at a time: bend, measure, learn the wire, re-plan.

Sequence for segment k (distal first, as the robot shapes)::

    cmd = ctrl.propose_segment()      # roll and pinches of segment k from the current plan
    ctrl.start_segment(cmd)           # the robot rolls and pinches
    report = ctrl.observe(frame)      # camera frame of segments k..1
    while report.extra_pinch:         # the bend is short and one more pinch helps
        ctrl.add_pinch()              # the robot pinches segment k once more
        report = ctrl.observe(frame)
    ctrl.finish_segment()             # the robot feeds the next segment

Everything here is pure and deterministic: the controller's state is a function of the
plan, the options and the sequence of frames and decisions, so a resumed job rebuilds it
by replaying its journal (:meth:`replay`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._errors import InvalidValueError, check_finite_scalar, check_int
from ..types import Calibration, CommandSequence, HardwareLimits
from ._chain import compose
from ._measurement import Measurement
from ._posterior import SpreadPrior, WirePosterior, theta_posterior
from ._replan import ReplanResult, pinch_once, replan_remaining
from ._shapefit import FitResult, fit_bent_part


@dataclass(frozen=True)
class ClosedLoopOptions:
    """Settings of the loop.

    Attributes
    ----------
    roll_sigma_rad : float, rad, assumed scatter of each nozzle roll (the shape fit's
        prior and the re-plan's variance term)
    spread_prior : SpreadPrior, prior of the pinch-to-pinch spread sigma_p
    max_extra_pinches : int, corrective pinches allowed per segment (the segment's
        total stays within the hardware's max pinches)
    variance_weight : float, weight of the future-noise term in the re-plan (1, the
        default: expected squared error; 0 = plain least squares, which adds pinches to
        chase small errors and so adds their scatter: worse on the simulated wires). A
        corrective pinch is always charged its own full variance.
    terminal_variance : charge the re-plan with the variance of the segment bent last
        (at the base: its scatter swings the whole tip and nothing can correct it),
        weighted 1; independent of ``variance_weight``
    lm_iterations, count_rounds : effort of the re-plan
    """

    roll_sigma_rad: float = math.radians(5.0)
    spread_prior: SpreadPrior = field(default_factory=SpreadPrior)
    max_extra_pinches: int = 2
    variance_weight: float = 1.0
    terminal_variance: bool = False
    lm_iterations: int = 12
    count_rounds: int = 4

    def __post_init__(self) -> None:
        check_finite_scalar("roll_sigma_rad", self.roll_sigma_rad, low=0, low_open=True)
        check_int("max_extra_pinches", self.max_extra_pinches, low=0)
        check_finite_scalar("variance_weight", self.variance_weight, low=0)

    def to_dict(self) -> dict[str, Any]:
        return {"roll_sigma_deg": math.degrees(self.roll_sigma_rad),
                "spread_prior_median_deg": math.degrees(self.spread_prior.median_rad),
                "spread_prior_log_sd": self.spread_prior.log_sd,
                "max_extra_pinches": self.max_extra_pinches,
                "variance_weight": self.variance_weight,
                "terminal_variance": self.terminal_variance}


@dataclass(frozen=True)
class SegmentCommand:
    """What the robot does for segment k: roll, then pinches (feed done before)."""

    segment: int
    roll_rad: float
    count: int
    feed_mm: float

    def to_dict(self) -> dict[str, Any]:
        return {"segment": self.segment, "roll_rad": self.roll_rad,
                "roll_deg": math.degrees(self.roll_rad), "count": self.count,
                "feed_mm": self.feed_mm}


@dataclass(frozen=True)
class CycleReport:
    """The loop's state after one camera frame.

    Attributes
    ----------
    segment : int, k (segments k..1 are bent)
    pinches_on_segment : int, pinches applied to segment k so far
    posterior : WirePosterior, this wire's bend per pinch and spread
    measured_bend_rad : float, rad, fitted total bend of segment k
    fit_rms : float, RMS normalised camera residual of the shape fit
    extra_pinch : bool, the loop asks for one more pinch on segment k
    remaining : CommandSequence or None, re-planned segments k+1..n (None after n)
    predicted_mm : (n+1, 3) float, mm, finished tip predicted from here
    predicted_rms_mm : float, mm, its RMS joint error to the target
    expected_rms_mm : float, mm, with the future noise (sqrt of expected mean square)
    replan_time_s, fit_time_s : float, s, wall time
    replan_cpu_s : float, s, process CPU time of the re-plan (load-independent)
    """

    segment: int
    pinches_on_segment: int
    posterior: WirePosterior
    measured_bend_rad: float
    fit_rms: float
    extra_pinch: bool
    remaining: CommandSequence | None
    predicted_mm: np.ndarray
    predicted_rms_mm: float
    expected_rms_mm: float
    replan_time_s: float
    fit_time_s: float
    replan_cpu_s: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        return {"segment": self.segment, "pinches_on_segment": self.pinches_on_segment,
                "estimate": self.posterior.to_dict(),
                "measured_bend_deg": math.degrees(self.measured_bend_rad),
                "fit_rms": self.fit_rms, "extra_pinch": self.extra_pinch,
                "remaining": None if self.remaining is None else {
                    "rolls_deg": list(self.remaining.rolls_deg),
                    "counts": list(self.remaining.counts)},
                "predicted_rms_mm": self.predicted_rms_mm,
                "expected_rms_mm": self.expected_rms_mm,
                "replan_ms": 1e3 * self.replan_time_s, "replan_cpu_ms": 1e3 * self.replan_cpu_s,
                "fit_ms": 1e3 * self.fit_time_s}


class ClosedLoopController:
    """Closed-loop shaping of one wire (see module docstring).

    Parameters
    ----------
    target_mm : (n+1, 3) float, mm, target joints in the plan's material frame, base first
    plan : CommandSequence, the open-loop plan (warm start and feeds)
    calibration : Calibration, the prior: theta* and its sd (``theta_std_rad``; 0 is
        replaced by 10 % of theta*)
    limits : HardwareLimits, max pinches and the roll grid
    options : ClosedLoopOptions
    """

    def __init__(self, target_mm: np.ndarray, plan: CommandSequence, calibration: Calibration,
                 limits: HardwareLimits, options: ClosedLoopOptions | None = None) -> None:
        tgt = np.asarray(target_mm, dtype=float)
        if tgt.shape != (plan.n + 1, 3) or not np.all(np.isfinite(tgt)):
            raise InvalidValueError(f"target: expected ({plan.n + 1}, 3) finite joints in mm "
                                    f"for an {plan.n}-segment plan, got {tgt.shape}")
        self.target = tgt
        self.n = plan.n
        self.feeds = np.asarray(plan.feeds_mm, dtype=float)
        self.rolls = np.asarray(plan.rolls_rad, dtype=float).copy()
        self.counts = np.asarray(plan.counts, dtype=int).copy()
        self.calibration = calibration
        self.limits = limits
        self.options = options or ClosedLoopOptions()
        self.prior_mean = calibration.theta_per_pinch_rad
        self.prior_sd = calibration.theta_std_rad or 0.1 * calibration.theta_per_pinch_rad
        self.k = 0  # segments finished
        self.active: SegmentCommand | None = None
        self.group_segments: list[int] = []
        self.group_counts: list[int] = []
        self.frames: list[tuple[Measurement, int]] = []
        self.extra_on_active = 0
        self.awaiting_frame = False
        self.fit: FitResult | None = None
        self.posterior: WirePosterior = theta_posterior(
            np.zeros(0), np.zeros((0, 0)), np.zeros(0), prior_mean_rad=self.prior_mean,
            prior_sd_rad=self.prior_sd, spread=self.options.spread_prior)
        self.reports: list[CycleReport] = []
        self.distal = np.zeros((1, 3))

    # ---------------------------------------------------------------- protocol --
    @property
    def done(self) -> bool:
        return self.k >= self.n

    @property
    def theta_rad(self) -> float:
        return self.posterior.theta_mean_rad

    def executed(self) -> CommandSequence:
        """Rolls and total pinches of the segments bent so far (with corrections)."""
        k = self.k + (1 if self.active is not None else 0)
        return CommandSequence(tuple(self.rolls[:k]), tuple(int(c) for c in self.counts[:k]),
                               tuple(self.feeds[:k]))

    def propose_segment(self) -> SegmentCommand:
        if self.done:
            raise InvalidValueError("closed loop: every segment is bent")
        if self.active is not None:
            raise InvalidValueError(f"closed loop: segment {self.active.segment} is not "
                                    "finished")
        k = self.k
        return SegmentCommand(k + 1, float(self.rolls[k]), int(self.counts[k]),
                              float(self.feeds[k]))

    def start_segment(self, cmd: SegmentCommand) -> None:
        """The robot rolls segment ``cmd.segment`` and applies ``cmd.count`` pinches."""
        if self.active is not None or cmd.segment != self.k + 1:
            raise InvalidValueError(f"closed loop: expected segment {self.k + 1}, got "
                                    f"{cmd.segment}")
        check_int("count", cmd.count, low=0, high=self.limits.max_pinches)
        self.active = cmd
        self.rolls[self.k] = cmd.roll_rad
        self.counts[self.k] = cmd.count
        if cmd.count > 0:
            self.group_segments.append(self.k)
            self.group_counts.append(cmd.count)
        self.extra_on_active = 0
        self.awaiting_frame = True

    def add_pinch(self) -> None:
        """The robot applied one corrective pinch to the active segment."""
        if self.active is None or self.awaiting_frame:
            raise InvalidValueError("closed loop: a corrective pinch needs a measured, "
                                    "active segment")
        self.counts[self.k] += 1
        self.group_segments.append(self.k)
        self.group_counts.append(1)
        self.extra_on_active += 1
        self.awaiting_frame = True

    def finish_segment(self) -> None:
        if self.active is None or self.awaiting_frame:
            raise InvalidValueError("closed loop: the active segment has not been measured")
        self.active = None
        self.k += 1

    # ---------------------------------------------------------------- estimate --
    def observe(self, frame: Measurement) -> CycleReport:
        """Take the camera frame of segments k..1, update the estimate, re-plan."""
        if self.active is None or not self.awaiting_frame:
            raise InvalidValueError("closed loop: no segment is waiting for a camera frame")
        j = self.k + 1
        if frame.segments_bent != j:
            raise InvalidValueError(f"camera frame: expected the {j} joints of segments "
                                    f"{j}..1, got {frame.segments_bent}")
        t0 = time.perf_counter()
        self.frames.append((frame, len(self.group_segments)))
        x0 = self._warm_start(j)
        fit = fit_bent_part(self.frames, np.array(self.group_segments, dtype=int),
                            self.rolls[:j], self.feeds[:j],
                            roll_sigma_rad=self.options.roll_sigma_rad, x0=x0)
        self.fit = fit
        self.distal = fit.distal_mm
        self.posterior = theta_posterior(
            fit.group_bends_rad, fit.group_cov, np.array(self.group_counts),
            prior_mean_rad=self.prior_mean, prior_sd_rad=self.prior_sd,
            spread=self.options.spread_prior)
        t_fit = time.perf_counter() - t0
        self.awaiting_frame = False
        t1, c1 = time.perf_counter(), time.process_time()
        plan_a = self._replan(fit.distal_mm)
        extra = False
        if self._may_add_pinch(fit):
            theta = self.theta_rad
            distal_b = pinch_once(fit.distal_mm, fit.rolls_rad[j - 1], theta)
            plan_b = self._replan(distal_b)
            var_b = self._extra_pinch_variance(plan_b, fit.distal_mm, fit.rolls_rad[j - 1])
            if plan_b.expected_mm2 * 1 + var_b < plan_a.expected_mm2:
                extra = True
        chosen = plan_a
        if not extra:
            self.rolls[j:] = plan_a.rolls_rad
            self.counts[j:] = plan_a.counts
        t_replan, c_replan = time.perf_counter() - t1, time.process_time() - c1
        remaining = None
        if j < self.n:
            remaining = CommandSequence(tuple(chosen.rolls_rad),
                                        tuple(int(c) for c in chosen.counts),
                                        tuple(self.feeds[j:]))
        npts = self.n
        report = CycleReport(
            segment=j, pinches_on_segment=int(self.counts[self.k]), posterior=self.posterior,
            measured_bend_rad=float(fit.bends_rad[j - 1]), fit_rms=fit.rms_residual,
            extra_pinch=extra, remaining=remaining, predicted_mm=chosen.predicted_mm,
            predicted_rms_mm=math.sqrt(chosen.cost_mm2 / npts),
            expected_rms_mm=math.sqrt(chosen.expected_mm2 / npts),
            replan_time_s=t_replan, fit_time_s=t_fit, replan_cpu_s=c_replan)
        self.reports.append(report)
        return report

    def _warm_start(self, j: int) -> np.ndarray:
        n_g = len(self.group_segments)
        theta = self.theta_rad
        groups = np.array([c * theta for c in self.group_counts], dtype=float)
        rolls = self.rolls[:j].copy()
        if self.fit is not None:
            old_g = self.fit.group_bends_rad
            groups[:old_g.size] = old_g
            rolls[:self.fit.rolls_rad.size] = self.fit.rolls_rad
        return np.concatenate([groups[:n_g], rolls])

    def _may_add_pinch(self, fit: FitResult) -> bool:
        j = self.k + 1
        planned = int(self.counts[self.k]) - self.extra_on_active
        return (planned > 0 and self.extra_on_active < self.options.max_extra_pinches
                and self.counts[self.k] < self.limits.max_pinches
                and fit.bends_rad[j - 1] < planned * self.theta_rad)

    def _replan(self, distal: np.ndarray) -> ReplanResult:
        j = self.k + 1
        w = math.sqrt(self.options.variance_weight)
        last = self.options.terminal_variance and self.options.variance_weight == 0
        if last:
            w = 1.0
        return replan_remaining(
            self.target, distal, self.feeds[j:], self.rolls[j:], self.counts[j:],
            theta_rad=self.theta_rad, max_pinches=self.limits.max_pinches,
            sigma_p_rad=w * self.posterior.sigma_mean_rad,
            sigma_r_rad=w * self.options.roll_sigma_rad,
            roll_step_rad=self.limits.roll_step_rad, lm_iterations=self.options.lm_iterations,
            max_rounds=self.options.count_rounds, last_only=last)

    def _extra_pinch_variance(self, plan: ReplanResult, distal: np.ndarray,
                              roll: float) -> float:
        """Variance the corrective pinch's own scatter adds to the finished joints, mm^2."""
        sig = self.posterior.sigma_mean_rad
        if sig == 0:
            return 0.0
        j = self.k + 1
        h = 1e-6
        bends = plan.counts[None] * self.theta_rad
        a = compose(plan.rolls_rad[None], bends, self.feeds[j:],
                    pinch_once(distal, roll, self.theta_rad))
        b = compose(plan.rolls_rad[None], bends, self.feeds[j:],
                    pinch_once(distal, roll, self.theta_rad + h))
        return float(sig * sig * np.sum(((b - a) / h) ** 2))

    # ---------------------------------------------------------------- replay ----
    def replay(self, events: list[dict[str, Any]]) -> None:
        """Rebuild the state from journalled events (see :meth:`event_log`).

        Each event is ``{"kind": "segment", "command": {...}}``,
        ``{"kind": "frame", "measurement": {...}}``, ``{"kind": "pinch"}`` or
        ``{"kind": "finish"}``, in the order they happened.
        """
        for ev in events:
            kind = ev.get("kind")
            if kind == "segment":
                c = ev["command"]
                self.start_segment(SegmentCommand(int(c["segment"]), float(c["roll_rad"]),
                                                  int(c["count"]), float(c["feed_mm"])))
            elif kind == "frame":
                self.observe(Measurement.from_dict(ev["measurement"]))
            elif kind == "pinch":
                self.add_pinch()
            elif kind == "finish":
                self.finish_segment()
            else:
                raise InvalidValueError(f"closed-loop journal: unknown event {kind!r}")

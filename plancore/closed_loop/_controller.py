"""The closed loop, one segment at a time: bend, measure, learn the wire, re-plan.

Sequence for segment k (distal first, as the robot shapes)::

    cmd = ctrl.propose_segment()      # roll and pinches of segment k from the current plan
    ctrl.start_segment(cmd)           # the robot rolls and pinches
    report = ctrl.observe(frame)      # camera frame of segments k..1
    while report.wants_more:
        if report.extra_pinch:        # the bend is short and one more pinch helps
            ctrl.add_pinch()          # the robot pinches segment k once more
        else:                         # a trim: a light pinch at its own roll
            ctrl.add_trim(report.trim_roll_rad)
        report = ctrl.observe(frame)
    ctrl.finish_segment()             # the robot feeds the next segment

A *trim* is a pinch at the profile's light pinch level (``trim_theta_rad``, a fraction
of a full pinch) after rolling the nozzle to a roll of its own, on the segment just
bent: it turns the segment's bend vector by a small amount in a chosen direction, so it
can correct both a bend that came out short and one whose plane is off (a roll error).
It never takes bend back: its roll is within ``trim_window_rad`` of the segment's
measured bend direction (a pinch at phi + 180 deg would unbend the wire).

Everything here is pure and deterministic: the controller's state is a function of the
plan, the options and the sequence of frames and decisions, so a resumed job rebuilds it
by replaying its journal (:meth:`replay`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._errors import InvalidValueError, check_finite_scalar, check_int
from ..types import Calibration, CommandSequence, HardwareLimits
from ._chain import compose
from ._gate import GateResult, Option, gate, sigma_points
from ._measurement import Measurement
from ._plausible import (
    ImplausibleMeasurementError,
    check_fit,
    check_frame_noise,
    check_mean_bend,
    sigma_ceiling_mm,
)
from ._posterior import SpreadPrior, WirePosterior, theta_posterior
from ._replan import ReplanResult, pinch_once, replan_remaining
from ._shapefit import FitResult, fit_bent_part
from ._trim import TrimChoice, best_trim_choice, trim_rolls

__all__ = ["ClosedLoopController", "ClosedLoopOptions", "CycleReport",
           "ImplausibleMeasurementError", "SegmentCommand"]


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
    trim_theta_rad : float, rad, bend of one pinch at the light (trim) pinch level as
        calibrated; 0 (the default) = no trims. Its value on this wire is taken as
        ``trim_theta_rad * theta_w / theta*`` (the wire's estimate scales both levels) and
        its scatter as the spread scaled the same way
    max_trims : int, trims allowed per segment
    trim_window_rad : float, rad, a trim's roll is within this of the segment's
        measured bend direction (at most 90 deg: never against the bend)
    trim_last_bend : bend the last segment the plan bends one full pinch short and
        complete it with trims, when ``max_trims`` trims reach 1.2 full pinches (nothing
        after it can correct it; see :meth:`ClosedLoopController._approach_from_below`)
    trim_every_segment : trims may correct any bent segment (False: only the one
        approached from below)
    max_fit_rms : float, the shape fit's RMS normalised camera residual above which the
        frames cannot be of this wire (wrong units, segment lengths or camera axes)
    plausible_bend_range : (low, high), the mean measured bend of the full pinches so far
        (at least 3), as a share of the calibrated bend per pinch, outside which the
        wire cannot be doing what the pinches do (slipping, open jaws, a camera that does
        not see the wire)
    act_z : float, the no-harm gate (:mod:`._gate`): an action (re-plan, corrective pinch,
        trim) other than going on as planned is taken only when its expected gain exceeds
        ``act_z`` standard deviations of that gain under the fit's and the estimate's
        uncertainty; 0 = always take the best-looking one (no gate)
    deficit_only : a re-plan or a corrective pinch must also gain that much in the
        deterministic part of the expected error (what the frames show), not only in
        the future noise the loop assumes
    camera_sigma_mm : float or None, mm, the noise the camera is known to have (the
        host's ``--camera-sigma``); a frame stating a noise outside ``camera_sigma_range``
        times it is refused. None: only the wire's own ceiling applies (:mod:`._plausible`)
    camera_sigma_range : (low, high) factors of ``camera_sigma_mm``
    max_scale_error, scale_z : the frames' common scale (fitted against the known
        segment lengths) may be off by at most ``max_scale_error`` or ``scale_z``
        standard deviations, whichever is larger
    """

    roll_sigma_rad: float = math.radians(5.0)
    spread_prior: SpreadPrior = field(default_factory=SpreadPrior)
    max_extra_pinches: int = 2
    variance_weight: float = 1.0
    terminal_variance: bool = False
    lm_iterations: int = 12
    count_rounds: int = 4
    trim_theta_rad: float = 0.0
    max_trims: int = 7
    trim_last_bend: bool = True
    trim_every_segment: bool = True
    max_fit_rms: float = 6.0
    plausible_bend_range: tuple[float, float] = (0.25, 4.0)
    trim_window_rad: float = math.radians(90.0)
    act_z: float = 1.0
    deficit_only: bool = True
    camera_sigma_mm: float | None = None
    camera_sigma_range: tuple[float, float] = (0.2, 5.0)
    max_scale_error: float = 0.02
    scale_z: float = 5.0

    def __post_init__(self) -> None:
        check_finite_scalar("roll_sigma_rad", self.roll_sigma_rad, low=0, low_open=True)
        check_int("max_extra_pinches", self.max_extra_pinches, low=0)
        check_finite_scalar("variance_weight", self.variance_weight, low=0)
        check_finite_scalar("trim_theta_rad", self.trim_theta_rad, low=0)
        check_int("max_trims", self.max_trims, low=0)
        check_finite_scalar("trim_window_rad", self.trim_window_rad, low=0,
                            high=math.pi / 2)
        check_finite_scalar("max_fit_rms", self.max_fit_rms, low=0, low_open=True)
        low, high = self.plausible_bend_range
        if not 0 <= low < 1 < high:
            raise InvalidValueError(f"plausible_bend_range = {self.plausible_bend_range!r}: "
                                    "expected (low, high) with 0 <= low < 1 < high")
        if self.camera_sigma_mm is not None:
            check_finite_scalar("camera_sigma_mm", self.camera_sigma_mm, low=0, low_open=True)
        low, high = self.camera_sigma_range
        if not 0 < low <= 1 <= high:
            raise InvalidValueError(f"camera_sigma_range = {self.camera_sigma_range!r}: "
                                    "expected (low, high) with 0 < low <= 1 <= high")
        check_finite_scalar("act_z", self.act_z, low=0)
        check_finite_scalar("max_scale_error", self.max_scale_error, low=0, low_open=True)
        check_finite_scalar("scale_z", self.scale_z, low=0, low_open=True)

    def to_dict(self) -> dict[str, Any]:
        return {"roll_sigma_deg": math.degrees(self.roll_sigma_rad),
                "spread_prior_median_deg": math.degrees(self.spread_prior.median_rad),
                "spread_prior_log_sd": self.spread_prior.log_sd,
                "max_extra_pinches": self.max_extra_pinches,
                "variance_weight": self.variance_weight,
                "terminal_variance": self.terminal_variance,
                "trim_theta_deg": math.degrees(self.trim_theta_rad),
                "max_trims": self.max_trims, "trim_last_bend": self.trim_last_bend,
                "trim_every_segment": self.trim_every_segment,
                "trim_window_deg": math.degrees(self.trim_window_rad),
                "max_fit_rms": self.max_fit_rms,
                "plausible_bend_range": list(self.plausible_bend_range),
                "camera_sigma_mm": self.camera_sigma_mm,
                "camera_sigma_range": list(self.camera_sigma_range),
                "max_scale_error": self.max_scale_error, "scale_z": self.scale_z,
                "act_z": self.act_z, "deficit_only": self.deficit_only}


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
    pinches_on_segment : int, full pinches applied to segment k so far
    posterior : WirePosterior, this wire's bend per pinch and spread
    measured_bend_rad : float, rad, fitted total bend of segment k
    fit_rms : float, RMS normalised camera residual of the shape fit
    extra_pinch : bool, the loop asks for one more (full) pinch on segment k
    trim_roll_rad : float or None, rad, the loop asks for a trim at this nozzle roll
    trims_on_segment : int, trims applied to segment k so far
    from_below : bool, segment k is approached from below (bent one full pinch short
        of its plan, trims finish it)
    remaining : CommandSequence or None, re-planned segments k+1..n (None after n)
    predicted_mm : (n+1, 3) float, mm, finished tip predicted from here
    predicted_rms_mm : float, mm, its RMS joint error to the target
    expected_rms_mm : float, mm, with the future noise (sqrt of expected mean square)
    replan_time_s, fit_time_s : float, s, wall time
    replan_cpu_s : float, s, process CPU time of the re-plan (load-independent)
    held : bool, the no-harm gate held the loop to the plan: the best-looking action
        (``best``) gains ``gain_mm2`` within ``act_z`` x ``gain_sd_mm2`` (the noise)
    best : str, the best-looking option: finish, replan, pinch or trim
    gain_mm2, gain_sd_mm2 : float, mm^2, its expected gain over going on as planned, sd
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
    trim_roll_rad: float | None = None
    trims_on_segment: int = 0
    from_below: bool = False
    held: bool = False
    best: str = "finish"
    gain_mm2: float = 0.0
    gain_sd_mm2: float = 0.0

    @property
    def wants_more(self) -> bool:
        """The loop asks for a corrective pinch or a trim on segment k."""
        return self.extra_pinch or self.trim_roll_rad is not None

    def to_dict(self) -> dict[str, Any]:
        return {"segment": self.segment, "pinches_on_segment": self.pinches_on_segment,
                "trims_on_segment": self.trims_on_segment, "from_below": self.from_below,
                "estimate": self.posterior.to_dict(),
                "measured_bend_deg": math.degrees(self.measured_bend_rad),
                "fit_rms": self.fit_rms, "extra_pinch": self.extra_pinch,
                "trim_roll_deg": (None if self.trim_roll_rad is None
                                  else math.degrees(self.trim_roll_rad)),
                "remaining": None if self.remaining is None else {
                    "rolls_deg": list(self.remaining.rolls_deg),
                    "counts": list(self.remaining.counts)},
                "predicted_rms_mm": self.predicted_rms_mm,
                "expected_rms_mm": self.expected_rms_mm,
                "held": self.held, "best": self.best, "gain_mm2": self.gain_mm2,
                "gain_sd_mm2": self.gain_sd_mm2,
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
        # units: a segment's own roll and pinches, or a trim (see the module docstring)
        self.unit_rolls: list[float] = []
        self.unit_feeds: list[float] = []
        self.unit_joint: list[bool] = []
        self.active_unit = -1
        self.group_units: list[int] = []
        self.group_counts: list[int] = []
        self.group_full: list[bool] = []
        self.frames: list[tuple[Measurement, int, int]] = []
        self.extra_on_active = 0
        self.trims_on_active = 0
        self.from_below = False
        self.trims: list[tuple[int, float]] = []  # (segment, commanded roll), all so far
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
        """Rolls and total full pinches of the segments bent so far (with corrective
        pinches; the trims are in :attr:`trims`)."""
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
        count = int(self.counts[k])
        if self._approach_from_below(k):
            count -= 1  # the trims complete it, measured after each
        return SegmentCommand(k + 1, float(self.rolls[k]), count, float(self.feeds[k]))

    def _approach_from_below(self, k: int) -> bool:
        """Bend segment k one full pinch short and complete it with trims?

        Done for the last segment the plan bends: nothing bent after it can correct its
        scatter (it swings everything distal to it), and a trim cannot take bend back,
        so the loop approaches its bend from below in light, measured steps.
        """
        o = self.options
        return (o.trim_theta_rad > 0 and o.trim_last_bend and int(self.counts[k]) > 0
                and not np.any(self.counts[k + 1:] > 0)
                and o.max_trims * self.trim_theta_rad >= 1.2 * self.theta_rad)

    def start_segment(self, cmd: SegmentCommand) -> None:
        """The robot rolls segment ``cmd.segment`` and applies ``cmd.count`` pinches."""
        if self.active is not None or cmd.segment != self.k + 1:
            raise InvalidValueError(f"closed loop: expected segment {self.k + 1}, got "
                                    f"{cmd.segment}")
        check_int("count", cmd.count, low=0, high=self.limits.max_pinches)
        self.from_below = cmd.count < int(self.counts[self.k])
        self.active = cmd
        self.rolls[self.k] = cmd.roll_rad
        self.counts[self.k] = cmd.count
        self._add_unit(cmd.roll_rad, float(self.feeds[self.k]), joint=True)
        self.active_unit = len(self.unit_rolls) - 1
        if cmd.count > 0:
            self._add_group(cmd.count, full=True)
        self.extra_on_active = 0
        self.trims_on_active = 0
        self.awaiting_frame = True

    def _add_unit(self, roll: float, feed: float, *, joint: bool) -> None:
        self.unit_rolls.append(float(roll))
        self.unit_feeds.append(feed)
        self.unit_joint.append(joint)

    def _add_group(self, count: int, *, full: bool) -> None:
        self.group_units.append(len(self.unit_rolls) - 1 if not full else self.active_unit)
        self.group_counts.append(count)
        self.group_full.append(full)

    def add_pinch(self) -> None:
        """The robot applied one corrective pinch to the active segment."""
        if self.active is None or self.awaiting_frame:
            raise InvalidValueError("closed loop: a corrective pinch needs a measured, "
                                    "active segment")
        if self.trims_on_active:
            raise InvalidValueError("closed loop: a full pinch after a trim would be at the "
                                    "trim's roll; trims come last on a segment")
        self.counts[self.k] += 1
        self._add_group(1, full=True)
        self.extra_on_active += 1
        self.awaiting_frame = True

    def add_trim(self, roll_rad: float) -> None:
        """The robot rolled to ``roll_rad`` and applied one trim pinch to the active segment."""
        if self.active is None or self.awaiting_frame:
            raise InvalidValueError("closed loop: a trim needs a measured, active segment")
        if self.options.trim_theta_rad <= 0:
            raise InvalidValueError("closed loop: trims are off (trim_theta_rad = 0)")
        check_finite_scalar("trim roll", roll_rad)
        self._add_unit(roll_rad, 0.0, joint=False)
        self._add_group(1, full=False)
        self.trims_on_active += 1
        self.trims.append((self.k, float(roll_rad)))
        self.awaiting_frame = True

    def finish_segment(self) -> None:
        if self.active is None or self.awaiting_frame:
            raise InvalidValueError("closed loop: the active segment has not been measured")
        self.active = None
        self.k += 1

    # ---------------------------------------------------------------- estimate --
    def observe(self, frame: Measurement, *, check_noise: bool = True) -> CycleReport:
        """Take the camera frame of segments k..1, update the estimate, re-plan.

        ``check_noise=False`` skips the stated-noise check (:meth:`check_frame`), for a
        frame already accepted once (a journal replayed).
        """
        if self.active is None or not self.awaiting_frame:
            raise InvalidValueError("closed loop: no segment is waiting for a camera frame")
        j = self.k + 1
        self.check_frame(frame, noise=check_noise)
        t0 = time.perf_counter()
        self.frames.append((frame, len(self.group_units), len(self.unit_rolls)))
        x0 = self._warm_start()
        fit = fit_bent_part(self.frames, np.array(self.group_units, dtype=int),
                            np.array(self.unit_rolls), np.array(self.unit_feeds),
                            roll_sigma_rad=self.options.roll_sigma_rad, x0=x0,
                            joint_units=np.array(self.unit_joint))
        full = np.flatnonzero(self.group_full)
        o = self.options
        check_fit(fit, segment=j, max_fit_rms=o.max_fit_rms, max_scale_error=o.max_scale_error,
                  scale_z=o.scale_z)
        if full.size:
            check_mean_bend(fit.group_bends_rad[full], np.array(self.group_counts)[full],
                            segment=j, prior_mean_rad=self.prior_mean,
                            bend_range=o.plausible_bend_range)
        self.fit = fit
        self.distal = fit.distal_mm
        self.posterior = theta_posterior(
            fit.group_bends_rad[full], fit.group_cov[np.ix_(full, full)],
            np.array(self.group_counts)[full], prior_mean_rad=self.prior_mean,
            prior_sd_rad=self.prior_sd, spread=self.options.spread_prior)
        t_fit = time.perf_counter() - t0
        self.awaiting_frame = False
        t1, c1 = time.perf_counter(), time.process_time()
        decision = self._decide(fit)
        chosen = decision.chosen
        extra = chosen.name == "pinch"
        trim_roll = chosen.pre[0][0] if chosen.name == "trim" else None
        plan_a = chosen.plan
        if chosen.name in ("replan", "finish"):
            self.rolls[j:] = plan_a.rolls_rad
            self.counts[j:] = plan_a.counts
        t_replan, c_replan = time.perf_counter() - t1, time.process_time() - c1
        remaining = None
        if j < self.n:
            remaining = CommandSequence(tuple(plan_a.rolls_rad),
                                        tuple(int(c) for c in plan_a.counts),
                                        tuple(self.feeds[j:]))
        npts = self.n
        report = CycleReport(
            segment=j, pinches_on_segment=int(self.counts[self.k]),
            trims_on_segment=self.trims_on_active, from_below=self.from_below,
            posterior=self.posterior,
            measured_bend_rad=float(np.sum(fit.bends_rad[self.active_unit:])),
            fit_rms=fit.rms_residual,
            extra_pinch=extra, remaining=remaining, predicted_mm=plan_a.predicted_mm,
            predicted_rms_mm=math.sqrt(plan_a.cost_mm2 / npts),
            expected_rms_mm=math.sqrt(plan_a.expected_mm2 / npts),
            replan_time_s=t_replan, fit_time_s=t_fit, replan_cpu_s=c_replan,
            trim_roll_rad=trim_roll, held=decision.held, best=decision.best.name,
            gain_mm2=decision.gain_mm2, gain_sd_mm2=decision.gain_sd_mm2)
        self.reports.append(report)
        return report

    def _decide(self, fit: FitResult) -> GateResult:
        """Score the ways to go on from this frame; the no-harm gate picks one (:mod:`._gate`).

        The baseline goes on as planned: finish the segment and keep the plan in force;
        on a segment approached from below, before its first trim, the full pinch the
        plan had there. Re-plan, corrective pinch and trims are the actions.
        """
        distal = fit.distal_mm
        main_roll = float(fit.rolls_rad[self.active_unit])
        held = self._replan(distal, evaluate_only=True)
        plan_a = self._replan(distal)
        sig2 = max(self.posterior.sigma_mean_rad ** 2, 1e-300)
        finish = Option("finish", (), held, held.expected_mm2, held.cost_mm2,
                        spread_coef_mm2=self._spread_coef(held, distal))
        options = [finish, Option("replan", (), plan_a, plan_a.expected_mm2, plan_a.cost_mm2,
                                  deficit_only=self.options.deficit_only,
                                  spread_coef_mm2=self._spread_coef(plan_a, distal))]
        baseline = finish
        as_planned = (self.from_below and self.trims_on_active == 0
                      and self.extra_on_active == 0
                      and self.counts[self.k] < self.limits.max_pinches)
        if as_planned or self._may_add_pinch(fit):
            distal_b = pinch_once(distal, main_roll, self.theta_rad)
            plans_b = []
            if as_planned:  # the pinch the plan has here, the plan in force after it
                plans_b.append((self._replan(distal_b, evaluate_only=True), True))
            if self._may_add_pinch(fit):
                plans_b.append((self._replan(distal_b), False))
            for plan_b, is_baseline in plans_b:
                var_b = self._extra_pinch_variance(plan_b, distal, main_roll)
                option = Option(
                    "pinch", ((None, 1.0),), plan_b, plan_b.expected_mm2 + var_b,
                    plan_b.cost_mm2, deficit_only=self.options.deficit_only and not is_baseline,
                    spread_coef_mm2=self._spread_coef(plan_b, distal_b) + var_b / sig2)
                options.append(option)
                if is_baseline:
                    baseline = option
        if self._may_trim():
            plans = (plan_a, held)
            c = self._best_trim(distal, self.bend_direction_rad(), plans)
            share = self.options.trim_theta_rad / self.prior_mean
            plan_t = plans[c.plan]
            options.append(Option("trim", ((c.roll_rad, c.count * share),), plan_t,
                                  c.expected_mm2, c.expected_mm2 - c.trim_variance_mm2
                                  - plan_t.variance_mm2,
                                  spread_coef_mm2=self._spread_coef(plan_t, distal)
                                  + c.bend_variance_mm2 / sig2))
        z = self.options.act_z
        if z > 0 and min(options, key=lambda op: op.expected_mm2) is not baseline:
            cov = fit.param_cov
            params = np.concatenate([fit.group_bends_rad, fit.rolls_rad])
            distals, thetas, xs = sigma_points(
                params, cov, np.array(self.group_units), np.array(self.unit_feeds),
                np.array(self.unit_joint), self.theta_rad, self.posterior.theta_sd_rad)
            active = xs[:, fit.group_bends_rad.size + self.active_unit]
        else:
            distals = thetas = active = np.zeros(0)
        w, grid = self.posterior.weights, self.posterior.grid_rad
        spread2_sd = math.sqrt(max(float(np.sum(w * grid ** 4) - np.sum(w * grid ** 2) ** 2),
                                   0.0))
        return gate(options, baseline, z=z, target_mm=self.target,
                    feeds_mm=self.feeds[self.k + 1:], distals_mm=distals, thetas_rad=thetas,
                    active_rolls_rad=active, spread2_sd_rad2=spread2_sd)

    def check_frame(self, frame: Measurement, *, noise: bool = True) -> None:
        """Refuse a frame that cannot be the next one of this wire, before it is used.

        The joint count must be that of the segments bent, and its stated noise plausible
        (:func:`._plausible.check_frame_noise`). Changes nothing: a caller that journals
        frames calls it first, so a refused frame is not journalled and can be retaken.
        """
        j = self.k + 1
        if frame.segments_bent != j:
            raise InvalidValueError(f"camera frame: expected the {j} joints of segments "
                                    f"{j}..1, got {frame.segments_bent}")
        if not noise:
            return
        o = self.options
        check_frame_noise(frame, camera_sigma_mm=o.camera_sigma_mm,
                          sigma_range=o.camera_sigma_range,
                          ceiling_mm=sigma_ceiling_mm(self.prior_mean, self.feeds))

    @property
    def trim_theta_rad(self) -> float:
        """This wire's bend per trim pinch: the calibrated trim scaled by the estimate."""
        return self.options.trim_theta_rad * self.theta_rad / self.prior_mean

    def _warm_start(self) -> np.ndarray:
        theta = self.theta_rad
        groups = np.array([c * theta if f else self.trim_theta_rad
                           for c, f in zip(self.group_counts, self.group_full, strict=True)],
                          dtype=float)
        rolls = np.array(self.unit_rolls, dtype=float)
        if self.fit is not None:
            old_g = self.fit.group_bends_rad
            groups[:old_g.size] = old_g
            rolls[:self.fit.rolls_rad.size] = self.fit.rolls_rad
        return np.concatenate([groups, rolls])

    def _may_add_pinch(self, fit: FitResult) -> bool:
        planned = int(self.counts[self.k]) - self.extra_on_active
        return (planned > 0 and self.extra_on_active < self.options.max_extra_pinches
                and self.trims_on_active == 0
                and self.counts[self.k] < self.limits.max_pinches
                and fit.bends_rad[self.active_unit] < planned * self.theta_rad)

    def _may_trim(self) -> bool:
        o = self.options
        where = self.from_below or (o.trim_every_segment and int(self.counts[self.k]) > 0)
        return o.trim_theta_rad > 0 and where and self.trims_on_active < o.max_trims

    def bend_direction_rad(self) -> float:
        """Roll of the active segment's bend so far (fitted), rad.

        The direction of the sum of its units' bend vectors ``b_u (cos psi_u, sin psi_u)``
        (the small-angle composition of the pinches at one joint); the segment's
        commanded roll while it is still straight.
        """
        if self.fit is None:
            return float(self.rolls[self.k])
        b = self.fit.bends_rad[self.active_unit:]
        r = self.fit.rolls_rad[self.active_unit:]
        v = np.array([np.sum(b * np.cos(r)), np.sum(b * np.sin(r))])
        if np.hypot(*v) < 1e-9:
            return float(self.unit_rolls[self.active_unit])
        return float(math.atan2(v[1], v[0]))

    def _best_trim(self, distal: np.ndarray, reference_roll: float,
                   plans: Sequence[ReplanResult]) -> TrimChoice:
        """Best next trims and their expected squared error (:func:`._trim.best_trim_choice`)."""
        theta_t = self.trim_theta_rad
        return best_trim_choice(
            self.target, distal, self.feeds[self.k + 1:], plans, theta_rad=self.theta_rad,
            trim_theta_rad=theta_t,
            trim_sigma_rad=self.posterior.sigma_mean_rad * theta_t / max(self.theta_rad, 1e-9),
            roll_sigma_rad=self.options.roll_sigma_rad,
            trims_left=self.options.max_trims - self.trims_on_active,
            rolls_rad=trim_rolls(reference_roll, self.options.trim_window_rad,
                                 self.limits.roll_step_rad))

    def _replan(self, distal: np.ndarray, *, evaluate_only: bool = False,
                plan: ReplanResult | None = None, spread: bool = True) -> ReplanResult:
        """Re-plan the segments still to bend (``evaluate_only``: score the plan in force,
        or ``plan``; ``spread=False``: without the pinch spread's variance)."""
        j = self.k + 1
        w = math.sqrt(self.options.variance_weight)
        last = self.options.terminal_variance and self.options.variance_weight == 0
        if last:
            w = 1.0
        rolls, counts = ((self.rolls[j:], self.counts[j:]) if plan is None
                         else (plan.rolls_rad, plan.counts))
        return replan_remaining(
            self.target, distal, self.feeds[j:], rolls, counts,
            theta_rad=self.theta_rad, max_pinches=self.limits.max_pinches,
            sigma_p_rad=w * self.posterior.sigma_mean_rad if spread else 0.0,
            sigma_r_rad=w * self.options.roll_sigma_rad,
            roll_step_rad=self.limits.roll_step_rad,
            lm_iterations=0 if evaluate_only else self.options.lm_iterations,
            max_rounds=0 if evaluate_only else self.options.count_rounds, last_only=last)

    def _spread_coef(self, plan: ReplanResult, distal: np.ndarray) -> float:
        """The part of ``plan``'s variance per unit sigma_p^2 (mm^2 / rad^2)."""
        sig = self.posterior.sigma_mean_rad
        if sig <= 0 or plan.variance_mm2 <= 0:
            return 0.0
        rest = self._replan(distal, evaluate_only=True, plan=plan, spread=False)
        return max(plan.variance_mm2 - rest.variance_mm2, 0.0) / (sig * sig)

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
        ``{"kind": "frame", "measurement": {...}}``, ``{"kind": "pinch"}``,
        ``{"kind": "trim", "roll_rad": r}`` or ``{"kind": "finish"}``, in the order they
        happened.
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
            elif kind == "trim":
                self.add_trim(float(ev["roll_rad"]))
            elif kind == "finish":
                self.finish_segment()
            else:
                raise InvalidValueError(f"closed-loop journal: unknown event {kind!r}")

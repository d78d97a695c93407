"""Robust planning: of the plans the search already holds, the one the executed wire does best.

The planner returns the count vector that fits the target best in the model, and keeps
its runners-up (:class:`plancore.planner._alternatives.Alternative`). Every one of them is
executed on the same simulated wires (common random numbers, a stream of its own) and
the plan is chosen by the executed criterion (:data:`CRITERION`, :func:`pick`):

1. eligible: never more wires touching the wall than the nominal plan, never an expected
   RMS more than ``rms_tolerance`` (10 %) above it, and never a plan whose model shape
   leaves the margin when the nominal one keeps it;
2. a runner-up must beat the nominal plan beyond Monte Carlo noise: its 5th-percentile
   clearance along the whole executed wire keeps the margin and the nominal plan's does
   not, or significantly fewer of the same wires touch the wall, or a significantly lower
   expected RMS (paired tests, one-sided 2.5 % with Bonferroni over the runners-up);
3. of those: keeping the margin first, then fewer contacts, then the lower expected RMS;
   none: the nominal plan stays.

The reported executed result of the chosen plan (and of the nominal one, when they differ)
comes from a second, independent stream of wires, so that the choice does not flatter its
own numbers. Both streams derive from one seed (``numpy.random.SeedSequence(seed)``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from statistics import NormalDist
from typing import Any

import numpy as np

from .._errors import InvalidValueError, check_finite_scalar, check_int
from ..execution import TABLE_I_NOISE, ExecutionNoise
from ..kinematics import forward_points
from ..metrics import ShapeErrors
from ..planner import Alignment, Lumen, LumenModel, PlanResult
from ..planner._align import rz
from ..planner._alternatives import Alternative
from ..planner._constrained import lumen_report
from ..planner._lumen import FEASIBILITY_TOLERANCE_MM, along_wire
from ..planner._planner import _hardware_active
from ..types import CommandSequence
from ._executed import (
    CONTACT_CLEARANCE_MM,
    DEFAULT_SAMPLES,
    MC_SPACING_MM,
    ExecutedStats,
    check_samples,
    lumen_in_plan_frame,
    simulate_executed,
    standard_draws,
)

#: a robust plan's expected RMS may exceed the nominal plan's by at most this fraction
RMS_TOLERANCE = 0.10
#: family-wise one-sided level at which a runner-up must beat the nominal plan
SIGNIFICANCE = 0.025
CRITERION = ("of the nominal plan and the search's runners-up, executed on the same "
             "simulated wires: the 5th-percentile clearance along the whole wire keeping the "
             "margin first, then fewer wires touching the wall, then the lower expected RMS; "
             "a runner-up replaces the nominal plan only where it is better beyond Monte "
             "Carlo noise (one-sided 2.5 %, Bonferroni), never with more contacts, an "
             "expected RMS more than 10 % above the nominal plan's, or a model shape outside "
             "the margin when the nominal one keeps it")
CLOSED_LOOP_HINT = ("the planned (model-fit) accuracy needs the closed loop: plan-tip send "
                    "plan.json --port URL --closed-loop --camera sim|DIR measures every "
                    "segment, learns this wire's bend and corrects (docs/closed_loop.md)")


@dataclass(frozen=True)
class CandidateScore:
    """One candidate plan on the selection wires.

    Attributes
    ----------
    label : str, ``"nominal"`` or ``"runner-up k"``
    commands : CommandSequence
    fit_rms_mm : float, mm, the model's fit to the target
    min_clearance_mm : float, mm, or None: the model shape's smallest clearance
    stats : ExecutedStats on the selection wires
    eligible : bool, passes the guards of step 1 (see the module)
    """

    label: str
    commands: CommandSequence
    fit_rms_mm: float
    min_clearance_mm: float | None
    stats: ExecutedStats
    eligible: bool = True

    def key(self) -> tuple[float, float]:
        return (self.stats.shortfall_mm, self.stats.rms_mean_mm)

    def to_dict(self) -> dict[str, Any]:
        row: dict[str, Any] = {"label": self.label, "counts": list(self.commands.counts),
                               "fit_rms_mm": self.fit_rms_mm,
                               "rms_mean_mm": self.stats.rms_mean_mm,
                               "eligible": self.eligible}
        if self.stats.has_lumen:
            row.update({"min_clearance_mm": self.min_clearance_mm,
                        "min_clearance_p5_mm": self.stats.min_clearance_p5_mm,
                        "contact_probability": self.stats.contact_probability})
        elif self.min_clearance_mm is not None:
            row.update({"min_clearance_mm": self.min_clearance_mm,
                        "wall": "not simulated: outside the RMS or margin guard"})
        return row


def _paired_z(gain: np.ndarray) -> float:
    """z of the mean of paired per-wire gains (> 0: the candidate is better)."""
    sd = float(np.std(gain, ddof=1)) if gain.size > 1 else 0.0
    mean = float(np.mean(gain))
    if sd == 0.0:
        return math.inf if mean > 0 else (0.0 if mean == 0 else -math.inf)
    return mean / (sd / math.sqrt(gain.size))


def _contact_z(nominal: ExecutedStats, cand: ExecutedStats) -> float:
    """Sign-test z of fewer contacts on the same wires (> 0: the candidate touches less)."""
    a = nominal.min_clearance_mm < CONTACT_CLEARANCE_MM
    b = cand.min_clearance_mm < CONTACT_CLEARANCE_MM
    fewer, more = int(np.count_nonzero(a & ~b)), int(np.count_nonzero(b & ~a))
    return 0.0 if fewer + more == 0 else (fewer - more) / math.sqrt(fewer + more)


def pick(scores: list[CandidateScore], *, rms_tolerance: float = RMS_TOLERANCE,
         keep_margin: bool = True, alpha: float = SIGNIFICANCE) -> list[CandidateScore]:
    """Mark eligibility and return the scores with the chosen one first.

    A runner-up replaces the nominal plan only where the same wires show it better beyond
    Monte Carlo noise (one-sided, Bonferroni over the runners-up at level ``alpha``):
    its 5th-percentile clearance keeps the margin and the nominal plan's does not, or
    fewer wires touch the wall (paired sign test), or a lower expected RMS (paired z).
    Among those: keeping the margin first, then fewer contacts, then the lower expected
    RMS. Guards (``eligible``): never more contacts than the nominal plan, never an
    expected RMS above ``(1 + rms_tolerance)`` times its, and, with ``keep_margin``,
    never a model shape outside the margin.

    Parameters
    ----------
    scores : the nominal plan first, then the runners-up (same wires)
    rms_tolerance : float, fraction of the nominal plan's expected RMS
    keep_margin : bool, the nominal plan's model shape keeps the margin
    alpha : float, family-wise one-sided level of the tests

    Returns
    -------
    list of CandidateScore with ``eligible`` set, the chosen one first (the nominal plan
    when nothing beats it), the others in their given order
    """
    nominal = scores[0]
    ns = nominal.stats
    budget = (1.0 + rms_tolerance) * ns.rms_mean_mm
    z_crit = NormalDist().inv_cdf(1.0 - alpha / max(len(scores) - 1, 1))
    marked, better = [nominal], []
    for sc in scores[1:]:
        cs = sc.stats
        ok = cs.rms_mean_mm <= budget
        improves = _paired_z(ns.rms_mm - cs.rms_mm) >= z_crit
        if ns.has_lumen:  # a runner-up without its wires' clearances is not eligible
            ok = ok and cs.has_lumen and cs.contacts <= ns.contacts
            if ok and keep_margin:
                ok = sc.min_clearance_mm is not None and (
                    sc.min_clearance_mm >= float(cs.required_clearance_mm or 0.0)
                    - FEASIBILITY_TOLERANCE_MM)
            if ok:
                improves = improves or (cs.shortfall_mm == 0.0 < ns.shortfall_mm) or (
                    _contact_z(ns, cs) >= z_crit)
        marked.append(replace(sc, eligible=bool(ok)))
        if ok and improves:
            better.append(marked[-1])
    if not better:
        return marked

    def order(sc: CandidateScore) -> tuple[bool, int, float]:
        st = sc.stats
        return (st.shortfall_mm > 0.0, st.contacts if st.has_lumen else 0, st.rms_mean_mm)

    best = min(better, key=order)
    return [best] + [sc for sc in marked if sc is not best]


def alternative_alignment(plan: PlanResult, alt: Alternative) -> Alignment:
    """The alignment of a runner-up: the nominal one turned about the shaft by the
    difference of their global rolls (both plan frames are the working frame turned)."""
    turn = rz(plan.global_roll_rad - alt.global_roll_rad)
    a = plan.alignment
    return Alignment("base", turn @ a.rotation, turn @ a.translation_mm,
                     alt.global_roll_rad, 0.0)


def alternative_plan(plan: PlanResult, alt: Alternative, lumen: Lumen | None = None
                     ) -> PlanResult:
    """The full result of a runner-up: its commands, alignment, prediction and errors and,
    given the lumen the plan was made with (its input frame), its clearance report
    (without one: ``lumen`` None)."""
    commands = alt.commands
    commands.check_limits(plan.limits)
    theta = plan.calibration.theta_per_pinch_rad
    predicted = forward_points(np.array(commands.rolls_rad),
                               np.asarray(commands.counts, dtype=float) * theta,
                               np.array(commands.feeds_mm))
    target = alt.target_plan_mm
    errors = ShapeErrors.from_per_point(np.linalg.norm(predicted[1:] - target[1:], axis=1))
    alignment = alternative_alignment(plan, alt)
    lumen_out = None
    if lumen is not None and plan.lumen is not None:
        lum = lumen_in_plan_frame(lumen, alignment)
        model = LumenModel(lum, commands.n)
        model.refresh(predicted)
        lumen_out = lumen_report(lum, model, predicted, np.array(commands.feeds_mm),
                                 np.eye(3), None)
        lumen_out["relaxed_violation_mm"] = plan.lumen.get("relaxed_violation_mm")
        lumen_out["hardware_active"] = _hardware_active(commands, plan.limits)
    return replace(plan, commands=commands, alignment=alignment, predicted_points_mm=predicted,
                   target_points_mm=target, errors=errors, lumen=lumen_out,
                   feeds_report=_own_feeds(plan.feeds_report, commands),
                   solver=replace(plan.solver, objective_rms_mm=errors.rms), alternatives=())


def _own_feeds(report: dict | None, commands) -> dict | None:
    """The feeds section of a runner-up: its own feeds (already on the stage grid), so that
    the document's two copies of the feeds agree."""
    if report is None:
        return None
    feeds = [float(f) for f in commands.feeds_mm]
    return {"mode": report.get("mode"), "continuous_mm": feeds, "grid_mm": feeds,
            "grid_step_mm": report.get("grid_step_mm"), "total_mm": float(sum(feeds)),
            "grid_total_mm": float(sum(feeds)),
            "target_length_mm": report.get("target_length_mm"),
            "rms_continuous_mm": None, "rms_on_grid_mm": None,
            "grid_rounding_loss_rms_mm": 0.0, "max_grid_change_mm": 0.0,
            "note": "the feeds of the runner-up the executed criterion chose (on the grid)"}


def _model_clearance(lumen_plan: Lumen | None, plan: PlanResult) -> float | None:
    if lumen_plan is None:
        return None
    a, _, _ = along_wire(np.asarray(plan.feeds_mm, dtype=float)[::-1])
    return float(lumen_plan.wall_clearance(a @ plan.predicted_points_mm).min())


@dataclass(frozen=True)
class RobustOutcome:
    """The chosen plan, the nominal plan and what their executed wires do.

    Attributes
    ----------
    plan : PlanResult, the chosen plan (the nominal one with ``robust=False``)
    nominal : PlanResult, the planner's best fit
    robust : bool, whether the executed criterion chose
    scores : list of CandidateScore, the chosen first (selection wires); just the nominal
        plan's when not robust
    stats : ExecutedStats of ``plan`` on the report wires
    nominal_stats : ExecutedStats of ``nominal`` on the same report wires
    noise : ExecutionNoise
    noise_source : str
    seed : int
    times_s : dict, wall and CPU seconds of the choice and of the report
    """

    plan: PlanResult
    nominal: PlanResult
    robust: bool
    scores: list[CandidateScore]
    stats: ExecutedStats
    nominal_stats: ExecutedStats
    noise: ExecutionNoise
    noise_source: str
    seed: int
    times_s: dict[str, float] = field(default_factory=dict)

    @property
    def changed(self) -> bool:
        return self.plan is not self.nominal

    def document(self) -> dict[str, Any]:
        """The plan document's ``executed`` field (plain JSON)."""
        nz = self.noise
        doc: dict[str, Any] = {
            "what": "predicted open-loop execution: simulated wires under the execution-noise "
                    "model, scored against the target (plancore.robust)",
            "noise": {"wire_theta_sigma_deg": math.degrees(nz.wire_theta_sigma_rad),
                      "pinch_theta_sigma_deg": math.degrees(nz.pinch_theta_sigma_rad),
                      "roll_sigma_deg": math.degrees(nz.roll_sigma_rad),
                      "feed_sigma_mm": nz.feed_sigma_mm, "source": self.noise_source},
            "seed": self.seed, "clearance_spacing_mm": MC_SPACING_MM,
            "planned_rms_mm": self.plan.rms_mm,
            **self.stats.to_dict(),
            "choice": {"mode": "robust" if self.robust else "nominal",
                       "chosen": self.scores[0].label,
                       "criterion": CRITERION if self.robust else
                       "the planner's best fit (--nominal)",
                       "candidates": [sc.to_dict() for sc in self.scores],
                       "draws": "the choice and the reported numbers use independent "
                                "wires (two streams of SeedSequence(seed))"},
            "closed_loop": CLOSED_LOOP_HINT,
            "time_s": dict(self.times_s),
        }
        if self.changed:
            nom = self.nominal
            doc["nominal_plan"] = {
                "commands": nom.commands.to_dict(), "global_roll_deg": nom.global_roll_deg,
                "rms_mm": nom.rms_mm,
                "min_clearance_mm": None if nom.lumen is None else nom.lumen["min_clearance_mm"],
                "executed": self.nominal_stats.to_dict(profile=False)}
        return doc


def choose_robust(plan: PlanResult, *, noise: ExecutionNoise, lumen: Lumen | None = None,
                  samples: int = DEFAULT_SAMPLES, seed: int = 0, robust: bool = True,
                  rms_tolerance: float = RMS_TOLERANCE,
                  noise_source: str = "Table I fit") -> RobustOutcome:
    """Predict the executed result of ``plan`` and, if ``robust``, choose among its
    runners-up by the executed criterion.

    Parameters
    ----------
    plan : PlanResult from the planner (with its ``alternatives``)
    noise : ExecutionNoise
    lumen : Lumen in the plan's input frame (the one it was planned with), optional
    samples : int, simulated wires per plan (each stream)
    seed : int >= 0
    robust : bool, False: keep the nominal plan, report only
    rms_tolerance : float, see :func:`pick`
    noise_source : str, for the document

    Returns
    -------
    RobustOutcome
    """
    samples = check_samples(samples)
    seed = check_int("seed", seed, low=0)
    rms_tolerance = check_finite_scalar("rms_tolerance", rms_tolerance, low=0)
    if not isinstance(noise, ExecutionNoise):
        raise InvalidValueError("noise: expected a plancore.execution.ExecutionNoise")
    select_ss, report_ss = np.random.SeedSequence(seed).spawn(2)
    theta = plan.calibration.theta_per_pinch_rad
    n, m = plan.n, plan.limits.max_pinches
    times: dict[str, float] = {}

    def lumen_of(p: PlanResult) -> Lumen | None:
        return None if lumen is None else lumen_in_plan_frame(lumen, p.alignment)

    plans = [plan]
    t, c = time.perf_counter(), time.process_time()
    nominal_lumen = lumen_of(plan)
    nominal_clear = (plan.lumen or {}).get("min_clearance_mm")
    if nominal_lumen is not None and nominal_clear is None:
        nominal_clear = _model_clearance(nominal_lumen, plan)
    if robust and plan.alternatives:
        plans += [alternative_plan(plan, alt) for alt in plan.alternatives]
        draws = standard_draws(n, m, samples, np.random.default_rng(select_ss))
        keep = lumen is not None and nominal_clear is not None and nominal_clear >= (
            lumen.margin_mm - FEASIBILITY_TOLERANCE_MM)
        scores = []
        for i, p in enumerate(plans):
            lum = nominal_lumen if i == 0 else lumen_of(p)
            clear = nominal_clear if i == 0 or lum is None else _model_clearance(lum, p)
            fit_only = simulate_executed(p.commands, theta, noise, draws, p.target_points_mm)
            # a runner-up out of the guards by RMS or by its model shape is not worth the
            # wall distances of its wires (the cost of a Monte Carlo run)
            cut = i > 0 and (fit_only.rms_mean_mm > (1 + rms_tolerance) * scores[0].stats
                             .rms_mean_mm or (keep and clear is not None and clear <
                                              lumen.margin_mm - FEASIBILITY_TOLERANCE_MM))
            stats = fit_only if lum is None or cut else simulate_executed(
                p.commands, theta, noise, draws, p.target_points_mm, lumen_plan=lum)
            scores.append(CandidateScore("nominal" if i == 0 else f"runner-up {i}",
                                         p.commands, p.rms_mm, clear, stats))
        ranked = pick(scores, rms_tolerance=rms_tolerance, keep_margin=keep)
        times.update(choice_wall=time.perf_counter() - t, choice_cpu=time.process_time() - c)
    else:
        ranked = []
    t, c = time.perf_counter(), time.process_time()
    draws = standard_draws(n, m, samples, np.random.default_rng(report_ss))
    nominal_stats = simulate_executed(plan.commands, theta, noise, draws,
                                      plan.target_points_mm, lumen_plan=nominal_lumen)
    chosen = plan
    if ranked and ranked[0].label != "nominal":
        index = int(ranked[0].label.split()[-1])
        chosen = alternative_plan(plan, plan.alternatives[index - 1], lumen)
        stats = simulate_executed(chosen.commands, theta, noise, draws,
                                  chosen.target_points_mm, lumen_plan=lumen_of(chosen))
    else:
        stats = nominal_stats
    times.update(report_wall=time.perf_counter() - t, report_cpu=time.process_time() - c)
    if not ranked:
        ranked = [CandidateScore("nominal", plan.commands, plan.rms_mm, nominal_clear,
                                 nominal_stats)]
    return RobustOutcome(chosen, plan, bool(robust), ranked, stats, nominal_stats, noise,
                         noise_source, seed, times)


@dataclass(frozen=True)
class ExecutedOptions:
    """How a pipeline predicts the executed result and chooses (see :func:`choose_robust`).

    Attributes
    ----------
    samples : int, simulated wires per plan
    seed : int >= 0
    robust : bool, choose by the executed criterion (False: the nominal plan)
    noise : ExecutionNoise or None (None: the caller's default, e.g. the robot profile's)
    noise_source : str, where ``noise`` comes from (for the document)
    """

    samples: int = DEFAULT_SAMPLES
    seed: int = 0
    robust: bool = True
    noise: ExecutionNoise | None = None
    noise_source: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "samples", check_samples(self.samples))
        object.__setattr__(self, "seed", check_int("seed", self.seed, low=0))

    def run(self, plan: PlanResult, *, lumen: Lumen | None = None,
            default_noise: ExecutionNoise = TABLE_I_NOISE,
            default_source: str = "Table I fit (plancore.execution.TABLE_I_NOISE)"
            ) -> RobustOutcome:
        """:func:`choose_robust` with these options (the defaults where ``noise`` is None)."""
        noise = self.noise if self.noise is not None else default_noise
        source = self.noise_source or ("given" if self.noise is not None else default_source)
        return choose_robust(plan, noise=noise, lumen=lumen, samples=self.samples,
                             seed=self.seed, robust=self.robust, noise_source=source)

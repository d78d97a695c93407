"""The inverse planner: relaxed NLP, rounding to the hardware, exact mode, result.

Pipeline of :meth:`Planner.plan` (units mm, rad):

1. prepare the target (:mod:`._target`): resample onto n + 1 joints, base frame;
2. relaxed NLP (:mod:`._nlp`) from several seeded starts, the first the analytic LRA
   conversion of the target (:mod:`._lra`); for ``align="rigid"`` alternated with a
   Kabsch fit of the target onto the predicted shape;
3. the count search: by default (:mod:`._search`) a base-first beam search scored by
   relaxed completions, local pinch moves and a multi-start roll polish; with
   ``effort="legacy"`` the first planner's rounding (:mod:`._rounding`); optionally
   the exact mode (:mod:`._exact`); for ``align="rigid"`` the rigid fit is alternated
   with the roll polish once more;
4. rolls onto the hardware grid with the global roll (gauge) continuous;
5. a re-solve of the relaxed NLP from the final plan, so that the reported relaxed
   optimum never exceeds the plan's objective.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np

from .._errors import InvalidValueError, check_int, fail
from ..kinematics import (
    bend_vectors_to_commands,
    commands_to_bend_vectors,
    forward_points,
    forward_points_bend_vectors,
)
from ..metrics import ShapeErrors
from ..types import Calibration, CommandSequence, HardwareLimits, Wire
from ._align import Alignment, kabsch, rz
from ._alternatives import runners_up
from ._constrained import constrained_relax, lumen_report, refine_counts
from ._exact import EXACT_MAX_SEGMENTS, exact_search
from ._kernels import kernels_for
from ._lra import lra_bend_vectors
from ._lumen import FEASIBILITY_TOLERANCE_MM, Lumen, LumenPenalty
from ._nlp import NlpOptions, RelaxedSolution, relaxed_nlp
from ._polish import polish_rolls
from ._result import PlanResult, SolverStats
from ._rounding import (
    Candidate,
    Problem,
    box_candidates,
    deep_polish,
    fill_undefined_rolls,
    local_search,
    naive_counts,
    polish_many,
    snap_to_grid,
    sum_up_counts,
)
from ._search import EFFORTS, search_counts
from ._target import PreparedTarget, prepare_target, rotation_to_z

ALIGN_MODES = ("base", "rigid")
# "legacy": the rounding of issue 3 (screened box, linearised local search), kept as a
# baseline; "default" and "thorough": the beam search of :mod:`._search`
EFFORT_MODES = ("legacy", *EFFORTS)
# a relaxed start this good (mm^2, RMS 1e-9 mm) is an exact fit: skip the other starts
_EXACT_FIT_COST = 1e-18
# best count vectors of the search that are re-polished with the lumen penalty
_LUMEN_CANDIDATES = 6
# further count vectors whose rolls and feeds are re-optimised when the best one cannot be
# kept inside
_LUMEN_RETRIES = 3


@dataclass(frozen=True)
class PlannerOptions:
    """Tuning of the planner (defaults are the benchmarked ones).

    Attributes
    ----------
    relaxed_starts : int
        IPOPT starts: the LRA conversion, then alternately a random one and a
        jittered LRA conversion.
    polish_starts : int
        Starts per roll polish: the given rolls and jittered copies.
    roll_jitter_rad : float, rad
        Standard deviation of the roll jitter of the extra starts.
    screen_free : int
        Ambiguous counts that take both floor and ceil in the screened box.
    screen_keep : int
        Box candidates kept for polishing.
    local_search_from : int
        Best distinct candidates the local search starts from.
    local_search_top : int
        Forecast-best count changes polished per local search round.
    max_moves : int
        Local search moves per start.
    deep_candidates : int
        Best count vectors whose rolls are re-polished from many kicked starts after
        the local search (0 = off); if that helps, the local search runs again.
    deep_starts : int
        Starts of that deep polish per count vector.
    exact_starts : int
        Roll polish starts per count vector in exact mode.
    free_gauge : bool
        Keep the global roll about the shaft free (model.md); False makes the rolls
        absolute in the target's frame.
    rigid_rounds : int
        Alternations of NLP / polish and rigid fit for ``align="rigid"``.
    effort : {"default", "thorough", "legacy"}
        Count search: "default" a base-first beam search with relaxed completions and
        local pinch moves (:mod:`._search`); "thorough" the same with wider beams, more
        restarts and a deeper polish (up to about 2 s per n = 10 plan); "legacy" the
        rounding of the first planner (the screened box and the linearised local search,
        tuned by the options above), kept for comparison.
    nlp : NlpOptions
    """

    relaxed_starts: int = 2
    polish_starts: int = 3
    roll_jitter_rad: float = 0.3
    screen_free: int = 8
    screen_keep: int = 4
    local_search_from: int = 1
    local_search_top: int = 8
    max_moves: int = 30
    deep_candidates: int = 3
    deep_starts: int = 8
    exact_starts: int = 3
    free_gauge: bool = True
    rigid_rounds: int = 30
    effort: str = "default"
    nlp: NlpOptions = field(default_factory=NlpOptions)

    def __post_init__(self) -> None:
        for name in ("relaxed_starts", "polish_starts", "screen_keep", "local_search_from",
                     "local_search_top", "exact_starts", "rigid_rounds"):
            check_int(f"options.{name}", getattr(self, name), low=1)
        check_int("options.screen_free", self.screen_free, low=0, high=16)
        check_int("options.max_moves", self.max_moves, low=0)
        check_int("options.deep_candidates", self.deep_candidates, low=0)
        check_int("options.deep_starts", self.deep_starts, low=1)
        if self.effort not in EFFORT_MODES:
            raise fail("options.effort", self.effort, " or ".join(EFFORT_MODES))

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


class _Counter:
    """Accumulates IPOPT statistics across solves."""

    def __init__(self) -> None:
        self.solves = 0
        self.iterations = 0

    def add(self, sol: RelaxedSolution) -> RelaxedSolution:
        self.solves += 1
        self.iterations += sol.iterations
        return sol


class Planner:
    """Reusable inverse planner for one calibration and hardware.

    The compiled NLP and kernels are shared by every planner (cached per n and
    options), so creating planners is cheap and the first plan of a given n pays the
    build once.

    Parameters
    ----------
    calibration : Calibration
        Bend per pinch.
    limits : HardwareLimits
        Max pinches M, roll grid, feed range.
    options : PlannerOptions, optional
    """

    def __init__(self, calibration: Calibration, limits: HardwareLimits | None = None,
                 options: PlannerOptions | None = None) -> None:
        if not isinstance(calibration, Calibration):
            raise InvalidValueError("calibration: expected a plancore.Calibration")
        if limits is not None and not isinstance(limits, HardwareLimits):
            raise InvalidValueError("limits: expected a plancore.HardwareLimits")
        self.calibration = calibration
        self.limits = HardwareLimits() if limits is None else limits
        self.options = PlannerOptions() if options is None else options

    # ------------------------------------------------------------------ public API --
    def plan(self, target_points_mm: Any, *, segment_length_mm: float | None = None,
             wire: Wire | None = None, align: str = "base",
             shaft_direction: np.ndarray | None = None, joints: bool = False,
             exact: bool = False, rng: np.random.Generator | None = None,
             provenance: dict[str, Any] | None = None, lumen: Lumen | None = None,
             free_feeds: bool = False) -> PlanResult:
        """Plan the commands whose predicted shape is closest to a target.

        Parameters
        ----------
        target_points_mm : (m, 3) array_like, mm
            Target centerline, base (proximal) first.
        segment_length_mm : float, mm, optional
            Nominal segment length l (default: the wire's, else 2.0 mm).
        wire : Wire, optional
            Tip length, diameter and name (default: :class:`plancore.Wire`'s).
        align : {"base", "rigid"}
            ``"base"``: the target is in the base frame (first point = base, shaft along
            +z, or along ``shaft_direction``). ``"rigid"``: the rigid pose of the target
            is optimised too (measured shapes of unknown pose).
        shaft_direction : (3,) float, optional
            With ``align="base"``: the shaft direction in the target's frame.
        joints : bool
            The points are the n + 1 joints themselves (measured joint positions): used
            as given with feeds l, not resampled by arc length.
        exact : bool
            Also run the exhaustive exact mode (n <= 6) and keep the better plan.
        rng : numpy.random.Generator, optional
            Draws the random starts (default ``numpy.random.default_rng(0)``, so that
            plans are reproducible).
        provenance : dict, optional
            Extra JSON data describing the target's source, stored in ``target``.
        lumen : Lumen, optional
            The vessel lumen in the target's frame: the whole wire keeps its clearance
            margin (:mod:`._lumen`), in the NLP and through rounding. The result's
            ``lumen`` reports the clearance along the wire, the narrowest point, the
            active constraints and whether the plan is feasible.
        free_feeds : bool
            The feeds are NLP variables (each in the hardware range, their sum the
            target length, put on the stage grid afterwards); False: equal feeds.

        Returns
        -------
        PlanResult

        Raises
        ------
        TipplanError
            Degenerate target, limits violated, or exact mode for n > 6.
        """
        t_start = time.perf_counter()
        c_start = time.process_time()
        if align not in ALIGN_MODES:
            raise fail("align", align, " or ".join(ALIGN_MODES))
        if align == "rigid" and shaft_direction is not None:
            raise InvalidValueError("shaft_direction: only with align='base'; the rigid fit "
                                    "finds the shaft direction itself")
        if wire is not None and not isinstance(wire, Wire):
            raise InvalidValueError("wire: expected a plancore.Wire")
        if (lumen is not None or free_feeds) and (align != "base" or joints):
            raise InvalidValueError("lumen and free_feeds: only with align='base' on a "
                                    "resampled target (not rigid, not joints)")
        if lumen is not None and not isinstance(lumen, Lumen):
            raise InvalidValueError("lumen: expected a plancore.planner.Lumen")
        rng = np.random.default_rng(0) if rng is None else rng
        base_wire = Wire() if wire is None else wire
        seg = base_wire.segment_length_mm if segment_length_mm is None else segment_length_mm
        seg = float(seg)
        if not (math.isfinite(seg) and seg > 0):
            raise fail("segment_length_mm", segment_length_mm, "a finite number > 0 (mm)")
        prep = prepare_target(target_points_mm, segment_length_mm=seg,
                              tip_length_mm=base_wire.tip_length_mm, limits=self.limits,
                              shaft_direction=shaft_direction, joints=joints)
        if exact and prep.n > EXACT_MAX_SEGMENTS:
            # refuse before any work is done
            m = self.limits.max_pinches
            raise InvalidValueError(
                f"exact mode: n = {prep.n} segments is too many (it enumerates (M + 1)^n = "
                f"{(m + 1) ** prep.n:,} count vectors); it runs for n <= "
                f"{EXACT_MAX_SEGMENTS}: plan a shorter target or leave exact out")
        times: dict[str, float] = {"prepare": time.perf_counter() - t_start}
        run = _Run(self, prep, rng, lumen=lumen, free_feeds=free_feeds)
        result = run.execute(align=align, exact=exact, times=times)
        wire_out = Wire(tip_length_mm=base_wire.tip_length_mm,
                        diameter_mm=base_wire.diameter_mm, segment_length_mm=prep.feed_mm,
                        n_segments=prep.n, name=base_wire.name)
        target_info = {"source": "points", **(provenance or {}), **prep.provenance(),
                       "align": align, "segment_length_mm": seg, "joints": joints}
        if shaft_direction is not None:
            target_info["shaft_direction"] = [float(v) for v in np.ravel(shaft_direction)]
        solver = SolverStats(**{**result["solver"],
                                "wall_time_s": time.perf_counter() - t_start,
                                "cpu_time_s": time.process_time() - c_start})
        return PlanResult(
            commands=result["commands"], wire=wire_out, calibration=self.calibration,
            limits=self.limits, alignment=result["alignment"],
            predicted_points_mm=result["predicted"], target_points_mm=result["target"],
            errors=result["errors"], relaxed_rms_mm=result["relaxed_rms"],
            rounding=result["rounding"], solver=solver, target=target_info,
            planner=self.options.to_dict(), lumen=result.get("lumen"),
            feeds_report=result.get("feeds"), alternatives=result["alternatives"],
        )


class _Run:
    """One planning run: the state shared by the stages."""

    def __init__(self, planner: Planner, prep: PreparedTarget,
                 rng: np.random.Generator, *, lumen: Lumen | None = None,
                 free_feeds: bool = False) -> None:
        self.opt = planner.options
        self.limits = planner.limits
        self.theta = planner.calibration.theta_per_pinch_rad
        self.m = planner.limits.max_pinches
        self.prep = prep
        self.n = prep.n
        self.feeds = prep.feeds_mm
        self.rng = rng
        self.kernels = kernels_for(self.n)
        self.nlp = relaxed_nlp(self.n, self.opt.nlp)
        self.count = _Counter()
        self.candidates = 0
        self.moves = 0
        self.best_start = 0
        self.free_feeds = free_feeds
        # the whole input target in the working frame (free feeds resample it)
        poly = (prep.input_points_mm - prep.origin_mm) @ prep.rotation.T
        poly[0] = 0.0
        self.polyline = poly
        self.lumen = None if lumen is None else lumen.transformed(prep.rotation,
                                                                  prep.origin_mm)
        self.penalty: LumenPenalty | None = None
        self.pool: list[Candidate] = []
        self.kept: list[Candidate] = []

    # -------------------------------------------------------------- relaxed stage --
    def _solve(self, u0: np.ndarray, target: np.ndarray) -> RelaxedSolution:
        return self.count.add(self.nlp.solve(u0, target, self.feeds, self.theta, self.m))

    def _starts(self, target: np.ndarray) -> list[np.ndarray]:
        n, m = self.n, self.m
        lra = lra_bend_vectors(target, self.theta, m)
        starts = [lra]
        rolls, mags = bend_vectors_to_commands(lra)
        for i in range(1, self.opt.relaxed_starts):
            if i % 2 == 1:  # random
                r = self.rng.uniform(-math.pi, math.pi, n)
                a = self.rng.uniform(0.0, 0.5 * m, n)
            else:  # the analytic start, jittered
                r = rolls + self.rng.normal(0.0, 0.5, n)
                a = np.clip(mags * self.rng.uniform(0.7, 1.3, n), 0, m)
            starts.append(commands_to_bend_vectors(r, a))
        return starts

    def relax(self, target: np.ndarray) -> tuple[RelaxedSolution, float]:
        """Best relaxed solution over the seeded starts, and its cost (mm^2)."""
        best, best_cost = None, math.inf
        for i, u0 in enumerate(self._starts(target)):
            sol = self._solve(u0, target)
            cost = self._cost_u(sol.u, target)
            if cost < best_cost * (1 - 1e-9):
                best, best_cost, self.best_start = sol, cost, i
            if best_cost < _EXACT_FIT_COST:
                break
        return best, best_cost

    def _cost_u(self, u: np.ndarray, target: np.ndarray) -> float:
        rolls, mags = bend_vectors_to_commands(u)
        prob = self._problem(target)
        return float(prob.cost(rolls, mags)[0])

    def _problem(self, target: np.ndarray) -> Problem:
        return Problem(self.kernels, target, self.feeds, self.theta, self.m,
                       lumen=self.penalty)

    def relax_rigid(self, x: np.ndarray) -> tuple[RelaxedSolution, float, np.ndarray,
                                                   np.ndarray, np.ndarray]:
        """Relaxed NLP alternated with a Kabsch fit of the target ``x`` onto the shape.

        Seeds: the target as given and the target turned so that its first chord is +z
        (a seed only; the fit then moves it freely).
        """
        seeds = [np.eye(3)]
        chord = x[1] - x[0]
        seeds.append(rotation_to_z(chord))
        best = None
        for rot0 in seeds:
            rot, trans = rot0, np.zeros(3)
            target = x @ rot.T + trans
            sol, cost = self.relax(target)
            for _ in range(self.opt.rigid_rounds):
                pts = forward_points_bend_vectors(sol.u, self.theta, self.feeds)
                rot, trans = kabsch(x, pts)
                target = x @ rot.T + trans
                new = self._solve(sol.u, target)
                new_cost = self._cost_u(new.u, target)
                done = new_cost > cost - 1e-10 * cost - 1e-20
                if new_cost <= cost:
                    sol, cost = new, new_cost
                if done:
                    break
            pts = forward_points_bend_vectors(sol.u, self.theta, self.feeds)
            rot, trans = kabsch(x, pts)
            target = x @ rot.T + trans
            cost = self._cost_u(sol.u, target)
            if best is None or cost < best[1]:
                best = (sol, cost, target, rot, trans)
        return best

    # -------------------------------------------------------------- rounding stage --
    def round(self, problem: Problem, u: np.ndarray
              ) -> tuple[Candidate, Candidate, np.ndarray]:
        """Best rounded candidate, the naive+polish one, and the relaxed rolls."""
        opt = self.opt
        rolls, mags = bend_vectors_to_commands(u)
        rolls = fill_undefined_rolls(rolls, mags)
        naive = naive_counts(mags, self.m)
        if opt.effort != "legacy":
            return self.search(problem, mags, rolls, naive)
        pool = [naive, sum_up_counts(mags, self.m),
                *box_candidates(problem, mags, rolls, max_free=opt.screen_free,
                                keep=opt.screen_keep)]
        unique: dict[bytes, np.ndarray] = {}
        for c in pool:
            unique.setdefault(c.tobytes(), c)
        counts = list(unique.values())
        polished = polish_many(problem, counts, [rolls] * len(counts), self.rng,
                               starts=opt.polish_starts, jitter=opt.roll_jitter_rad,
                               max_iter=12)
        self.candidates += len(polished)
        naive_polished = polished[0]
        seen = {c.counts.tobytes(): c for c in polished}
        self.moves = 0
        ranked = sorted(polished, key=lambda c: c.cost)
        if ranked[0].cost > _EXACT_FIT_COST:  # an exact fit cannot be improved on
            for cand in ranked[: opt.local_search_from]:
                before = len(seen)
                _, moves = local_search(problem, cand, rolls, self.rng,
                                        starts=opt.polish_starts,
                                        jitter=opt.roll_jitter_rad, max_moves=opt.max_moves,
                                        top=opt.local_search_top, seen=seen)
                self.moves += moves
                self.candidates += len(seen) - before
        if ranked[0].cost > _EXACT_FIT_COST and opt.deep_candidates > 0:
            # the best few count vectors, rolls from many kicked starts; then search on
            top = sorted(seen.values(), key=lambda c: c.cost)[: opt.deep_candidates]
            deep = deep_polish(problem, top, self.rng, starts=opt.deep_starts)
            for cand in deep:
                seen[cand.counts.tobytes()] = cand
            improved = [d for d, t in zip(deep, top, strict=True) if d.cost < t.cost]
            if improved:
                _, moves = local_search(problem, min(improved, key=lambda c: c.cost), rolls,
                                        self.rng, starts=opt.polish_starts,
                                        jitter=opt.roll_jitter_rad,
                                        max_moves=opt.max_moves, top=opt.local_search_top,
                                        seen=seen)
                self.moves += moves
        self.pool = list(seen.values())
        best = self.refine(problem, min(seen.values(), key=lambda c: c.cost))
        return best, naive_polished, rolls

    def search(self, problem: Problem, mags: np.ndarray, rolls: np.ndarray,
               naive: np.ndarray) -> tuple[Candidate, Candidate, np.ndarray]:
        """Count search of :mod:`._search`; naive rounding + polish competes too."""
        opt = self.opt
        naive_polished = polish_many(problem, [naive], [rolls], self.rng,
                                     starts=opt.polish_starts, jitter=opt.roll_jitter_rad,
                                     max_iter=12)[0]
        if naive_polished.cost <= _EXACT_FIT_COST:  # an exact fit cannot be improved on
            self.candidates += 1
            self.pool = [naive_polished]
            return self.refine(problem, naive_polished), naive_polished, rolls
        ranked, evaluated, moves = search_counts(problem, mags, rolls, self.rng,
                                                 EFFORTS[opt.effort],
                                                 extra=[naive_polished])
        self.candidates += evaluated
        self.moves = moves
        self.pool = ranked  # the lumen stage re-polishes the best few of these
        return self.refine(problem, ranked[0]), naive_polished, rolls

    def refine(self, problem: Problem, cand: Candidate) -> Candidate:
        """Polish one candidate to full precision from its own rolls."""
        out = polish_rolls(self.kernels, cand.counts[None], cand.rolls[None], self.theta,
                           self.feeds, problem.target, max_iter=30, rtol=1e-10,
                           lumen=problem.lumen)
        if out.cost[0] <= cand.cost:
            return Candidate(cand.counts, out.x[0], float(out.cost[0]))
        return cand

    def keep_inside(self, problem: Problem, cand: Candidate, *, rounds: int = 3,
                    max_iter: int = 30, rtol: float = 1e-10) -> Candidate:
        """Refresh the lumen model at a candidate's shape and re-polish until the model
        (now corrected against the wall there) agrees that it keeps the clearance.

        Returns the candidate with its cost including the penalty (0 penalty when it
        keeps the clearance plus the penalty's buffer everywhere).
        """
        model = self.penalty.model
        for _ in range(rounds):
            change = model.refresh(self._points(cand.counts, cand.rolls))
            cost = float(problem.cost(cand.rolls, cand.counts)[0])
            if cost <= cand.cost * (1 + 1e-12):  # no penalty at this shape: inside
                return Candidate(cand.counts, cand.rolls, cost)
            out = polish_rolls(self.kernels, cand.counts[None], cand.rolls[None], self.theta,
                               self.feeds, problem.target, max_iter=max_iter, rtol=rtol,
                               lumen=problem.lumen)
            cand = Candidate(cand.counts, out.x[0], float(out.cost[0]))
            if change < FEASIBILITY_TOLERANCE_MM:
                break
        return cand

    def _rank(self, problem: Problem, cand: Candidate) -> tuple[bool, float]:
        """Plans that keep the clearance first, then by fit (mean squared error, mm^2);
        plans that do not, by their violation (mm). The penalty only steers polishing."""
        if self._violates(problem, cand):
            return True, float(problem.violation(cand.rolls, cand.counts)[0])
        fit = self.kernels.cost(np.atleast_2d(cand.rolls),
                                np.atleast_2d(np.asarray(cand.counts, dtype=float)),
                                self.theta, problem.feeds, problem.target)
        return False, float(fit[0])

    def _violates(self, problem: Problem, cand: Candidate) -> bool:
        return bool(problem.violation(cand.rolls, cand.counts)[0] > FEASIBILITY_TOLERANCE_MM)

    def refine_feeds(self, problem: Problem, cand: Candidate
                     ) -> tuple[Candidate, Problem, dict[str, Any]]:
        """Counts fixed: re-optimise rolls and feeds (and keep the lumen) by the NLP, put
        the feeds on the grid, polish the rolls there; keep it if it beats ``cand``."""
        model = None if self.penalty is None else self.penalty.model
        ref = refine_counts(self, cand.counts, cand.rolls, model)
        self.count.solves += ref.solves
        self.count.iterations += ref.iterations
        old_feeds = self.feeds
        self.feeds = ref.feeds
        new_problem = self._problem(ref.target)
        rolls = bend_vectors_to_commands(ref.solution.u)[0]
        start = Candidate(cand.counts, rolls, float(new_problem.cost(rolls, cand.counts)[0]))
        new = self.refine(new_problem, start)
        if self.penalty is not None:
            new = self.keep_inside(new_problem, new)
        if self._rank(new_problem, new) < self._rank(problem, cand):
            return new, new_problem, ref.feeds_info
        self.feeds = old_feeds
        if model is not None:  # back to the model at the kept candidate
            model.refresh(self._points(cand.counts, cand.rolls))
        return cand, problem, ref.feeds_info

    def refit_rigid(self, x: np.ndarray, best: Candidate
                    ) -> tuple[Candidate, np.ndarray, np.ndarray, np.ndarray]:
        """Alternate roll polish (counts fixed) and Kabsch fit."""
        rot, trans = kabsch(x, self._points(best.counts, best.rolls))
        target = x @ rot.T + trans
        cand = best
        for _ in range(self.opt.rigid_rounds):
            out = polish_rolls(self.kernels, cand.counts[None], cand.rolls[None], self.theta,
                               self.feeds, target)
            new = Candidate(cand.counts, out.x[0], float(out.cost[0]))
            rot_n, trans_n = kabsch(x, self._points(new.counts, new.rolls))
            target_n = x @ rot_n.T + trans_n
            cost_n = float(self._problem(target_n).cost(new.rolls, new.counts)[0])
            if not cost_n < cand.cost * (1 - 1e-10):
                if cost_n <= cand.cost:
                    cand, rot, trans, target = (Candidate(new.counts, new.rolls, cost_n),
                                                rot_n, trans_n, target_n)
                break
            cand, rot, trans, target = (Candidate(new.counts, new.rolls, cost_n), rot_n,
                                        trans_n, target_n)
        return cand, target, rot, trans

    def _joint_rms(self, snapped: Any, counts: np.ndarray, target: np.ndarray) -> float:
        """RMS over the joints (base left out) of a snapped plan, mm, without penalty."""
        pts = self._points(counts, snapped.rolls + snapped.gamma)
        return float(np.sqrt(np.mean(np.sum((pts[1:] - target[1:]) ** 2, axis=1))))

    def _points(self, counts: np.ndarray, rolls: np.ndarray) -> np.ndarray:
        return forward_points(rolls, np.asarray(counts, dtype=float) * self.theta, self.feeds)

    # ------------------------------------------------------------------ the run --
    def execute(self, *, align: str, exact: bool, times: dict[str, float]) -> dict[str, Any]:
        opt, prep = self.opt, self.prep
        t = time.perf_counter()
        x = prep.points_mm
        if align == "base":
            relaxed, relaxed_cost = self.relax(x)
            target, rot, trans = x, np.eye(3), np.zeros(3)
        else:
            relaxed, relaxed_cost, target, rot, trans = self.relax_rigid(x)
        times["relaxed"] = time.perf_counter() - t
        constrained = None
        u_relaxed = relaxed.u
        if self.lumen is not None or (self.free_feeds and relaxed_cost > _EXACT_FIT_COST):
            t = time.perf_counter()
            constrained = constrained_relax(self, relaxed.u, free_feeds=self.free_feeds,
                                            lumen=self.lumen)
            self.count.solves += constrained.solves
            self.count.iterations += constrained.iterations
            self.feeds = constrained.feeds
            target = x = constrained.target
            u_relaxed = constrained.solution.u
            relaxed_cost = constrained.solution.cost
            if constrained.model is not None:
                self.penalty = LumenPenalty(constrained.model)
            times["constrained"] = time.perf_counter() - t

        t = time.perf_counter()
        # the discrete search on the fit alone; then the best few count vectors keep the
        # lumen (penalised polish), and the best of those by fit + penalty wins
        penalty, self.penalty = self.penalty, None
        problem = self._problem(target)
        best, naive_polished, relaxed_rolls = self.round(problem, u_relaxed)
        self.penalty = penalty
        searched = (self.feeds.copy(), target)  # what the pool was polished on
        if penalty is not None:
            problem = self._problem(target)
            pool = sorted(self.pool, key=lambda c: c.cost)[:_LUMEN_CANDIDATES]
            if not any(np.array_equal(c.counts, best.counts) for c in pool):
                pool.insert(0, best)
            kept = [self.keep_inside(problem, c, rounds=1, max_iter=15, rtol=1e-6)
                    for c in pool]
            self.kept = sorted(kept, key=lambda c: self._rank(problem, c))
            best = self.keep_inside(problem, min(kept, key=lambda c: self._rank(problem, c)))
            if problem.violation(best.rolls, best.counts)[0] > 0.0 or \
                    best.cost > float(self.kernels.cost(
                        best.rolls[None], best.counts[None].astype(float), self.theta,
                        self.feeds, target)[0]) * (1 + 1e-9):
                # no count vector of the pool keeps the clearance: search on the
                # penalised problem (counts that give room), then keep it inside
                seen = {c.counts.tobytes(): c for c in kept}
                found, moves = local_search(problem, best, relaxed_rolls, self.rng,
                                            starts=self.opt.polish_starts,
                                            jitter=self.opt.roll_jitter_rad,
                                            max_moves=self.opt.max_moves,
                                            top=self.opt.local_search_top, seen=seen)
                self.moves += moves
                best = self.keep_inside(problem, found)
            naive_polished = self.keep_inside(problem, naive_polished)
            # the model was last refreshed at another candidate: back to the winner
            penalty.model.refresh(self._points(best.counts, best.rolls))
        times["rounding"] = time.perf_counter() - t
        if constrained is not None:
            t = time.perf_counter()
            refined, refined_problem, info = self.refine_feeds(problem, best)
            if self.penalty is not None and self._violates(refined_problem, refined):
                # the winner cannot be kept inside: the next count vectors of the pool,
                # each with its rolls and feeds re-optimised under the constraint
                base_problem, base_feeds = problem, self.feeds
                for cand in self.kept[1:_LUMEN_RETRIES + 1]:
                    self.feeds = base_feeds
                    alt, alt_problem, alt_info = self.refine_feeds(base_problem, cand)
                    if self._rank(alt_problem, alt) < self._rank(refined_problem, refined):
                        refined, refined_problem, info = alt, alt_problem, alt_info
                    if not self._violates(refined_problem, refined):
                        break
                self.feeds = refined_problem.feeds
                self.penalty.model.refresh(self._points(refined.counts, refined.rolls))
            if refined is not best:
                best, problem, target = refined, refined_problem, refined_problem.target
                naive_polished = best  # the naive plan was planned on other feeds
                constrained.feeds_info = {**constrained.feeds_info, "after_counts": info}
            times["refine_feeds"] = time.perf_counter() - t
        rounding: dict[str, Any] = {}
        exact_vectors = 0
        if exact:
            t = time.perf_counter()
            ex = exact_search(problem, relaxed_rolls, self.rng, starts=opt.exact_starts,
                              jitter=opt.roll_jitter_rad)
            exact_vectors = ex.n_vectors
            rounding["heuristic_objective_rms_mm"] = math.sqrt(max(best.cost, 0.0))
            rounding["exact_objective_rms_mm"] = math.sqrt(max(ex.best.cost, 0.0))
            if ex.best.cost < best.cost:
                best = ex.best
            times["exact"] = time.perf_counter() - t
        if align == "rigid":
            t = time.perf_counter()
            best, target, rot, trans = self.refit_rigid(x, best)
            problem = self._problem(target)
            times["rigid_refit"] = time.perf_counter() - t

        t = time.perf_counter()
        step = self.limits.roll_step_rad
        snapped = snap_to_grid(problem, best.counts, best.rolls, step,
                               free_gauge=opt.free_gauge)
        counts = best.counts
        if align == "base" and not np.array_equal(naive_polished.counts, best.counts):
            alt = snap_to_grid(problem, naive_polished.counts, naive_polished.rolls, step,
                               free_gauge=opt.free_gauge)
            if alt.cost < snapped.cost:  # guarantee: never worse than naive + polish
                snapped, counts = alt, naive_polished.counts
        naive_c = naive_counts(bend_vectors_to_commands(u_relaxed)[1], self.m)
        naive_snap = snap_to_grid(problem, naive_c, relaxed_rolls, step,
                                  free_gauge=opt.free_gauge, max_passes=0)
        naive_pol_snap = snap_to_grid(problem, naive_polished.counts, naive_polished.rolls,
                                      step, free_gauge=opt.free_gauge)
        times["grid"] = time.perf_counter() - t

        # final plan in the plan frame: the target turned by -gamma about the shaft
        gamma = snapped.gamma
        turn = rz(-gamma)
        target_plan = target @ turn.T
        commands = CommandSequence(tuple(float(r) for r in snapped.rolls),
                                   tuple(int(c) for c in counts),
                                   tuple(float(f) for f in self.feeds))
        commands.check_limits(self.limits)
        predicted = forward_points(np.array(commands.rolls_rad),
                                   np.asarray(commands.counts, dtype=float) * self.theta,
                                   np.array(commands.feeds_mm))
        errors = ShapeErrors.from_per_point(
            np.linalg.norm(predicted[1:] - target_plan[1:], axis=1))
        lumen_out = None
        if self.lumen is not None:
            t = time.perf_counter()
            working = predicted @ turn  # plan frame -> working frame
            model = self.penalty.model
            model.refresh(working)
            lumen_out = lumen_report(self.lumen, model, working, self.feeds, turn,
                                     constrained.solution.lumen_multipliers)
            lumen_out["relaxed_violation_mm"] = constrained.solution.slack
            lumen_out["hardware_active"] = _hardware_active(commands, self.limits)
            times["lumen_report"] = time.perf_counter() - t

        t = time.perf_counter()
        pool = self.kept or sorted(self.pool, key=lambda c: c.cost)
        alternatives = (runners_up(self, pool, *searched, counts) if align == "base"
                        else ())
        times["alternatives"] = time.perf_counter() - t

        # lower bound: re-solve the relaxation from the final plan
        t = time.perf_counter()
        lb_cost = min(relaxed_cost, snapped.cost)
        if relaxed_cost > snapped.cost and constrained is None:  # missed it: re-solve
            u_final = commands_to_bend_vectors(snapped.rolls + gamma, counts)
            again = self._solve(u_final, target)
            lb_cost = min(lb_cost, self._cost_u(again.u, target))
        times["lower_bound"] = time.perf_counter() - t

        if align == "base":
            full_rot = turn @ prep.rotation
            alignment = Alignment("base", full_rot, -full_rot @ prep.origin_mm, gamma, 0.0)
        else:
            full_rot = turn @ rot @ prep.rotation
            full_trans = turn @ (trans - rot @ prep.rotation @ prep.origin_mm)
            alignment = Alignment("rigid", full_rot, full_trans, 0.0,
                                  float(np.linalg.norm(target_plan[0])))
        rounding.update({
            "naive_rms_mm": self._joint_rms(naive_snap, naive_c, target),
            "naive_polished_rms_mm": self._joint_rms(naive_pol_snap, naive_polished.counts,
                                                     target),
        })
        objective = snapped.cost
        if self.penalty is not None:  # the penalty's share, for the report
            rounding["objective_penalty"] = float(problem.cost(snapped.rolls + gamma,
                                                               counts)[0]) - float(
                self.kernels.cost(np.atleast_2d(snapped.rolls + gamma),
                                  np.atleast_2d(np.asarray(counts, dtype=float)),
                                  self.theta, self.feeds, target)[0])
        status = relaxed.status if constrained is None else constrained.solution.status
        solver = {
            "status": status, "iterations": relaxed.iterations,
            "best_start": self.best_start,
            "nlp_solves": self.count.solves, "nlp_iterations": self.count.iterations,
            "candidates": self.candidates, "local_search_moves": self.moves,
            "exact": exact, "exact_vectors": exact_vectors,
            "objective_rms_mm": math.sqrt(max(objective, 0.0)),
            "stage_times_s": times,
        }
        return {
            "commands": commands, "alignment": alignment, "predicted": predicted,
            "target": target_plan, "errors": errors,
            "relaxed_rms": math.sqrt(max(lb_cost, 0.0)),
            "rounding": rounding, "solver": solver, "lumen": lumen_out,
            "feeds": None if constrained is None else constrained.feeds_info,
            "alternatives": alternatives,
        }


def _hardware_active(commands: CommandSequence, limits: HardwareLimits) -> dict[str, Any]:
    """Segments (1 = most distal) whose count or feed sits at a hardware bound."""
    tol = 1e-9
    return {
        "pinches_at_max": [k + 1 for k, c in enumerate(commands.counts)
                           if c == limits.max_pinches],
        "feeds_at_min": [k + 1 for k, f in enumerate(commands.feeds_mm)
                         if f <= limits.feed_min_mm + tol],
        "feeds_at_max": [k + 1 for k, f in enumerate(commands.feeds_mm)
                         if f >= limits.feed_max_mm - tol],
    }


def plan_tip(target_points_mm: Any, *, calibration: Calibration,
             limits: HardwareLimits | None = None, segment_length_mm: float | None = None,
             wire: Wire | None = None, align: str = "base",
             shaft_direction: np.ndarray | None = None, joints: bool = False,
             exact: bool = False, rng: np.random.Generator | None = None,
             options: PlannerOptions | None = None,
             provenance: dict[str, Any] | None = None, lumen: Lumen | None = None,
             free_feeds: bool = False, effort: str | None = None) -> PlanResult:
    """Plan a tip shape in one call; see :meth:`Planner.plan` for the parameters.

    ``effort`` ("default", "thorough" or "legacy", see :class:`PlannerOptions`)
    overrides ``options.effort``.

    Examples
    --------
    >>> import numpy as np
    >>> from plancore import Calibration, HardwareLimits, paper_shape, predict_shape
    >>> cal = Calibration.from_degrees(7.263)
    >>> target = predict_shape(paper_shape("C"), cal)
    >>> plan = plan_tip(target, calibration=cal, limits=HardwareLimits(max_pinches=3))
    >>> plan.counts
    (1, 1, 1, 1, 1, 1, 1, 1, 1, 1)
    """
    if effort is not None:
        options = replace(PlannerOptions() if options is None else options, effort=effort)
    return Planner(calibration, limits, options).plan(
        target_points_mm, segment_length_mm=segment_length_mm, wire=wire, align=align,
        shaft_direction=shaft_direction, joints=joints, exact=exact, rng=rng,
        provenance=provenance, lumen=lumen, free_feeds=free_feeds)

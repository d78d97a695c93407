"""The study's endpoint: does the executed tip enter the target branch, pushed from a guide
catheter in the distal ICA, and over which torques?

Per case (:func:`navigate_case`):

1. the scene: a guide catheter tip 25 mm before the target branch leaves the path
   (``navigation.scene_from_target(start="catheter")``), the lumen as the
   centerline-radius tube model for the virtual population (whose meshes are exact tube
   unions) or the mesh's signed distance for real meshes;
2. selection, with equal freedom for every comparator: each family's candidates
   (every size and placement of C, S, Angled, Hook; continuous J radius; free one- and
   two-bend hand shapes by grid and Nelder-Mead) are screened by the shape fit with free
   depth and torque (:mod:`cohort._screen`). For the standard families (C, S, Angled,
   Hook, J) the ``screen_candidates`` best are then pushed, as nominal shapes, at
   ``screen_rolls`` proximal rolls (the first at the fit's torque), and the one entering
   the target at the most rolls is the family's tip (ties: the better fit), its torque
   the middle of its widest successful arc (else the fit's torque): their size and
   placement are chosen by the navigation endpoint. The free hand shapes take the
   screening model's best shape and torque (their continuous parameters are too many to
   search by navigation within the budget);
3. evaluation: every tip (the RMS-planned tip at the plan's torque, each family's choice,
   the paper's helix, the straight wire) is realised ``draws`` times (robot-shaped:
   executed with the Table I noise; hand-shaped: the hand-shaping scatter; straight:
   exact) and each realisation is pushed at ``rolls`` proximal rolls, the first at the
   tip's chosen torque. A straight wire is symmetric about its axis: one run stands for
   every roll.

Per tip the row gets: success at the chosen torque, the torque window (fraction of rolls
that enter; its arcs), whether any roll enters (reach), the peak wall and tip forces, the
screening fit and the shape RMS to the window (secondary), CPU time.
"""

from __future__ import annotations

import math
import time
import zlib
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from plancore import Calibration, HardwareLimits, Wire
from plancore.execution import ExecutionNoise

from ._screen import (
    Fit,
    WindowFit,
    best_distinct,
    j_candidates,
    one_bend_candidates,
    two_bend_candidates,
)
from ._shapes import (
    ROBOT_FAMILIES,
    STANDARD_FAMILIES,
    StudyTip,
    helix_tip,
    robot_candidates,
    straight_tip,
)

# every tip of the study, in table order
TIP_KEYS = ("planned", "navplan", *ROBOT_FAMILIES, "J", "hand1", "hand2", "helix",
            "straight")
SELECTED_FAMILIES = (*ROBOT_FAMILIES, "J", "hand1", "hand2")
# families whose candidates the navigation chooses among (the others: the screening model)
SCREENED_FAMILIES = STANDARD_FAMILIES


@dataclass(frozen=True)
class NavigationDesign:
    """How the navigation endpoint is measured (see the module docstring)."""

    rolls: int = 6
    draws: int = 1
    screen_rolls: int = 3
    screen_candidates: int = 2
    start: str = "catheter"
    # the navigation-planned tip (``plan-tip --objective navigate``'s choice, screened at
    # ``screen_rolls`` and checked at ``rolls`` rolls): about doubles a case's cost
    navigation_planned: bool = False

    def identity(self) -> dict[str, Any]:
        return asdict(self)


def _rng(seed: int, case_id: str, tip: str) -> np.random.Generator:
    """The draws of one tip in one case (independent of the other tips)."""
    return np.random.default_rng([int(seed), zlib.crc32(case_id.encode()),
                                  zlib.crc32(tip.encode())])


@dataclass
class Sweep:
    """One tip's evaluation: per draw, the runs at the rolls (the first at the torque)."""

    tip: StudyTip
    roll_rad: float
    runs: list[list[Any]]
    cpu_s: float


def _push(scene: Any, points: np.ndarray, mech: Any, rolls: np.ndarray) -> list[Any]:
    """One push run per roll; a run the simulation cannot finish (an exception) is an
    ``error`` outcome with its message, so that the case keeps its other runs."""
    from navigation import RunResult, push_run  # noqa: PLC0415

    out = []
    for r in rolls:
        try:
            out.append(push_run(scene, points, mech, float(r)))
        except Exception as exc:  # noqa: BLE001 - recorded as the run's outcome
            out.append(RunResult("error", f"{type(exc).__name__}: {exc}", "", None, 0.0,
                                 [float(r)], 0.0, 0.0, 0.0, []))
    return out


def _screen(scene: Any, mech: Any, candidates: list[tuple[Fit, StudyTip]],
            n_rolls: int) -> tuple[Fit, StudyTip, float, float]:
    """The candidate entering at the most of ``n_rolls`` rolls (nominal shape); returns its
    fit, the tip, its torque (rad) and the screened window fraction."""
    from navigation import TorqueWindow  # noqa: PLC0415

    best = None
    for fit, tip in candidates:
        rolls = fit.torque_rad + np.arange(n_rolls) * (2 * np.pi / n_rolls)
        runs = _push(scene, tip.points, mech, rolls)
        win = TorqueWindow(np.mod(rolls, 2 * np.pi),
                           np.array([r.success for r in runs], dtype=bool))
        key = (win.fraction, -fit.rms_mm)
        if best is None or key > best[0]:
            roll = win.best_roll_rad()
            best = (key, fit, tip, fit.torque_rad if roll is None else roll, win.fraction)
    _, fit, tip, roll, frac = best
    return fit, tip, roll, frac


def _evaluate(scene: Any, mech: Any, tip: StudyTip, roll_rad: float,
              design: NavigationDesign, calibration: Calibration, noise: ExecutionNoise,
              rng: np.random.Generator) -> Sweep:
    t0 = time.process_time()
    rolls = roll_rad + np.arange(design.rolls) * (2 * np.pi / design.rolls)
    runs = []
    for _ in range(design.draws):
        pts = tip.realise(calibration, noise, rng)
        if tip.shaped_by == "none":  # symmetric about its axis
            runs.append(_push(scene, pts, mech, rolls[:1]) * design.rolls)
        else:
            runs.append(_push(scene, pts, mech, rolls))
    return Sweep(tip, roll_rad, runs, time.process_time() - t0)


def _arcs_text(rolls: np.ndarray, success: np.ndarray) -> str:
    from navigation import TorqueWindow  # noqa: PLC0415

    arcs = TorqueWindow(np.mod(rolls, 2 * np.pi), success).arcs_deg()
    return " ".join(f"{a:.0f}-{b:.0f}" for a, b in arcs)


_MARKS = {"success": "+", "wrong_branch": "w", "stalled": "s", "buckled": "b",
          "force_limit": "f", "left_region": "l", "not_reached": "n", "timeout": "t",
          "error": "e"}


def sweep_columns(key: str, sw: Sweep, n_rolls: int) -> dict[str, Any]:
    """The row's ``nav_KEY_*`` columns of one tip's evaluation."""
    ok = np.array([[r.success for r in draw] for draw in sw.runs], dtype=bool)
    rolls = sw.roll_rad + np.arange(n_rolls) * (2 * np.pi / n_rolls)
    flat = [r for draw in sw.runs for r in draw]
    hit = [r.peak_tip_n for r in flat if r.success]
    return {
        f"nav_{key}_family": sw.tip.family, f"nav_{key}_label": sw.tip.label,
        f"nav_{key}_shaped_by": sw.tip.shaped_by,
        f"nav_{key}_roll_deg": math.degrees(sw.roll_rad) % 360.0,
        f"nav_{key}_success": float(ok[:, 0].mean()),
        f"nav_{key}_window": float(ok.mean()),
        f"nav_{key}_reach": float(ok.any(axis=1).mean()),
        f"nav_{key}_arcs_deg": _arcs_text(rolls, ok[0]),
        f"nav_{key}_outcomes": "|".join("".join(_MARKS.get(r.outcome, "?") for r in d)
                                        for d in sw.runs),
        f"nav_{key}_peak_contact_n": max(r.peak_contact_n for r in flat),
        f"nav_{key}_peak_tip_n": max(r.peak_tip_n for r in flat),
        f"nav_{key}_peak_tip_success_n": max(hit) if hit else math.nan,
        f"nav_{key}_cpu_s": sw.cpu_s,
        f"nav_{key}_error": next((r.detail for r in flat if r.outcome == "error"), ""),
    }


def _candidates(family: str, fit: WindowFit, wire: Wire, calibration: Calibration,
                limits: HardwareLimits, k: int) -> list[tuple[Fit, StudyTip]]:
    if family in ROBOT_FAMILIES:
        cands = robot_candidates(family, wire, calibration, limits)
        return best_distinct([(fit(c.points), c) for c in cands], k)
    if family == "J":
        return j_candidates(fit, wire.shaped_length_mm, k)
    if family == "hand1":
        return one_bend_candidates(fit, wire.shaped_length_mm, k)
    return two_bend_candidates(fit, wire.shaped_length_mm, k)


def _navigation_planned(target: Any, scene: Any, plan: Any, mechanics: Any,
                        noise: ExecutionNoise, design: NavigationDesign, field_source: str,
                        seed: int, case_id: str) -> tuple[StudyTip, float]:
    """The tip ``plan-tip --objective navigate`` would choose (the same library call, the
    study's roll counts, no perturbation draws), and its torque: the candidate's roll
    about the shaft plus the middle of its widest window (the RMS-optimal plan's torque
    when nothing enters)."""
    import navigation  # noqa: PLC0415
    from navigation._objective import candidates, choose_by_navigation  # noqa: PLC0415

    from ._shapes import planned_study_tip  # noqa: PLC0415

    cheap = scene if field_source == "centerlines" else navigation.scene_from_target(
        target, start=design.start, field_source="centerlines")
    cands = candidates(plan.commands, plan.predicted_points_mm, plan.global_roll_rad,
                       plan.errors.rms, target.base_frame_points, plan.wire,
                       plan.calibration, plan.limits, plan.alternatives)
    choice = choose_by_navigation(
        cands, screen_scene=cheap, full_scene=scene, scene_factory=None,
        calibration=plan.calibration, mechanics=mechanics, noise=noise,
        seed=int(_rng(seed, case_id, "navplan").integers(0, 2**31)),
        screen_rolls=design.screen_rolls, rolls=design.rolls, robust_draws=0, jobs=1)
    best = choice.chosen
    roll = best.candidate.nominal_roll_rad
    if best.window is not None and best.window.best_roll_rad() is not None:
        roll += best.window.best_roll_rad()
    tip = planned_study_tip(best.candidate.commands, plan.calibration,
                            f"navigation-planned: {best.candidate.name}", "navplan")
    return tip, float(roll)


def navigate_case(target: Any, planned: StudyTip, planned_roll_rad: float, *, case_id: str,
                  seed: int, wire: Wire, calibration: Calibration, limits: HardwareLimits,
                  mechanics: Any, noise: ExecutionNoise, design: NavigationDesign,
                  field_source: str, plan: Any = None) -> dict[str, Any]:
    """The navigation columns of one case (see the module docstring).

    Parameters
    ----------
    target : anatomy.AnatomyTarget of the case; planned : the RMS-planned tip (its
        commands), planned_roll_rad : the plan's torque (rad)
    case_id, seed : fix every draw; wire, calibration, limits : what tips are made with;
    mechanics : plancore.mechanics.WireMechanics; noise : the robot's execution noise
    design : rolls, draws, screening; field_source : "centerlines" or "mesh"
    plan : the case's plancore.planner.PlanResult (its runners-up are candidates of the
        navigation-planned tip, ``design.navigation_planned``)
    """
    import navigation  # noqa: PLC0415

    t0 = time.process_time()
    w0 = time.perf_counter()
    scene = navigation.scene_from_target(target, start=design.start,
                                         field_source=field_source)
    t_scene = time.process_time() - t0
    fit = WindowFit(target, wire.shaped_length_mm)
    row: dict[str, Any] = {"nav_start_arc_mm": scene.insertion.get("arc_mm"),
                           "nav_origin_arc_mm": scene.insertion.get("origin_arc_mm"),
                           "nav_target": scene.route.target_name,
                           "nav_field": field_source, "nav_time_scene_cpu_s": t_scene}
    chosen: dict[str, tuple[StudyTip, float]] = {"planned": (planned, planned_roll_rad)}
    row["nav_planned_fit_rms_mm"] = fit(planned.points).rms_mm
    t1 = time.process_time()
    for fam in SELECTED_FAMILIES:
        if fam in SCREENED_FAMILIES:
            cands = _candidates(fam, fit, wire, calibration, limits,
                                design.screen_candidates)
            f, tip, roll, frac = _screen(scene, mechanics, cands, design.screen_rolls)
        else:
            f, tip = _candidates(fam, fit, wire, calibration, limits, 1)[0]
            roll, frac = f.torque_rad, math.nan
        chosen[fam] = (tip, roll)
        row[f"nav_{fam}_fit_rms_mm"] = f.rms_mm
        row[f"nav_{fam}_fit_depth_mm"] = f.depth_mm
        row[f"nav_{fam}_screen_window"] = frac
    row["nav_time_screen_cpu_s"] = time.process_time() - t1
    helix = helix_tip(wire, calibration)
    chosen["helix"] = (helix, fit(helix.points).torque_rad)
    chosen["straight"] = (straight_tip(wire.shaped_length_mm), 0.0)
    if design.navigation_planned and plan is not None:
        t3 = time.process_time()
        chosen["navplan"] = _navigation_planned(target, scene, plan, mechanics, noise, design,
                                                field_source, seed, case_id)
        row["nav_navplan_name"] = chosen["navplan"][0].label
        row["nav_time_navplan_cpu_s"] = time.process_time() - t3
    t2 = time.process_time()
    sweeps: dict[str, Sweep] = {}
    for key in TIP_KEYS:
        if key not in chosen:
            continue
        tip, roll = chosen[key]
        sweeps[key] = _evaluate(scene, mechanics, tip, roll, design, calibration, noise,
                                _rng(seed, case_id, key))
        row.update(sweep_columns(key, sweeps[key], design.rolls))
        row[f"nav_{key}_rms_mm"] = _rms_at_base(tip.points, target.base_frame_points)
    row["nav_time_evaluate_cpu_s"] = time.process_time() - t2
    row.update(best_standard_columns(row))
    row["nav_runs"] = _count_runs(design, len(SCREENED_FAMILIES), sweeps)
    row["nav_cpu_s"] = time.process_time() - t0
    row["nav_wall_s"] = time.perf_counter() - w0
    return row


def _count_runs(design: NavigationDesign, n_families: int, sweeps: dict[str, Sweep]) -> int:
    screened = n_families * design.screen_candidates * design.screen_rolls
    return screened + sum(
        design.draws * (1 if s.tip.shaped_by == "none" else design.rolls)
        for s in sweeps.values())


def _rms_at_base(points: np.ndarray, target_base: np.ndarray) -> float:
    """Shape RMS to the window every 1 mm, base at its start, best torque (the old study's
    measure; a secondary column)."""
    from plancore.metrics import arc_length, resample_at_arc_length, shape_errors  # noqa: PLC0415
    from plancore.standard_tips import best_torque, rotate_about_shaft  # noqa: PLC0415

    pts = np.asarray(points, dtype=float)
    length = float(arc_length(pts)[-1])
    pts = resample_at_arc_length(pts, np.linspace(0.0, length, int(round(length)) + 1))
    return shape_errors(rotate_about_shaft(pts, best_torque(pts, target_base)),
                        target_base).rms


def best_standard_columns(row: dict[str, Any]) -> dict[str, Any]:
    """The best standard tip of a case: the family whose chosen tip entered at the most
    screening rolls (ties: the better shape fit), decided before the evaluation; and,
    for comparison, the family with the widest evaluated window (an optimistic bound:
    picked after the fact)."""
    fams = [f for f in STANDARD_FAMILIES if f"nav_{f}_window" in row]
    if not fams:
        return {}
    pick = max(fams, key=lambda f: (row[f"nav_{f}_screen_window"],
                                    -row[f"nav_{f}_fit_rms_mm"]))
    oracle = max(fams, key=lambda f: (row[f"nav_{f}_window"], row[f"nav_{f}_success"]))
    out: dict[str, Any] = {"nav_std_family": pick, "nav_stdbest_family": oracle}
    for label, fam in (("std", pick), ("stdbest", oracle)):
        for m in ("label", "success", "window", "reach", "peak_tip_n"):
            out[f"nav_{label}_{m}"] = row[f"nav_{fam}_{m}"]
    return out

"""Choosing the tip by navigation: candidates, a cheap screen, the full check, robustness.

:func:`choose_by_navigation` is what ``plan-tip --objective navigate`` calls:

1. candidates the robot can shape: the RMS-optimal plan, its runners-up in the planner's
   own count search (other count vectors close in RMS, on the hardware grid:
   ``PlanResult.alternatives``), the paper's helix family (roll steps +-30 / +-45 / +-60
   deg, 1 or 2 pinches) and the paper shapes C, S, Angled, Hook at every pinch count;
2. a screen of all of them with the cheap model (the centerline-radius field, 1 mm steps,
   1 / 2 mm pieces) from the same insertion point, in two stages: every candidate at
   every other one of ``screen_rolls`` rolls, then the RMS-optimal plan and the best
   :data:`SCREEN_FINALISTS` at the rest;
3. the best ``keep`` of the screen and the RMS-optimal plan through the full model (the
   mesh field, 0.5 mm steps, ``rolls`` rolls), each roll with its own seeded execution of
   the commands under the profile's execution noise (the tip as the robot makes it);
4. the choice: the widest torque window, then the higher success probability under
   perturbation (:func:`robustness`), then the lower peak wall force, then RMS. A
   candidate that never succeeds is never chosen over one that does; when none succeeds
   the result says so and why.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from plancore import Calibration, CommandSequence, HardwareLimits, Wire, predict_shape
from plancore.execution import TABLE_I_NOISE, ExecutionNoise, execute
from plancore.mechanics import WireMechanics
from plancore.shapes import helix_shape, paper_shape
from plancore.standard_tips import PAPER_FAMILIES, best_torque

from ._insertion import SimSettings
from ._newton import NewtonSettings
from ._run import RunLimits
from ._scene import NavigationScene
from ._sweep import TorqueWindow, default_jobs, run_many

SCREEN_SETTINGS = SimSettings(step_mm=1.0, newton=NewtonSettings(tol_n_mm=5e-3))
SCREEN_PIECES = {"tip_piece_mm": 1.0, "shaft_piece_mm": 2.0}
HELIX_STEPS_DEG = (45.0, -45.0, 30.0, -30.0, 60.0, -60.0)
# candidates screened at every screen roll (the rest at every other one)
SCREEN_FINALISTS = 4


@dataclass(frozen=True)
class Candidate:
    """A robot-shapeable tip: its commands, nominal shape (base frame, mm) and roll."""

    name: str
    commands: CommandSequence
    points: np.ndarray
    nominal_roll_rad: float
    rms_mm: float
    source: str


@dataclass
class Score:
    """How one candidate navigates: screen fraction, full torque window (rolls x executed
    draws), success probability under perturbation, peak forces."""

    candidate: Candidate
    screen_fraction: float
    window: TorqueWindow | None = None
    success_rate: float = 0.0
    robust: float | None = None
    peak_contact_n: float = float("inf")
    outcomes: list[str] = field(default_factory=list)

    def key(self) -> tuple:
        full = self.success_rate if self.window is not None else -1.0
        return (-full, -(self.robust or 0.0), self.peak_contact_n, self.candidate.rms_mm)

    def to_dict(self) -> dict:
        c = self.candidate
        return {"name": c.name, "source": c.source, "rms_mm": round(c.rms_mm, 4),
                "screen_fraction": round(self.screen_fraction, 4),
                "window": None if self.window is None else self.window.to_dict(),
                "success_rate": round(self.success_rate, 4),
                "robust_success": None if self.robust is None else round(self.robust, 4),
                "peak_contact_n": None if not np.isfinite(self.peak_contact_n)
                else round(self.peak_contact_n, 4), "outcomes": self.outcomes}


@dataclass
class NavigationChoice:
    """The chosen candidate, the RMS-optimal one, every score, and the advice in words."""

    chosen: Score
    rms_optimal: Score
    scores: list[Score]
    advice: dict
    cpu_s: float
    wall_s: float
    seed: int

    def to_dict(self) -> dict:
        return {"objective": "navigate", "seed": self.seed, "chosen": self.chosen.to_dict(),
                "rms_optimal": self.rms_optimal.to_dict(),
                "candidates": [s.to_dict() for s in self.scores], **self.advice,
                "cpu_s": round(self.cpu_s, 2), "wall_s": round(self.wall_s, 2)}


def candidates(rms_commands: CommandSequence, rms_points: np.ndarray, rms_roll_rad: float,
               rms_mm: float, target_base: np.ndarray, wire: Wire, calibration: Calibration,
               limits: HardwareLimits, alternatives: Sequence[Any] = ()) -> list[Candidate]:
    """The RMS-optimal plan, its runners-up, the helix family and the paper shapes.

    ``alternatives``: the planner's runners-up (``PlanResult.alternatives``: commands on
    the hardware grid, their roll about the shaft and fit RMS), each its own candidate.
    """
    from plancore.kinematics import forward_points  # noqa: PLC0415
    from plancore.metrics import shape_errors  # noqa: PLC0415

    out = [Candidate("RMS-optimal plan", rms_commands, np.asarray(rms_points, float),
                     float(rms_roll_rad), float(rms_mm), "planner")]
    theta = calibration.theta_per_pinch_rad
    for i, alt in enumerate(alternatives, start=1):
        cmd = alt.commands
        pts = forward_points(np.array(cmd.rolls_rad), np.asarray(cmd.counts, float) * theta,
                             np.array(cmd.feeds_mm))
        out.append(Candidate(f"planner runner-up {i} (counts {' '.join(map(str, cmd.counts))})",
                             cmd, pts, float(alt.global_roll_rad), float(alt.fit_rms_mm),
                             "planner"))
    n, l = wire.n_segments, wire.segment_length_mm
    shapes: list[tuple[str, CommandSequence, str]] = []
    for step in HELIX_STEPS_DEG:
        for m in (1, 2):
            if m <= limits.max_pinches:
                shapes.append((f"helix {step:+g} deg x{m}",
                               helix_shape(n=n, pinches=m, segment_length_mm=l, step_deg=step),
                               "helix"))
    for fam in PAPER_FAMILIES:
        for m in range(1, limits.max_pinches + 1):
            shapes.append((f"{fam} x{m}", paper_shape(fam, n=n, pinches=m,
                                                      segment_length_mm=l), fam))
    for name, cmd, src in shapes:
        pts = predict_shape(cmd, calibration)
        g = best_torque(pts, target_base)
        c, s = np.cos(g), np.sin(g)
        rot = pts @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]]).T
        out.append(Candidate(name, cmd, pts, g, float(shape_errors(rot, target_base).rms),
                             src))
    return out


def _sweep(scene: NavigationScene, tips: list[np.ndarray], rolls: np.ndarray,
           mech: WireMechanics, settings: SimSettings | None, pieces: dict,
           jobs: int) -> list:
    """One run per (tip, roll) pair, in parallel; returns the RunResults in order."""
    items = [(None, t, mech, float(r), RunLimits(), settings, "push", None, pieces)
             for t, r in zip(tips, rolls, strict=True)]
    return run_many(scene, items, jobs)


def executed_shapes(cand: Candidate, calibration: Calibration, noise: ExecutionNoise,
                    rng: np.random.Generator, k: int) -> list[np.ndarray]:
    """``k`` shapes of the candidate as the robot makes it (seeded draws of the noise)."""
    return [execute(cand.commands, calibration, noise, rng).points for _ in range(k)]


def robustness(scene_factory, cand: Candidate, roll_rad: float, calibration: Calibration,
               mech: WireMechanics, rng: np.random.Generator, draws: int,
               jobs: int) -> float:
    """Success probability at ``roll_rad`` under seeded perturbations: the vessel rotated
    up to 10 deg about the insertion point, the insertion point moved up to 2 mm along the
    vessel and up to 2 mm across it (within the lumen), the bend per pinch drawn from the
    calibration's +-1 sigma interval, friction from 0.02 to 0.1 (cheap model)."""
    scenes, tips, mechs = [], [], []
    for _ in range(draws):
        scene = scene_factory(float(rng.uniform(-2.0, 2.0)))
        axis = rng.normal(size=3)
        axis -= (axis @ scene.clamp_frame[:, 2]) * scene.clamp_frame[:, 2]
        axis /= np.linalg.norm(axis)
        tilt = np.deg2rad(rng.uniform(0.0, 10.0))
        R = _axis_angle(axis, tilt)
        r_lumen = float(scene.field.phi(scene.clamp_point[None])[0])
        across = min(2.0, max(r_lumen - mech.radius_mm - 0.1, 0.0)) * rng.uniform(0, 1)
        shift = across * _unit_perp(scene.clamp_frame, rng)
        scenes.append(replace(scene, clamp_frame=R @ scene.clamp_frame,
                              clamp_point=scene.clamp_point + shift))
        theta = calibration.theta_per_pinch_rad + calibration.theta_std_rad * rng.uniform(-1, 1)
        tips.append(predict_shape(cand.commands, replace(calibration,
                                                         theta_per_pinch_rad=theta)))
        mechs.append(replace(mech, friction=float(rng.uniform(0.02, 0.1))))
    items = [(s, t, m, roll_rad, RunLimits(), SCREEN_SETTINGS, "push", None, SCREEN_PIECES)
             for s, t, m in zip(scenes, tips, mechs, strict=True)]
    return float(np.mean([r.success for r in run_many(None, items, jobs)]))


def _axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def _unit_perp(frame: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    a = rng.uniform(0, 2 * np.pi)
    return np.cos(a) * frame[:, 0] + np.sin(a) * frame[:, 1]


@dataclass
class _ScreenRuns:
    success: list[np.ndarray]  # per candidate, per roll: entered the target
    cpu_s: float


def _screen(scene: NavigationScene, cands: list[Candidate], rolls: np.ndarray,
            mech: WireMechanics, jobs: int) -> _ScreenRuns:
    """Every candidate at every roll with the cheap model."""
    pairs = [(c, r) for c in cands for r in rolls]
    runs = _sweep(scene, [c.points for c, _ in pairs], np.array([r for _, r in pairs]),
                  mech, SCREEN_SETTINGS, SCREEN_PIECES, jobs)
    k = len(rolls)
    return _ScreenRuns([np.array([r.success for r in runs[i * k:(i + 1) * k]], float)
                        for i in range(len(cands))], sum(r.cpu_s for r in runs))


def _ranked(success: list[np.ndarray], cands: list[Candidate]) -> list[int]:
    """Candidates by screen fraction, then RMS."""
    return sorted(range(len(cands)), key=lambda i: (-float(np.mean(success[i])),
                                                    cands[i].rms_mm))


def choose_by_navigation(cands: list[Candidate], *, screen_scene: NavigationScene,
                         full_scene: NavigationScene, scene_factory, calibration: Calibration,
                         mechanics: WireMechanics, noise: ExecutionNoise, seed: int = 0,
                         screen_rolls: int = 8, rolls: int = 12, keep: int = 1,
                         robust_draws: int = 6, jobs: int | None = None,
                         min_lumen_radius_mm: float | None = None) -> NavigationChoice:
    """Screen every candidate, check the best ``keep`` and the first (RMS-optimal) one fully,
    and choose (module docstring). ``scene_factory(shift_mm)`` builds the cheap scene with
    the insertion point moved along the path (for :func:`robustness`)."""
    t0 = (time.process_time(), time.perf_counter())
    jobs = default_jobs() if jobs is None else jobs
    rng = np.random.default_rng(seed)
    # two stages: every candidate at every other screen roll, then the finalists (the
    # RMS-optimal plan and the best few) at the rest too; the others keep the fraction of
    # the first half (35 candidates at 8 rolls: 160 cheap runs instead of 280)
    s_rolls = np.arange(screen_rolls) * (2 * np.pi / screen_rolls)
    first, second = s_rolls[0::2], s_rolls[1::2]
    fractions = _screen(screen_scene, cands, first, mechanics, jobs)
    cpu = fractions.cpu_s
    order = _ranked(fractions.success, cands)
    finalists = [0] + [i for i in order if i != 0][:SCREEN_FINALISTS + keep - 1]
    if len(second):
        more = _screen(screen_scene, [cands[i] for i in finalists], second, mechanics, jobs)
        cpu += more.cpu_s
        for k, i in enumerate(finalists):
            fractions.success[i] = np.concatenate([fractions.success[i], more.success[k]])
    scores = [Score(c, float(np.mean(fractions.success[i]))) for i, c in enumerate(cands)]
    final = set(finalists)
    order = sorted(range(len(scores)), key=lambda i: (i not in final,
                                                      -scores[i].screen_fraction,
                                                      scores[i].candidate.rms_mm))
    full = [0] + [i for i in order if i != 0][:keep]
    f_rolls = np.arange(rolls) * (2 * np.pi / rolls)
    for i in full:
        sc = scores[i]
        shapes = executed_shapes(sc.candidate, calibration, noise, rng, rolls)
        # the roll is the proximal roll on top of the candidate's own torque
        res = _sweep(full_scene, shapes, f_rolls + sc.candidate.nominal_roll_rad, mechanics,
                     None, {}, jobs)
        cpu += sum(r.cpu_s for r in res)
        sc.window = TorqueWindow(f_rolls, np.array([r.success for r in res]))
        sc.success_rate = sc.window.fraction
        sc.peak_contact_n = max(r.peak_contact_n for r in res)
        sc.outcomes = [r.outcome for r in res]
    checked = [scores[i] for i in full]
    for sc in checked:
        best = sc.window.best_roll_rad()
        if best is not None and robust_draws > 0:
            sc.robust = robustness(scene_factory, sc.candidate,
                                   best + sc.candidate.nominal_roll_rad, calibration,
                                   mechanics, rng, robust_draws, jobs)
    chosen = min(checked, key=Score.key)
    advice = _advice(chosen, full_scene, min_lumen_radius_mm, mechanics)
    return NavigationChoice(chosen, scores[0], scores, advice,
                            cpu + time.process_time() - t0[0], time.perf_counter() - t0[1],
                            seed)


def _advice(chosen: Score, scene: NavigationScene, min_radius: float | None,
            mech: WireMechanics) -> dict:
    """The navigation plan in numbers and words."""
    route = scene.route
    if chosen.window is None or chosen.success_rate == 0.0:
        if min_radius is not None and min_radius <= mech.radius_mm + 0.05:
            why = (f"the {route.target_name} is narrower ({2 * min_radius:.2f} mm) than the "
                   f"wire ({mech.diameter_mm:.2f} mm) allows")
        else:
            why = (f"no candidate entered the {route.target_name} in simulation: its takeoff "
                   "turns more than this wire can follow from this insertion point")
        return {"feasible": False, "why": why,
                "instructions": f"No tip was found that reaches the {route.target_name}: {why}."}
    w = chosen.window
    roll = float(np.rad2deg(w.best_roll_rad())) % 360.0
    total = (roll + np.rad2deg(chosen.candidate.nominal_roll_rad)) % 360.0
    arcs = ", ".join(f"{a:.0f} to {b:.0f}" for a, b in w.arcs_deg())
    entry = route.origin_s
    wrong = sorted({o for o in chosen.outcomes if o != "success"})
    text = (f"Turn the shaft to {total:.0f} deg (clockwise seen from the operator, from the "
            f"loading orientation), then push; the tip should enter the {route.target_name} "
            f"after about {entry:.0f} mm of feed. Rolls that work in simulation: {arcs} deg "
            f"around that. If it goes astray ({', '.join(wrong) or 'none seen'}), pull back "
            "5 mm and turn by half the window before pushing again.")
    return {"feasible": True, "push_roll_deg": round(total, 1),
            "window_arcs_deg": w.arcs_deg(), "window_fraction": round(w.fraction, 4),
            "expected_entry_mm": round(entry, 1), "instructions": text}


def choose_for_target(target, plan, mechanics: WireMechanics, *, start=None,
                      field_source: str = "mesh", rolls: int = 12, seed: int = 0,
                      jobs: int | None = None,
                      noise: ExecutionNoise | None = None) -> NavigationChoice:
    """:func:`choose_by_navigation` on an anatomy target, from its RMS-optimal ``plan``
    (a :class:`plancore.planner.PlanResult`): the scenes, the candidates, the noise."""
    from ._anatomy import scene_from_target  # noqa: PLC0415
    from ._scene import shifted  # noqa: PLC0415

    full = scene_from_target(target, start=start, field_source=field_source)
    s0 = float(full.insertion["arc_mm"])
    back = min(2.0, s0)
    # the cheap model starts 2 mm earlier so the insertion point can move +-2 mm along
    cheap = scene_from_target(target, start=s0 - back, field_source="centerlines")
    cands = candidates(plan.commands, plan.predicted_points_mm, plan.global_roll_rad,
                       plan.errors.rms, target.base_frame_points, plan.wire,
                       plan.calibration, plan.limits, plan.alternatives)
    route = full.route
    beyond = route.path.radii[route.path.s > route.origin_s]
    return choose_by_navigation(
        cands, screen_scene=shifted(cheap, back), full_scene=full,
        scene_factory=lambda d: shifted(cheap, back + d), calibration=plan.calibration,
        mechanics=mechanics, noise=noise or TABLE_I_NOISE, seed=seed,
        rolls=rolls, jobs=jobs, min_lumen_radius_mm=float(beyond.min()) if len(beyond)
        else None)

"""Plan -> motor-level steps: the paper's six-step roll-bend-advance cycle per segment.

For segment k = 1..n (distal first), following the paper's section "Guidewire Shaping
Robot Design" and model.md:

====  =========================================================================
step  what it does
====  =========================================================================
0     (segment 1 only) load: clamp closed, Stabilizer and jaws open, carriage
      home, then feed delta_1 so that segment 1 protrudes past the bend point
1     (i) open the Stabilizer and the Carriage jaws
2     (ii) roll the Drive Nozzle to the absolute angle phi_k
3     (iii) close the Stabilizer                               (only if m_k > 0)
4     (iv) one step per pinch p = 1..m_k: jaws to beta, carriage forward by the
      pinch stroke (the bend), dwell, jaws open, carriage home   (only if m_k > 0)
5     (v) retract the carriage, open the Stabilizer            (only if m_k > 0)
6     (vi) close the Carriage on the wire and feed delta_(k+1): jaws grip, clamp
      opens, carriage forward by delta_(k+1), clamp closes, jaws open, carriage
      home                                                     (only if k < n)
====  =========================================================================

A feed always happens with the wire held by the jaws and released by the nozzle clamp,
and the wire is held by the clamp, the Stabilizer or the jaws at every moment. Every
step has a stable id ``(segment, step, pinch)`` (pinch 0 for non-pinch steps) and an
ordinal (its index in the program); the firmware executes a step only once.

Motor units: ``R`` nozzle motor position (absolute microsteps, signed by the profile's
direction), ``X`` stage position (absolute microsteps from home), ``C``/``S``/``J``
servo angles in degrees (nozzle clamp, Stabilizer, Carriage jaws), ``D`` dwell in ms.
Rolls are absolute nozzle positions: the representative of ``phi_k + 2 pi j`` that
needs the least travel, or, when the profile limits roll travel, the cheapest sequence
that stays inside it (dynamic programming over the representatives: unwinding).
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from typing import Any

from ._errors import RobotError
from ._plan import CheckedPlan
from ._profile import RobotProfile

AXES = ("C", "S", "J", "R", "X", "D")
SERVO_AXES = {"C": ("nozzle", "clamp"), "S": ("stabilizer", "Stabilizer"),
              "J": ("carriage", "jaws")}


@dataclass(frozen=True, order=True)
class StepId:
    """Stable id of a step: segment k (1 = distal), step 0..6 of its cycle, pinch p."""

    segment: int
    step: int
    pinch: int = 0

    def __str__(self) -> str:
        return f"{self.segment}.{self.step}.{self.pinch}"

    @classmethod
    def parse(cls, text: str) -> StepId:
        parts = text.split(".")
        if len(parts) != 3 or not all(p.isdigit() for p in parts):
            raise ValueError(f"step id {text!r}: expected SEGMENT.STEP.PINCH, e.g. 3.4.1")
        return cls(*(int(p) for p in parts))


@dataclass(frozen=True)
class Move:
    """One actuator target: ``axis`` in :data:`AXES`, ``value`` int (R, X, D) or float."""

    axis: str
    value: int | float

    def text(self) -> str:
        return f"{self.axis}={self.value!r}"


@dataclass(frozen=True)
class Step:
    """One idempotent firmware step.

    Attributes
    ----------
    ordinal : int, index in the program (0-based), the firmware's execution order
    id : StepId
    moves : tuple of Move, executed left to right
    meaning : str, what the step does physically
    physical : tuple of str, each move in physical units (not part of equality)
    duration_s : float, estimated execution time, s (not part of equality)
    """

    ordinal: int
    id: StepId
    moves: tuple[Move, ...]
    meaning: str
    physical: tuple[str, ...] = field(default=(), compare=False)
    duration_s: float = field(default=0.0, compare=False)

    @property
    def is_pinch(self) -> bool:
        return self.id.pinch > 0


@dataclass(frozen=True)
class Program:
    """A compiled plan.

    Attributes
    ----------
    plan : CheckedPlan
    profile : RobotProfile
    steps : tuple of Step
    settings : dict, firmware settings sent before the steps (``SET`` line)
    nozzle_positions : (n,) int, roll grid index of each segment's roll (model sign)
    roll_executed_rad : (n,) float, rad, absolute nozzle angle executed (unwrapped)
    roll_error_rad : (n,) float, rad, plan phi_k minus executed, wrapped to (-pi, pi]
    feed_steps : (n,) int, stage microsteps of delta_k
    feed_error_mm : (n,) float, mm, plan delta_k minus executed
    """

    plan: CheckedPlan
    profile: RobotProfile
    steps: tuple[Step, ...]
    settings: dict[str, int]
    nozzle_positions: tuple[int, ...]
    roll_executed_rad: tuple[float, ...]
    roll_error_rad: tuple[float, ...]
    feed_steps: tuple[int, ...]
    feed_error_mm: tuple[float, ...]

    @property
    def n_segments(self) -> int:
        return len(self.nozzle_positions)

    @property
    def pinch_ids(self) -> tuple[StepId, ...]:
        return tuple(s.id for s in self.steps if s.is_pinch)

    @property
    def duration_s(self) -> float:
        return sum(s.duration_s for s in self.steps)

    @property
    def identity(self) -> str:
        """SHA-256 (hex) of what the robot does: the job's identity.

        Taken over the motor-level steps (which fix the commands as executed: nozzle
        positions, pinch counts and level, feeds), the firmware settings, the plan's
        calibration and the profile's SHA-256, and nothing else: re-planning the same
        target gives the same identity under a new plan checksum (solver timings, file
        paths), so a job is recognised whichever file it comes from.
        """
        cal = self.plan.calibration
        body = {"format": "tipplan.job-identity", "version": 1,
                "profile_sha256": self.profile.sha256,
                "calibration": {"theta_per_pinch_rad": cal.theta_per_pinch_rad,
                                "beta_deg": self.plan.pinch_level.beta_deg},
                "settings": self.settings,
                "steps": [[str(s.id), *(mv.text() for mv in s.moves)] for s in self.steps]}
        text = json.dumps(body, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode("ascii")).hexdigest()

    def segment_end_ordinals(self) -> tuple[int, ...]:
        """Ordinal of the last step of each segment (index 0 = segment 1)."""
        last: dict[int, int] = {}
        for s in self.steps:
            last[s.id.segment] = s.ordinal
        return tuple(last[k] for k in range(1, self.n_segments + 1))


def wrap_angle(angle: float) -> float:
    """Angle wrapped to (-pi, pi], rad."""
    w = math.remainder(angle, 2 * math.pi)
    return math.pi if w == -math.pi else w


def plan_rolls(rolls_rad: tuple[float, ...] | list[float], step_rad: float,
               travel_rad: float | None) -> tuple[list[int], list[float]]:
    """Absolute nozzle grid positions for the rolls phi_k, least travel first.

    Parameters
    ----------
    rolls_rad : (n,) float, rad, absolute rolls in the wire's material frame
    step_rad : float, rad, nozzle angle of one motor microstep
    travel_rad : float or None, rad, total travel centred on the load position

    Returns
    -------
    positions : (n,) int, grid index (angle = index * step_rad), starting from 0
    errors : (n,) float, rad, phi_k - index * step_rad wrapped to (-pi, pi]
    """
    turn = 2 * math.pi
    if travel_rad is None:
        positions, prev = [], 0
        for phi in rolls_rad:
            # representatives phi + 2 pi j on either side of the current position
            j0 = math.floor((prev * step_rad - phi) / turn)
            cands = [round((phi + turn * j) / step_rad) for j in (j0, j0 + 1)]
            # least travel; a tie (half a turn) goes the positive way
            prev = min(cands, key=lambda c, p=prev: (abs(c - p), -c))
            positions.append(prev)
    else:
        positions = _rolls_within_travel(rolls_rad, step_rad, travel_rad)
    errors = [wrap_angle(phi - pos * step_rad) for phi, pos in zip(rolls_rad, positions,
                                                                    strict=True)]
    return positions, errors


def _rolls_within_travel(rolls_rad: Any, step_rad: float, travel_rad: float) -> list[int]:
    limit = math.floor(0.5 * travel_rad / step_rad + 1e-9)
    turn = 2 * math.pi
    layers: list[list[int]] = []
    for phi in rolls_rad:
        lo = math.ceil((-limit * step_rad - phi) / turn) - 1
        hi = math.floor((limit * step_rad - phi) / turn) + 1
        cands = sorted({round((phi + turn * j) / step_rad) for j in range(lo, hi + 1)})
        cands = [c for c in cands if -limit <= c <= limit] or [
            max(-limit, min(limit, round(phi / step_rad)))]
        layers.append(cands)
    # Viterbi over representatives: total |travel| from the load position 0
    cost = {c: abs(c) for c in layers[0]}
    back: list[dict[int, int]] = []
    for cands in layers[1:]:
        new, arg = {}, {}
        for c in cands:
            best = min(cost, key=lambda p, c=c: (cost[p] + abs(c - p), -p))
            new[c], arg[c] = cost[best] + abs(c - best), best
        cost, back = new, [*back, arg]
    end = min(cost, key=lambda c: (cost[c], -c))
    path = [end]
    for arg in reversed(back):
        path.append(arg[path[-1]])
    return path[::-1]


def compile_plan(plan: CheckedPlan, profile: RobotProfile) -> Program:
    """Compile a checked plan into the robot's step program (see module docstring)."""
    cmds = plan.commands
    n = cmds.n
    step_rad = profile.roll_step_rad
    positions, roll_err = plan_rolls(cmds.rolls_rad, step_rad, profile.roll_travel_rad)
    spm = profile.stage_steps_per_mm
    feed_steps = [profile.mm_to_stage_steps(f) for f in cmds.feeds_mm]
    if min(feed_steps) < 1 or max(feed_steps) > profile.stage_travel_steps:
        raise RobotError(f"plan: a feed is outside the stage's travel of profile "
                         f"{profile.name!r} (1..{profile.stage_travel_steps} steps)")
    feed_err = [f - s / spm for f, s in zip(cmds.feeds_mm, feed_steps, strict=True)]

    s = profile.settings
    clamp_closed, clamp_open = s["nozzle"]["clamp_closed_deg"], s["nozzle"]["clamp_open_deg"]
    stab_open, stab_closed = s["stabilizer"]["open_deg"], s["stabilizer"]["closed_deg"]
    jaw_open, jaw_grip = s["carriage"]["jaw_open_deg"], s["carriage"]["jaw_grip_deg"]
    beta = plan.pinch_level.beta_deg
    stroke, dwell = profile.pinch_stroke_steps, int(s["timing"]["pinch_dwell_ms"])
    direction = profile.roll_direction

    def feed_moves(steps: int) -> list[Move]:
        return [Move("J", jaw_grip), Move("C", clamp_open), Move("X", steps),
                Move("C", clamp_closed), Move("J", jaw_open), Move("X", 0)]

    raw: list[tuple[StepId, list[Move], str]] = [(
        StepId(1, 0), [Move("C", clamp_closed), Move("S", stab_open), Move("J", jaw_open),
                       Move("X", 0), *feed_moves(feed_steps[0])],
        f"load: carriage home, then feed delta_1 = {feed_steps[0] / spm:.4f} mm to expose "
        "segment 1")]
    for i in range(n):
        k, m = i + 1, cmds.counts[i]
        raw.append((StepId(k, 1), [Move("S", stab_open), Move("J", jaw_open)],
                    f"(i) segment {k}: open Stabilizer and Carriage"))
        raw.append((StepId(k, 2), [Move("R", direction * positions[i])],
                    f"(ii) segment {k}: roll nozzle to phi_{k} = "
                    f"{math.degrees(positions[i] * step_rad):.4f} deg"))
        if m > 0:
            raw.append((StepId(k, 3), [Move("S", stab_closed)],
                        f"(iii) segment {k}: close Stabilizer"))
            for p in range(1, m + 1):
                raw.append((StepId(k, 4, p),
                            [Move("J", beta), Move("X", stroke), Move("D", dwell),
                             Move("J", jaw_open), Move("X", 0)],
                            f"(iv) segment {k}: pinch {p} of {m} at beta = {beta:g} deg"))
            raw.append((StepId(k, 5), [Move("X", 0), Move("J", jaw_open), Move("S", stab_open)],
                        f"(v) segment {k}: retract carriage, open Stabilizer"))
        if k < n:
            raw.append((StepId(k, 6), feed_moves(feed_steps[i + 1]),
                        f"(vi) segment {k}: close Carriage, feed delta_{k + 1} = "
                        f"{feed_steps[i + 1] / spm:.4f} mm"))

    half_step = 0.5 * step_rad + 1e-9
    for i, err in enumerate(roll_err):
        if step_rad > 0 and abs(err) > half_step:  # float precision lost (a huge roll)
            raise RobotError(f"plan refused: segment {i + 1}'s roll cannot be executed to "
                             f"within half a nozzle step (off by {math.degrees(err):.3f} deg); "
                             "re-plan it")
    max_steps = profile.max_job_steps
    if len(raw) > max_steps:
        raise RobotError(f"plan refused: the job has {len(raw)} steps, more than the "
                         f"{max_steps} of profile {profile.name!r} ([limits] max_job_steps)")
    settings = firmware_settings(profile)
    state = initial_positions(profile)
    steps = []
    for ordinal, (sid, moves, meaning) in enumerate(raw):
        duration = estimate_duration_s(moves, state, settings)
        steps.append(Step(ordinal, sid, tuple(moves), meaning,
                          physical=tuple(describe_move(mv, profile) for mv in moves),
                          duration_s=duration))
    total_s = sum(s.duration_s for s in steps)
    if total_s > 60.0 * profile.max_job_minutes:
        raise RobotError(f"plan refused: the job would take about {total_s / 60:.0f} min, "
                         f"more than the {profile.max_job_minutes:g} min of profile "
                         f"{profile.name!r} ([limits] max_job_minutes)")
    return Program(plan=plan, profile=profile, steps=tuple(steps), settings=settings,
                   nozzle_positions=tuple(positions),
                   roll_executed_rad=tuple(p * step_rad for p in positions),
                   roll_error_rad=tuple(roll_err), feed_steps=tuple(feed_steps),
                   feed_error_mm=tuple(feed_err))


def firmware_settings(profile: RobotProfile) -> dict[str, int]:
    """Speeds and settle time the firmware needs (the ``SET`` line): steps/s and ms."""
    return {"RV": profile.roll_speed_steps_per_s, "XV": profile.stage_speed_steps_per_s,
            "SV": int(profile.settings["timing"]["servo_settle_ms"])}


def initial_positions(profile: RobotProfile) -> dict[str, float]:
    """Actuator state at the load position (wire in the closed clamp, all else open)."""
    s = profile.settings
    return {"C": s["nozzle"]["clamp_closed_deg"], "S": s["stabilizer"]["open_deg"],
            "J": s["carriage"]["jaw_open_deg"], "R": 0, "X": 0}


def estimate_duration_s(moves: tuple[Move, ...] | list[Move], state: dict[str, float],
                        settings: dict[str, int]) -> float:
    """Execution time of ``moves`` from ``state`` (updated in place), s.

    A servo move waits the settle time only if the angle changes; steppers run at
    constant speed (acceleration is the firmware's business).
    """
    t = 0.0
    for mv in moves:
        if mv.axis == "D":
            t += mv.value / 1000.0
            continue
        old = state[mv.axis]
        if mv.axis == "R":
            t += abs(mv.value - old) / settings["RV"]
        elif mv.axis == "X":
            t += abs(mv.value - old) / settings["XV"]
        elif mv.value != old:
            t += settings["SV"] / 1000.0
        state[mv.axis] = mv.value
    return t


def describe_move(move: Move, profile: RobotProfile) -> str:
    """A move in physical units, e.g. ``"nozzle +45.0000 deg"`` or ``"stage 2.0000 mm"``."""
    if move.axis == "R":
        angle = math.degrees(move.value * profile.roll_direction * profile.roll_step_rad)
        return f"nozzle {angle:+.4f} deg"
    if move.axis == "X":
        return f"stage {move.value / profile.stage_steps_per_mm:.4f} mm"
    if move.axis == "D":
        return f"dwell {move.value} ms"
    section, label = SERVO_AXES[move.axis]
    names = {k: v for k, v in profile.settings[section].items()
             if k.endswith("_deg") and isinstance(v, float)}
    if move.axis == "J":
        names.update({f"pinch beta {lv.beta_deg:g}": lv.beta_deg
                      for lv in profile.pinch_levels})
    role = next((k.removesuffix("_deg") for k, v in names.items() if v == move.value), "?")
    return f"{label} {move.value:g} deg ({role})"

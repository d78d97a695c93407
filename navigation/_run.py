"""One navigation run: push at a fixed roll (or follow a clinician's strategy) to an outcome.

Outcomes (:data:`OUTCOMES`):

- ``success``: the distal end is at least ``success_depth_mm`` (5 mm) along the target
  branch's centerline past where it leaves its parent, inside its lumen;
- ``wrong_branch``: the distal end is in another branch, at least 2 mm outside the path's
  lumen (which one is named);
- ``stalled``: ``stall_window_mm`` of feed advanced the distal end by less than
  ``stall_progress_mm`` along the network, with little slack in the shaft;
- ``buckled``: the same, with the shaft holding more than ``buckle_slack_mm`` of wire
  beyond the distal end's distance along the network (the shaft loops or bows);
- ``force_limit``: the distal 1 mm pressed on the wall harder than the wire's limit;
- ``left_region``: the wire left the modelled part of the vessel (an open end, a hole);
- ``not_reached``: the push limit was reached en route; ``timeout``: the time bound.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from threadpoolctl import threadpool_limits

from plancore.mechanics import WireMechanics

from ._insertion import SimSettings, WireFrame, WireInVessel
from ._scene import NavigationScene
from ._wire import DEFAULT_SHAFT_PIECE_MM, DEFAULT_TIP_PIECE_MM, wire_model

OUTCOMES = ("success", "wrong_branch", "stalled", "buckled", "force_limit", "left_region",
            "not_reached", "timeout")


@dataclass(frozen=True)
class RunLimits:
    """When a run stops short of success (mm, s)."""

    stall_window_mm: float = 8.0
    stall_progress_mm: float = 0.5
    buckle_slack_mm: float = 10.0
    time_limit_s: float = 120.0
    push_limit_mm: float | None = None


@dataclass
class RunResult:
    """The outcome of one run and what happened on the way.

    outcome : one of :data:`OUTCOMES`; detail : a sentence; branch : the branch the distal
    end ended in; entry_mm : insertion at which the distal end passed the target branch's
    origin (None if it did not); inserted_mm : wire fed at the end; rolls_rad : proximal
    rolls used, in order; peak_contact_n, peak_tip_n : largest contact force anywhere and
    on the distal 1 mm, N; max_penetration_mm : deepest the wire's surface went into the
    field's wall; frames : the wire at every saved step; cpu_s, wall_s; stats : solver
    """

    outcome: str
    detail: str
    branch: str
    entry_mm: float | None
    inserted_mm: float
    rolls_rad: list[float]
    peak_contact_n: float
    peak_tip_n: float
    max_penetration_mm: float
    frames: list[WireFrame] = field(repr=False)
    cpu_s: float = 0.0
    wall_s: float = 0.0
    stats: dict = field(default_factory=dict)

    @property
    def success(self) -> bool:
        return self.outcome == "success"

    def summary(self) -> dict:
        """Every number of the run except the frames (JSON-ready)."""
        return {"outcome": self.outcome, "detail": self.detail, "branch": self.branch,
                "entry_mm": None if self.entry_mm is None else round(self.entry_mm, 3),
                "inserted_mm": round(self.inserted_mm, 3),
                "rolls_deg": [round(float(np.rad2deg(r)), 2) for r in self.rolls_rad],
                "peak_contact_n": round(self.peak_contact_n, 4),
                "peak_tip_n": round(self.peak_tip_n, 4),
                "max_penetration_mm": round(self.max_penetration_mm, 4),
                "cpu_s": round(self.cpu_s, 3), "wall_s": round(self.wall_s, 3),
                **self.stats}


class _Watch:
    """Tracks one run's progress and decides when it has an outcome."""

    def __init__(self, scene: NavigationScene, wire: WireInVessel, limits: RunLimits,
                 started: float) -> None:
        self.scene, self.wire, self.limits, self.started = scene, wire, limits, started
        self.best = (-np.inf, wire.s)  # (geodesic progress, insertion at which reached)
        self.entry: float | None = None
        self.where: dict = scene.route.locate(wire.tip)

    def check(self) -> tuple[str, str] | None:
        w, route = self.wire, self.scene.route
        status, where = route.status(w.tip)
        self.where = where
        if self.entry is None and where["on_path"] and where["path_s"] >= route.origin_s \
                and where["path_offset"] <= 0.3:
            self.entry = w.s
        if status == "success":
            return "success", (f"entered the {route.target_name} and advanced "
                               f"{where['path_s'] - route.origin_s:.1f} mm past its origin")
        if status == "wrong_branch":
            return "wrong_branch", f"entered the {where['branch_name']}"
        limit = w.model.mechanics.tip_force_limit_n
        if w.tip_force_n() > limit:
            return "force_limit", (f"the tip pressed {w.tip_force_n():.2f} N on the wall "
                                   f"(limit {limit:g} N)")
        if not w.in_region():
            return "left_region", "the wire left the modelled vessel (an open end or a hole)"
        if where["geodesic"] > self.best[0] + self.limits.stall_progress_mm:
            self.best = (where["geodesic"], w.s)
        if w.s - self.best[1] >= self.limits.stall_window_mm:
            slack = w.s - where["geodesic"]
            if slack > self.limits.buckle_slack_mm:
                return "buckled", (f"{self.limits.stall_window_mm:g} mm of feed did not "
                                   f"advance the tip; {slack:.1f} mm of slack in the shaft")
            return "stalled", (f"{self.limits.stall_window_mm:g} mm of feed did not advance "
                               "the tip")
        if time.perf_counter() - self.started > self.limits.time_limit_s:
            return "timeout", f"stopped after {self.limits.time_limit_s:g} s"
        return None


def new_wire(scene: NavigationScene, tip_points: np.ndarray, mechanics: WireMechanics,
             roll_rad: float, settings: SimSettings | None = None,
             tip_piece_mm: float = DEFAULT_TIP_PIECE_MM,
             shaft_piece_mm: float = DEFAULT_SHAFT_PIECE_MM) -> WireInVessel:
    """A wire with tip ``tip_points`` (base frame, mm) at the scene's catheter exit."""
    model = wire_model(tip_points, mechanics, tip_piece_mm, shaft_piece_mm,
                       length_mm=scene.push_limit_mm + 20.0)
    return WireInVessel(model, scene.field, scene.clamp_point, scene.clamp_frame, roll_rad,
                        settings)


def _result(wire: WireInVessel, watch: _Watch, outcome: str, detail: str, rolls: list[float],
            t0: tuple[float, float]) -> RunResult:
    return RunResult(outcome, detail, watch.where.get("branch_name", ""), watch.entry,
                     wire.s, rolls, wire.peak_contact_n, wire.peak_tip_n,
                     wire.max_penetration_mm, wire.frames, time.process_time() - t0[0],
                     time.perf_counter() - t0[1], wire.stats())


def push_run(scene: NavigationScene, tip_points: np.ndarray, mechanics: WireMechanics,
             roll_rad: float, limits: RunLimits | None = None,
             settings: SimSettings | None = None, **wire_kw) -> RunResult:
    """Push at a fixed proximal roll until an outcome (the roll sweep's run)."""
    with threadpool_limits(1):
        return _push_run(scene, tip_points, mechanics, roll_rad, limits, settings, **wire_kw)


def _push_run(scene: NavigationScene, tip_points: np.ndarray, mechanics: WireMechanics,
              roll_rad: float, limits: RunLimits | None,
              settings: SimSettings | None, **wire_kw) -> RunResult:
    limits = limits or RunLimits()
    t0 = (time.process_time(), time.perf_counter())
    wire = new_wire(scene, tip_points, mechanics, roll_rad, settings, **wire_kw)
    watch = _Watch(scene, wire, limits, t0[1])
    push_limit = limits.push_limit_mm or scene.push_limit_mm
    while wire.s < push_limit:
        wire.push(wire.settings.step_mm)
        verdict = watch.check()
        if verdict is not None:
            return _result(wire, watch, *verdict, [roll_rad], t0)
    return _result(wire, watch, "not_reached",
                   f"fed {push_limit:.0f} mm without reaching the target", [roll_rad], t0)


@dataclass(frozen=True)
class Strategy:
    """A clinician's moves: push; when the tip stalls, buckles or enters a wrong branch,
    pull back ``pullback_mm`` and turn by the next of ``turns_deg``; at most
    ``max_turns`` turns."""

    pullback_mm: float = 6.0
    turns_deg: tuple[float, ...] = (60.0, -120.0, 180.0, -240.0, 300.0, -360.0)
    max_turns: int = 6


def strategy_run(scene: NavigationScene, tip_points: np.ndarray, mechanics: WireMechanics,
                 roll_rad: float, strategy: Strategy | None = None,
                 limits: RunLimits | None = None, settings: SimSettings | None = None,
                 **wire_kw) -> RunResult:
    """Push, and recover by pulling back and turning, as a clinician does."""
    with threadpool_limits(1):
        return _strategy_run(scene, tip_points, mechanics, roll_rad, strategy, limits,
                             settings, **wire_kw)


def _strategy_run(scene: NavigationScene, tip_points: np.ndarray, mechanics: WireMechanics,
                  roll_rad: float, strategy: Strategy | None, limits: RunLimits | None,
                  settings: SimSettings | None, **wire_kw) -> RunResult:
    strategy = strategy or Strategy()
    limits = limits or RunLimits()
    t0 = (time.process_time(), time.perf_counter())
    wire = new_wire(scene, tip_points, mechanics, roll_rad, settings, **wire_kw)
    watch = _Watch(scene, wire, limits, t0[1])
    rolls = [roll_rad]
    push_limit = limits.push_limit_mm or scene.push_limit_mm
    turns = 0
    fed = 0.0
    while fed < push_limit * (1 + strategy.max_turns):
        wire.push(wire.settings.step_mm)
        fed += wire.settings.step_mm
        verdict = watch.check()
        if verdict is None and wire.s < push_limit:
            continue
        outcome, detail = verdict or ("not_reached", f"fed {push_limit:.0f} mm")
        recoverable = outcome in ("wrong_branch", "stalled", "buckled", "not_reached",
                                  "force_limit")
        if outcome == "success" or not recoverable or turns >= strategy.max_turns:
            if outcome != "success" and turns:
                detail += f" after {turns} turn(s)"
            return _result(wire, watch, outcome, detail, rolls, t0)
        back = strategy.pullback_mm + max(0.0, wire.s - (watch.entry or wire.s))
        if outcome == "wrong_branch":
            back += watch.where["path_offset"]
        wire.pull(back)
        wire.turn(np.deg2rad(strategy.turns_deg[turns % len(strategy.turns_deg)]))
        turns += 1
        rolls.append(wire.roll_rad)
        watch.best = (-np.inf, wire.s)
    return _result(wire, watch, "not_reached", "ran out of feed", rolls, t0)

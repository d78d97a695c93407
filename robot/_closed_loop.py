"""Closed-loop streaming: one firmware job whose steps are decided as the wire is measured.

The job has a fixed layout of step slots (``docs/closed_loop.md``): load, then per
segment k (i) open, (ii) roll, (iii) close the Stabilizer, M pinch slots k.4.1..k.4.M,
T trim slots k.4.(M+1)..k.4.(M+T) (each: open, roll, close, one pinch at the profile's
trim level; T = 0 when the profile has no ``trim_pinch_level``), (v) retract and open,
(vi) feed (k < n). Its length is known when the job starts (the
``JOB`` line's nsteps), its content is not: the host streams up to a measurement point
through the sender's core (:func:`robot._sender.send_program` with ``pauses``), takes a
camera frame, lets :class:`plancore.closed_loop.ClosedLoopController` update the wire
estimate and re-plan, and so decides the next steps. An unused pinch slot is a step
with one zero dwell (``D=0``): it moves nothing. Every decision and frame is journalled
(``<plan>.closed-loop.jsonl``) before the steps it decides are sent, so a resumed job
replays the journal, rebuilds the same controller and continues from the last measured
state; the sender's journal and the firmware's ``last`` still guarantee each step once.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from plancore.closed_loop import ClosedLoopController, ClosedLoopOptions, CycleReport

from ._compiler import (
    Move,
    Program,
    Step,
    StepId,
    describe_move,
    estimate_duration_s,
    initial_positions,
    plan_rolls,
)
from ._errors import JournalError
from ._journal import Journal
from ._profile import RobotProfile
from ._sender import SendReport, _refuse_completed, is_same_plan, send_program


class _LazySteps(Sequence):
    """The job's steps: decided ones are real; undecided ones only know their slot id."""

    def __init__(self, ids: list[StepId]) -> None:
        self.ids = ids
        self.decided: dict[int, Step] = {}

    def __len__(self) -> int:
        return len(self.ids)

    def __getitem__(self, i: Any) -> Any:
        if isinstance(i, slice):
            return [self[j] for j in range(*i.indices(len(self)))]
        if i < 0:
            i += len(self)
        step = self.decided.get(i)
        if step is None:  # only its id is known: never sent (the hook decides first)
            return Step(i, self.ids[i], (), "undecided")
        return step


@dataclass(frozen=True)
class ClosedLoopProgram(Program):
    """A :class:`Program` whose identity is the closed-loop job's, not its steps'."""

    closed_loop_identity: str = ""

    @property
    def identity(self) -> str:
        return self.closed_loop_identity


def closed_loop_options(profile: RobotProfile, plan_theta_rad: float,
                        options: ClosedLoopOptions | None = None) -> ClosedLoopOptions:
    """The loop's options with the trim level of ``profile`` (none: trims off).

    The trim's bend is the profile's trim level on the plan's scale: the level's
    calibrated share of a full pinch times the plan's bend per pinch (rad).
    """
    level = profile.trim_pinch_level
    theta = 0.0
    if level is not None:
        theta = (level.calibration.theta_per_pinch_rad * float(plan_theta_rad)
                 / profile.default_pinch_level.calibration.theta_per_pinch_rad)
    return dataclasses.replace(options or ClosedLoopOptions(), trim_theta_rad=theta)


def slot_layout(n: int, max_pinches: int, trims: int = 0) -> list[StepId]:
    """Step ids of a closed-loop job: n segments, M pinch and T trim slots each."""
    ids = [StepId(1, 0)]
    for k in range(1, n + 1):
        ids += [StepId(k, 1), StepId(k, 2), StepId(k, 3)]
        ids += [StepId(k, 4, p) for p in range(1, max_pinches + trims + 1)]
        ids.append(StepId(k, 5))
        if k < n:
            ids.append(StepId(k, 6))
    return ids


class ClosedLoopJob:
    """The pause hook of one closed-loop job (see module docstring).

    Parameters
    ----------
    program : the open-loop compiled plan (settings, profile, initial commands)
    target_mm : (n+1, 3) float, mm, target in the plan frame
    camera : object with ``measure(segments_bent, frame) -> Measurement``
    journal_path : the closed-loop journal (JSON lines)
    options : ClosedLoopOptions
    on_report : called with each CycleReport (per-cycle estimate for the user)
    """

    def __init__(self, program: Program, target_mm: np.ndarray, camera: Any,
                 journal_path: str | os.PathLike, options: ClosedLoopOptions | None = None,
                 on_report: Callable[[CycleReport], None] | None = None) -> None:
        self.base = program
        self.profile = program.profile
        plan = program.plan
        # trims come from the profile: its light level, or none
        self.trim_level = self.profile.trim_pinch_level
        self.options = closed_loop_options(self.profile, plan.calibration.theta_per_pinch_rad,
                                           options)
        if self.options.camera_sigma_mm is None and getattr(camera, "sigma_mm", None):
            # frames must state a noise plausible for this camera (--camera-sigma)
            self.options = dataclasses.replace(self.options,
                                               camera_sigma_mm=float(camera.sigma_mm))
        trim_theta = self.options.trim_theta_rad
        self.limits = self.profile.hardware_limits()
        self.ctrl = ClosedLoopController(target_mm, plan.commands, plan.calibration,
                                         self.limits, self.options)
        self.camera = camera
        self.on_report = on_report
        self.n = plan.commands.n
        self.m = self.limits.max_pinches
        self.t = self.options.max_trims if trim_theta > 0 else 0
        self.ids = slot_layout(self.n, self.m, self.t)
        self.steps = _LazySteps(self.ids)
        self.index = {sid: i for i, sid in enumerate(self.ids)}
        self.path = Path(journal_path)
        self.frames = 0
        self.events: list[dict[str, Any]] = []
        # the camera's noise only screens new frames: a resume may change --camera-sigma
        opts = {k: v for k, v in self.options.to_dict().items() if k != "camera_sigma_mm"}
        ident = hashlib.sha256(json.dumps(
            {"format": "tipplan.closed-loop-job", "version": 1, "plan": plan.sha256,
             "profile": self.profile.sha256, "options": opts,
             "slots": len(self.ids)}, sort_keys=True).encode()).hexdigest()
        self.program = ClosedLoopProgram(
            plan=plan, profile=self.profile, steps=self.steps,  # type: ignore[arg-type]
            settings=program.settings, nozzle_positions=program.nozzle_positions,
            roll_executed_rad=program.roll_executed_rad, roll_error_rad=program.roll_error_rad,
            feed_steps=program.feed_steps, feed_error_mm=program.feed_error_mm,
            closed_loop_identity=ident)
        self.identity = ident
        self.state = initial_positions(self.profile)
        self.rolls_executed: list[float] = []
        self.stop_at = -1  # measurement point the hook waits at
        self.pending: str | None = None  # "measure" after stop_at is streamed

    # -------------------------------------------------------------- journal ----
    def _log(self, event: dict[str, Any]) -> None:
        self.events.append(event)
        with open(self.path, "a", encoding="utf-8") as fh:
            fh.write(json.dumps(event, default=float) + "\n")
            fh.flush()
            os.fsync(fh.fileno())

    def start_fresh(self) -> None:
        self.path.write_text(json.dumps({"kind": "header", "identity": self.identity}) + "\n",
                             encoding="utf-8")
        self._begin_segment()

    def resume(self) -> None:
        """Replay the journal: the same decisions, frames and controller state."""
        try:
            lines = self.path.read_text(encoding="utf-8").splitlines()
            events = [json.loads(x) for x in lines if x.strip()]
        except (OSError, ValueError) as exc:
            raise JournalError(f"closed-loop journal {self.path}: unreadable ({exc}); pass "
                               "--restart with a new wire") from None
        if not events or events[0].get("identity") != self.identity:
            raise JournalError(f"closed-loop journal {self.path} belongs to another job; pass "
                               "--restart with a new wire")
        rep = None
        for ev in events[1:]:
            self.events.append(ev)
            kind = ev["kind"]
            if kind == "segment":
                self.ctrl.replay([ev])
                self._decide_segment_steps(self.ctrl.active)
            elif kind == "frame":
                self.frames += 1
                rep = self.ctrl.observe(_measurement(ev), check_noise=False)
                self._after_frame(rep, log=False)
            elif kind == "pinch":
                self.ctrl.add_pinch()
                self._decide_pinch()
            elif kind == "trim":
                self.ctrl.add_trim(float(ev["roll_rad"]))
                self._decide_trim(float(ev["roll_rad"]))
            elif kind == "finish":
                self.ctrl.finish_segment()
                self._decide_finish()
        decisive = [ev for ev in events if ev.get("kind") != "estimate"]
        if decisive[-1]["kind"] == "frame" and rep is not None:
            self._decide(rep)  # the host stopped between the frame and its decision

    # -------------------------------------------------------------- steps -----
    def _put(self, sid: StepId, moves: list[Move], meaning: str) -> int:
        i = self.index[sid]
        dur = estimate_duration_s(moves, self.state, self.base.settings)
        self.steps.decided[i] = Step(i, sid, tuple(moves), meaning,
                                     physical=tuple(describe_move(mv, self.profile)
                                                    for mv in moves), duration_s=dur)
        return i

    def _feed_moves(self, mm: float) -> list[Move]:
        s = self.profile.settings
        steps = self.profile.mm_to_stage_steps(mm)
        return [Move("J", s["carriage"]["jaw_grip_deg"]), Move("C", s["nozzle"]["clamp_open_deg"]),
                Move("X", steps), Move("C", s["nozzle"]["clamp_closed_deg"]),
                Move("J", s["carriage"]["jaw_open_deg"]), Move("X", 0)]

    def _begin_segment(self) -> None:
        cmd = self.ctrl.propose_segment()
        ev = {"kind": "segment", "command": cmd.to_dict()}
        self._log(ev)
        self.ctrl.start_segment(cmd)
        self._decide_segment_steps(cmd)

    def _decide_segment_steps(self, cmd: Any) -> None:
        s = self.profile.settings
        k = cmd.segment
        if k == 1:
            self._put(StepId(1, 0), [Move("C", s["nozzle"]["clamp_closed_deg"]),
                                     Move("S", s["stabilizer"]["open_deg"]),
                                     Move("J", s["carriage"]["jaw_open_deg"]), Move("X", 0),
                                     *self._feed_moves(cmd.feed_mm)],
                      f"load: feed delta_1 = {cmd.feed_mm:.4f} mm")
        self.rolls_executed.append(cmd.roll_rad)
        pos, _ = plan_rolls(self.rolls_executed, self.profile.roll_step_rad,
                            self.profile.roll_travel_rad)
        self._put(StepId(k, 1), [Move("S", s["stabilizer"]["open_deg"]),
                                 Move("J", s["carriage"]["jaw_open_deg"])],
                  f"(i) segment {k}: open Stabilizer and Carriage")
        self._put(StepId(k, 2), [Move("R", self.profile.roll_direction * pos[-1])],
                  f"(ii) segment {k}: roll nozzle to {math.degrees(cmd.roll_rad):.4f} deg")
        last = self._put(StepId(k, 3), [Move("S", s["stabilizer"]["closed_deg"])],
                         f"(iii) segment {k}: close Stabilizer")
        for p in range(1, cmd.count + 1):
            last = self._pinch_step(k, p, cmd.count)
        self.stop_at = last

    def _pinch_step(self, k: int, p: int, of: int) -> int:
        s = self.profile.settings
        beta = self.base.plan.pinch_level.beta_deg
        return self._put(StepId(k, 4, p),
                         [Move("J", beta), Move("X", self.profile.pinch_stroke_steps),
                          Move("D", int(s["timing"]["pinch_dwell_ms"])),
                          Move("J", s["carriage"]["jaw_open_deg"]), Move("X", 0)],
                         f"(iv) segment {k}: pinch {p} (closed loop, {of} planned)")

    def _decide_pinch(self) -> None:
        k = self.ctrl.k + 1
        p = int(self.ctrl.counts[self.ctrl.k])
        self.stop_at = self._pinch_step(k, p, p - self.ctrl.extra_on_active)

    def _decide_trim(self, roll_rad: float) -> None:
        s = self.profile.settings
        k = self.ctrl.k + 1
        t = self.ctrl.trims_on_active
        self.rolls_executed.append(roll_rad)
        pos, _ = plan_rolls(self.rolls_executed, self.profile.roll_step_rad,
                            self.profile.roll_travel_rad)
        beta = self.trim_level.beta_deg  # type: ignore[union-attr]
        self.stop_at = self._put(
            StepId(k, 4, self.m + t),
            [Move("S", s["stabilizer"]["open_deg"]), Move("J", s["carriage"]["jaw_open_deg"]),
             Move("R", self.profile.roll_direction * pos[-1]),
             Move("S", s["stabilizer"]["closed_deg"]), Move("J", beta),
             Move("X", self.profile.pinch_stroke_steps),
             Move("D", int(s["timing"]["pinch_dwell_ms"])),
             Move("J", s["carriage"]["jaw_open_deg"]), Move("X", 0)],
            f"(iv) segment {k}: trim {t} at roll {math.degrees(roll_rad):.4f} deg, "
            f"beta = {beta:g} deg (closed loop)")

    def _decide_finish(self) -> None:
        s = self.profile.settings
        k = self.ctrl.k  # just finished
        used = int(self.ctrl.counts[k - 1])
        for p in range(used + 1, self.m + 1):
            self._put(StepId(k, 4, p), [Move("D", 0)], f"(iv) segment {k}: pinch slot {p} unused")
        trims = sum(1 for seg, _ in self.ctrl.trims if seg == k - 1)
        for t in range(trims + 1, self.t + 1):
            self._put(StepId(k, 4, self.m + t), [Move("D", 0)],
                      f"(iv) segment {k}: trim slot {t} unused")
        last = self._put(StepId(k, 5), [Move("X", 0), Move("J", s["carriage"]["jaw_open_deg"]),
                                        Move("S", s["stabilizer"]["open_deg"])],
                         f"(v) segment {k}: retract carriage, open Stabilizer")
        if k < self.n:
            nxt = float(self.ctrl.feeds[k])
            self._put(StepId(k, 6), self._feed_moves(nxt),
                      f"(vi) segment {k}: feed delta_{k + 1} = {nxt:.4f} mm")
        self.stop_at = last if k == self.n else -1

    # -------------------------------------------------------------- hook ------
    def _after_frame(self, rep: CycleReport, *, log: bool = True) -> None:
        if self.on_report is not None and log:
            self.on_report(rep)

    def _decide(self, rep: CycleReport) -> None:
        if rep.extra_pinch:
            self._log({"kind": "pinch"})
            self.ctrl.add_pinch()
            self._decide_pinch()
        elif rep.trim_roll_rad is not None:
            self._log({"kind": "trim", "roll_rad": rep.trim_roll_rad})
            self.ctrl.add_trim(rep.trim_roll_rad)
            self._decide_trim(rep.trim_roll_rad)
        else:
            self._log({"kind": "finish"})
            self.ctrl.finish_segment()
            self._decide_finish()
            if not self.ctrl.done:
                self._begin_segment()

    def prepare(self, next_ordinal: int) -> int:
        """Decide what follows the confirmed steps; returns the ordinal to stop after."""
        n_steps = len(self.ids)
        while True:
            if next_ordinal >= n_steps:
                return n_steps - 1
            if self.stop_at >= next_ordinal:
                return self.stop_at
            if self.ctrl.done:
                return n_steps - 1
            if self.ctrl.awaiting_frame:  # the steps up to the measurement point ran
                j = self.ctrl.k + 1
                meas = self.camera.measure(j, self.frames)
                self.ctrl.check_frame(meas)  # a refused frame is not journalled: retake it
                self._log({"kind": "frame", "frame": self.frames,
                           "measurement": meas.to_dict()})
                self.frames += 1
                rep = self.ctrl.observe(meas)
                # for people reading the journal; resume recomputes it from the frame
                self._log({"kind": "estimate", "frame": self.frames - 1, **rep.to_dict()})
                self._after_frame(rep)
                self._decide(rep)
                continue
            return n_steps - 1


def _measurement(ev: dict[str, Any]) -> Any:
    from plancore.closed_loop import Measurement

    return Measurement.from_dict(ev["measurement"])


def closed_loop_journal_path(plan_path: str | os.PathLike) -> Path:
    return Path(f"{Journal.path_for(plan_path)}.closed-loop.jsonl")


def send_closed_loop(program: Program, target_mm: np.ndarray, camera: Any,
                     open_port: Callable[[], Any], journal_path: str | os.PathLike, *,
                     options: ClosedLoopOptions | None = None,
                     on_report: Callable[[CycleReport], None] | None = None,
                     restart: bool = False, **send_kwargs: Any) -> tuple[SendReport,
                                                                          ClosedLoopJob]:
    """Run a plan closed loop on the robot (resuming a journalled closed-loop job).

    ``send_kwargs`` go to :func:`robot.send_program` (port name, clock, timeouts, confirm,
    progress, log, rng, secret). Returns the sender's report and the job (controller,
    reports, decided steps).
    """
    cl_path = Path(f"{journal_path}.closed-loop.jsonl")
    job = ClosedLoopJob(program, target_mm, camera, cl_path, options, on_report)
    state = Journal(journal_path).load()
    resuming = (state is not None and not state.done and not restart
                and state.header.get("job_identity") == job.identity and cl_path.exists())
    if resuming:
        job.resume()
    else:
        if state is not None and state.done and is_same_plan(state, job.program) \
                and not restart:
            # refuse before the closed-loop journal of the finished job is replaced
            _refuse_completed(state, Journal(journal_path))
        if state is not None and not state.done and not restart:
            raise JournalError(f"journal {journal_path} holds an unfinished job that is not "
                               "this closed-loop job; finish it or pass --restart")
        job.start_fresh()
    report = send_program(job.program, open_port, journal_path, restart=restart,
                          pauses=job, **send_kwargs)
    return report, job

"""The virtual robot: the firmware side of the protocol in Python, driving a simulated bench.

Two parts:

- :class:`VirtualBenchHardware`: the physical bench. It knows the servo angles of the
  bench's profile, the stage and nozzle grids, and infers what each actuator move does
  to the wire from the state of the others (a stage stroke with the jaws at a pinch
  level and the Stabilizer closed is a pinch; with the jaws gripping, the Stabilizer
  open and the nozzle clamp open it is a feed; a nozzle turn with the clamp closed and
  everything else open is a roll). Moves that would harm the wire (dragging a held
  wire, rolling it while clamped by the Stabilizer, releasing it entirely) raise
  :class:`MechanicalFaultError`. The wire is executed through
  :class:`plancore.process.WireProcessState`, pinch by pinch, with seeded
  :class:`plancore.execution.ExecutionNoise` drawn in the same order as
  :func:`plancore.execution.execute` (wire, then per segment feed, roll, pinches), so a
  run reproduces ``execute`` with the same generator, and without noise reproduces
  :func:`plancore.predict_shape`. Every pinch is recorded with its step id.
- :class:`VirtualFirmware`: the protocol state machine of ``docs/protocol.md`` (RAM
  state: boot id, session, expected sequence number, job, last executed step). A
  reboot loses the RAM state but not the wire or the pinch record.

Nothing here does I/O; ``_sim_transport`` connects it to TCP, a pty or memory.
"""

from __future__ import annotations

import math
from collections import OrderedDict, deque
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from plancore.execution import ExecutionNoise
from plancore.process import WireProcessState

from ._clock import Clock, SystemClock
from ._compiler import Move, StepId, estimate_duration_s, initial_positions
from ._profile import RobotProfile
from ._protocol import (
    ESTOP_LINE,
    MAX_LINE,
    PROTOCOL_VERSION,
    decode_frame,
    encode_reply,
    format_fields,
    is_token,
    parse_step_body,
)


class MechanicalFaultError(Exception):
    """A move the bench cannot do safely (the firmware halts)."""


@dataclass(frozen=True)
class PinchRecord:
    """One pinch the bench applied: job, step ordinal and id, bend (rad), beta (deg)."""

    job: str
    ordinal: int
    step_id: StepId
    theta_rad: float
    beta_deg: float


@dataclass
class WireRun:
    """One physical wire (one job): its process state and noise draws."""

    job: str
    state: WireProcessState = field(default_factory=WireProcessState)
    wire_theta_rad: float = 0.0
    rolls_rad: list[float] = field(default_factory=list)
    feeds_mm: list[float] = field(default_factory=list)
    bends_rad: list[float] = field(default_factory=list)

    def shape(self) -> np.ndarray:
        """(j, 3) float, mm: the wire so far in its material frame, base first.

        The process state lists joints from the bend point to the tip; the shape is
        returned base first like plancore's forward model.
        """
        return self.state.in_material_frame()


class VirtualBenchHardware:
    """The physical bench behind the firmware (see module docstring).

    Parameters
    ----------
    profile : the bench's true hardware (servo angles, grids, direction of the motor)
    noise : execution noise (zero = exact)
    rng : generator of the noise draws
    theta_per_pinch_rad : the virtual wire's true bend per pinch at the default pinch
        level; None = what the profile's calibration says
    """

    def __init__(self, profile: RobotProfile, noise: ExecutionNoise | None = None,
                 rng: np.random.Generator | None = None,
                 theta_per_pinch_rad: float | None = None) -> None:
        self.profile = profile
        self.noise = noise or ExecutionNoise()
        self.rng = rng if rng is not None else np.random.default_rng(0)
        default = profile.default_pinch_level
        self._nominal = {lv.beta_deg: lv.calibration.theta_per_pinch_rad
                         for lv in profile.pinch_levels}
        self._default_beta = default.beta_deg
        if theta_per_pinch_rad is not None:
            scale = theta_per_pinch_rad / self._nominal[self._default_beta]
            self._nominal = {b: t * scale for b, t in self._nominal.items()}
            self._nominal[self._default_beta] = float(theta_per_pinch_rad)
        s = profile.settings
        self._servo = {
            "C": {s["nozzle"]["clamp_open_deg"]: "open", s["nozzle"]["clamp_closed_deg"]: "closed"},
            "S": {s["stabilizer"]["open_deg"]: "open", s["stabilizer"]["closed_deg"]: "closed"},
            "J": {s["carriage"]["jaw_open_deg"]: "open", s["carriage"]["jaw_grip_deg"]: "grip",
                  **{lv.beta_deg: "pinch" for lv in profile.pinch_levels}},
        }
        self.pos: dict[str, float] = initial_positions(profile)
        self._offset = {"R": 0, "X": 0}  # physical counts at the firmware's zero
        self.wire: WireRun | None = None
        self.wires: dict[str, WireRun] = {}
        self.pinches: list[PinchRecord] = []
        self.faults: list[str] = []

    # -- jobs -----------------------------------------------------------------------
    def load_wire(self, job: str) -> None:
        """A new wire is in the machine (job start): zero the counters, draw its bend."""
        self.zero_counters()
        run = WireRun(job=job)
        run.wire_theta_rad = self.noise.draw_wire_theta(self._nominal[self._default_beta],
                                                        self.rng)
        self.wire, self.wires[job] = run, run

    def zero_counters(self) -> None:
        """The firmware's position counters restart at 0 here (job start or reboot)."""
        self._offset = {"R": self._offset["R"] + int(self.pos["R"]),
                        "X": self._offset["X"] + int(self.pos["X"])}
        self.pos["R"] = self.pos["X"] = 0

    def stage_range(self) -> tuple[int, int]:
        return -self._offset["X"], self.profile.stage_travel_steps - self._offset["X"]

    def roll_range(self) -> tuple[float, float]:
        travel = self.profile.roll_travel_rad
        if travel is None:
            return -math.inf, math.inf
        limit = math.floor(0.5 * travel / self.profile.roll_step_rad + 1e-9)
        return -limit - self._offset["R"], limit - self._offset["R"]

    # -- physics --------------------------------------------------------------------
    def _role(self, axis: str) -> str:
        return self._servo[axis][self.pos[axis]]

    def check_move(self, move: Move) -> str | None:
        """Why ``move`` is outside the bench's range, or None (checked before motion)."""
        if move.axis in self._servo and move.value not in self._servo[move.axis]:
            known = ", ".join(f"{v:g} ({r})" for v, r in self._servo[move.axis].items())
            return f"{move.axis}={move.value!r} deg is not a bench setting ({known})"
        if move.axis == "X":
            lo, hi = self.stage_range()
            if not lo <= move.value <= hi:
                return f"X={move.value} outside the stage travel [{lo}, {hi}] steps"
        if move.axis == "R":
            lo, hi = self.roll_range()
            if not lo <= move.value <= hi:
                return f"R={move.value} outside the nozzle travel [{lo}, {hi}] steps"
        return None

    def apply(self, move: Move, ordinal: int, step_id: StepId) -> None:
        """Execute one move on the bench; raises :class:`MechanicalFaultError`."""
        if self.wire is None and move.axis in ("R", "X"):
            raise MechanicalFaultError("motion without a job (no wire loaded)")
        axis, value = move.axis, move.value
        if axis == "D":
            return
        if axis in self._servo:
            self.pos[axis] = value
            if not (self._role("C") == "closed" or self._role("S") == "closed"
                    or self._role("J") in ("grip", "pinch")):
                raise MechanicalFaultError(f"step {step_id}: nothing holds the wire")
            return
        old = self.pos[axis]
        self.pos[axis] = value
        if axis == "R":
            self._roll(old, value, step_id)
        else:
            self._stage(old, value, ordinal, step_id)

    def _roll(self, old: float, new: float, step_id: StepId) -> None:
        if self._role("C") != "closed":
            raise MechanicalFaultError(f"step {step_id}: nozzle turns with the clamp open")
        if self._role("S") != "open" or self._role("J") != "open":
            raise MechanicalFaultError(f"step {step_id}: rolling a wire held by the Stabilizer "
                                  "or the jaws would twist it")
        p = self.profile
        # counts since the firmware's zero; the bench's motor direction maps them to
        # the model's phi (a host profile with the wrong sign mirrors the shape)
        angle = p.roll_direction * new * p.roll_step_rad
        actual = self.noise.draw_roll(angle, self.rng)
        self.wire.state.roll_to(actual)
        self.wire.rolls_rad.append(actual)

    def _stage(self, old: float, new: float, ordinal: int, step_id: StepId) -> None:
        delta = new - old
        jaws = self._role("J")
        if delta == 0 or jaws == "open":
            return
        p = self.profile
        if jaws == "grip":
            if delta > 0 and self._role("S") == "open" and self._role("C") == "open":
                commanded = delta / p.stage_steps_per_mm
                actual = self.noise.draw_feed(commanded, self.rng)
                self.wire.state.feed(actual)
                self.wire.feeds_mm.append(actual)
                return
            raise MechanicalFaultError(f"step {step_id}: the carriage would drag a wire held "
                                       "by the clamp or the Stabilizer, or pull it back")
        # jaws at a pinch level
        if self._role("S") != "closed":
            raise MechanicalFaultError(f"step {step_id}: pinch without the Stabilizer closed")
        if old != 0 or delta != p.pinch_stroke_steps:
            raise MechanicalFaultError(f"step {step_id}: a pinch must be one stroke of "
                                  f"{p.pinch_stroke_steps} steps from home (got {old} -> {new})")
        beta = float(self.pos["J"])
        nominal = (self.wire.wire_theta_rad if beta == self._default_beta
                   else self._nominal[beta] + self.wire.wire_theta_rad
                   - self._nominal[self._default_beta])
        theta = self.noise.draw_pinch(nominal, self.rng)
        self.wire.state.pinch(theta)
        self.wire.bends_rad.append(theta)
        self.pinches.append(PinchRecord(self.wire.job, ordinal, step_id, theta, beta))


@dataclass(frozen=True)
class FirmwareSettings:
    """Firmware parameters of the virtual robot.

    Attributes
    ----------
    rx_frames : frames the receive queue holds (advertised in HELLO as ``rx``)
    keepalive_s : period of ``busy`` replies while a step executes, s
    time_scale : simulated motion time factor (0 = steps complete at once)
    reply_cache : replies kept to answer duplicated frames identically
    """

    rx_frames: int = 4
    keepalive_s: float = 0.5
    time_scale: float = 0.0
    reply_cache: int = 32


class VirtualFirmware:
    """The firmware's protocol state machine (``docs/protocol.md``).

    Use :meth:`receive` with bytes from the host and :meth:`poll` for bytes to send.
    """

    def __init__(self, hardware: VirtualBenchHardware, *, clock: Clock | None = None,
                 rng: np.random.Generator | None = None,
                 settings: FirmwareSettings | None = None) -> None:
        self.hw = hardware
        self.clock = clock or SystemClock()
        self.rng = rng if rng is not None else np.random.default_rng()
        self.cfg = settings or FirmwareSettings()
        self.step_listeners: list[Any] = []
        self.boot_ids: list[str] = []
        self._out = bytearray()
        self.boot()

    # -- power ----------------------------------------------------------------------
    def boot(self) -> None:
        """Power-on / reset: RAM state is lost, a new boot id is drawn and announced."""
        self.boot_id = f"{int(self.rng.integers(0, 2**32)):08x}"
        self.boot_ids.append(self.boot_id)
        self.session: str | None = None
        self.expected = 0
        self._rs_for: int | None = None
        self.job: str | None = None
        self.n_steps = 0
        self.last = -1
        self.halted: str | None = None
        self.settings = {"RV": 1000, "XV": 1000, "SV": 0}
        self._line = bytearray()
        self._queue: deque[bytes] = deque()
        self._cache: OrderedDict[int, str] = OrderedDict()
        self._busy_until: float | None = None
        self._pending: str | None = None
        self._pending_seq = 0
        self._next_keepalive = 0.0
        self._out.clear()
        self._reboot_requested = False
        self.hw.zero_counters()
        self._emit(f"start boot={self.boot_id} proto={PROTOCOL_VERSION}")

    reboot = boot

    def request_reboot(self) -> None:
        """Reboot right after the frame being handled (its reply is lost), e.g. a brown-out."""
        self._reboot_requested = True

    @property
    def state(self) -> str:
        if self.halted:
            return "halted"
        if self.job is None:
            return "idle"
        return "done" if self.last >= self.n_steps - 1 else "ready"

    # -- bytes ----------------------------------------------------------------------
    def _emit(self, body: str) -> None:
        self._out += encode_reply(body)

    def discard_output(self) -> None:
        """Drop replies not yet sent (the connection they were for is gone)."""
        self._out.clear()

    def new_connection(self) -> None:
        """A transport connection opened: forget a partial line from the old one."""
        self._line.clear()
        self._out.clear()

    def receive(self, data: bytes) -> None:
        """Bytes from the host; complete lines are queued, the e-stop line acts at once."""
        for b in data:
            if b != 0x0A:
                self._line.append(b)
                if len(self._line) > MAX_LINE:
                    self._line.clear()
                    self._bad_frame()
                continue
            line = bytes(self._line).rstrip(b"\r")
            self._line.clear()
            if line + b"\n" == ESTOP_LINE:
                self._halt("estop")
            elif line:
                if len(self._queue) >= self.cfg.rx_frames:
                    continue  # receive queue overflow: the frame is lost, resend follows
                self._queue.append(line)
        self._run()

    def poll(self) -> bytes:
        """Bytes to send to the host now (after running what is due)."""
        self._run()
        out = bytes(self._out)
        self._out.clear()
        return out

    def next_event_s(self) -> float | None:
        """When the firmware next has something to say (busy or ok), or None."""
        if self._busy_until is None:
            return None
        return min(self._busy_until, self._next_keepalive)

    # -- processing -----------------------------------------------------------------
    def _run(self) -> None:
        now = self.clock.now()
        if self._busy_until is not None:
            if now < self._busy_until:
                if now >= self._next_keepalive:
                    self._emit(f"busy {self._pending_seq}")
                    self._next_keepalive = now + self.cfg.keepalive_s
                return
            self._finish_pending()
        while self._queue and self._busy_until is None:
            self._handle(self._queue.popleft())
            if self._reboot_requested:
                self.boot()
                return

    def _finish_pending(self) -> None:
        if self._pending is not None:
            self._emit(self._pending)
        self._pending, self._busy_until = None, None

    def _bad_frame(self) -> None:
        if self.session is not None and self._rs_for != self.expected:
            self._rs_for = self.expected
            self._emit(f"rs {self.expected}")

    def _reply(self, seq: int, body: str, duration_s: float = 0.0) -> None:
        self._cache[seq] = body
        while len(self._cache) > self.cfg.reply_cache:
            self._cache.popitem(last=False)
        delay = duration_s * self.cfg.time_scale
        if delay > 0:
            now = self.clock.now()
            self._pending, self._pending_seq = body, seq
            self._busy_until = now + delay
            self._next_keepalive = now + self.cfg.keepalive_s
        else:
            self._emit(body)

    def _handle(self, line: bytes) -> None:
        frame = decode_frame(line)
        if frame is None:
            self._bad_frame()
            return
        seq, body = frame
        words = body.split(" ")
        if words[0] == "HELLO":
            self._hello(seq, words)
            return
        if self.session is None:
            self._emit(f"er {seq} nosession send HELLO first")
            return
        if seq < self.expected:
            self._emit(self._cache.get(seq, f"ok {seq} dup"))  # duplicate: answer again
            return
        if seq > self.expected:
            self._bad_frame()  # a frame was lost: ask for it
            return
        self.expected, self._rs_for = seq + 1, None
        handler = {"JOB": self._job, "SET": self._set, "STEP": self._step, "LAST": self._last,
                   "ESTOP": self._estop}.get(words[0])
        if handler is None:
            self._reply(seq, f"er {seq} unknown command {words[0]}")
        else:
            handler(seq, body, words)

    def _status(self) -> str:
        return format_fields(job=self.job or "-", last=self.last, nsteps=self.n_steps,
                             state=self.state)

    def _hello(self, seq: int, words: list[str]) -> None:
        if len(words) != 2 or not is_token(words[1]):
            self._emit(f"er {seq} syntax HELLO SESSION")
            return
        if words[1] != self.session:  # a new session: sequence numbers restart here
            self.session, self.expected, self._rs_for = words[1], seq + 1, None
            self._cache.clear()
        elif seq < self.expected:  # a duplicate of an answered frame
            self._emit(self._cache.get(seq, f"ok {seq} dup"))
            return
        else:  # the same session asks again (its answer was lost)
            self.expected, self._rs_for = seq + 1, None
        body = (f"ok {seq} session={self.session} boot={self.boot_id} proto={PROTOCOL_VERSION}"
                f" rx={self.cfg.rx_frames} {self._status()}")
        self._reply(seq, body)

    def _job(self, seq: int, body: str, words: list[str]) -> None:
        if self.halted:
            self._reply(seq, f"er {seq} {self.halted} halted: restart the board")
            return
        if len(words) != 4 or not words[3].isdigit() or not is_token(words[1]):
            self._reply(seq, f"er {seq} syntax JOB ID PLAN NSTEPS")
            return
        if words[1] != self.job:
            self.job, self.n_steps, self.last = words[1], int(words[3]), -1
            self.hw.load_wire(self.job)
        self._reply(seq, f"ok {seq} {self._status()}")

    def _set(self, seq: int, body: str, words: list[str]) -> None:
        new = {}
        for tok in words[1:]:
            key, eq, value = tok.partition("=")
            valid = eq and key in self.settings and value.isdigit()
            if not valid or (key != "SV" and int(value) < 1):
                self._reply(seq, f"er {seq} syntax SET {tok}")
                return
            new[key] = int(value)
        self.settings.update(new)
        self._reply(seq, f"ok {seq} " + format_fields(**self.settings))

    def _last(self, seq: int, body: str, words: list[str]) -> None:
        self._reply(seq, f"ok {seq} {self._status()}")

    def _estop(self, seq: int, body: str, words: list[str]) -> None:
        self._halt("estop")
        self._reply(seq, f"ok {seq} state=halted")

    def _halt(self, reason: str) -> None:
        if self.halted is None:
            self.halted = reason
            self._queue.clear()
            self._finish_pending()
            self._emit(f"halt {reason}")

    def _step(self, seq: int, body: str, words: list[str]) -> None:
        if self.halted:
            self._reply(seq, f"er {seq} {self.halted} halted: restart the board")
            return
        if self.job is None:
            self._reply(seq, f"er {seq} nojob send JOB first")
            return
        try:
            step = parse_step_body(body)
        except ValueError as exc:
            self._reply(seq, f"er {seq} syntax {str(exc).replace('*', '')}")
            return
        if step.ordinal <= self.last:  # executed before (a resend after a reconnect)
            self._reply(seq, f"ok {seq} last={self.last} dup")
            return
        if step.ordinal != self.last + 1 or step.ordinal >= self.n_steps:
            self._reply(seq, f"er {seq} order expected={self.last + 1}")
            return
        for mv in step.moves:
            why = self.hw.check_move(mv)
            if why:
                self._reply(seq, f"er {seq} range {why}")
                return
        state = {k: v for k, v in self.hw.pos.items()}
        duration = estimate_duration_s(step.moves, state, self.settings)
        try:
            for mv in step.moves:
                self.hw.apply(mv, step.ordinal, step.id)
        except MechanicalFaultError as exc:
            self.hw.faults.append(str(exc))
            self._reply(seq, f"er {seq} mech {exc}")
            self._halt("mech")
            return
        self.last = step.ordinal
        self._reply(seq, f"ok {seq} last={self.last}", duration)
        for listener in self.step_listeners:
            listener(step.ordinal)

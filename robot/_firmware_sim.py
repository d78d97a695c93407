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
import re
import secrets
from collections import OrderedDict, deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from plancore.execution import ExecutionNoise
from plancore.process import WireProcessState

from ._auth import AUTH_SCHEME, new_nonce, proof, proof_matches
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

MAX_JOB_STEPS = 100_000  # a JOB announcing more steps is refused (bounded job record)
_NONCE_RE = re.compile(r"^[0-9a-f]{32}$")


def _is_nonce(text: str) -> bool:
    return bool(_NONCE_RE.match(text))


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
    max_wire_records : wires (jobs) whose record is kept; older ones and their pinch
        records are dropped (``dropped_wires`` counts them), so memory stays bounded
    """

    def __init__(self, profile: RobotProfile, noise: ExecutionNoise | None = None,
                 rng: np.random.Generator | None = None,
                 theta_per_pinch_rad: float | None = None,
                 max_wire_records: int = 64) -> None:
        self.profile = profile
        self.max_wire_records = max(1, int(max_wire_records))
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
        self.dropped_wires = 0

    # -- jobs -----------------------------------------------------------------------
    def load_wire(self, job: str) -> None:
        """A new wire is in the machine (job start): zero the counters, draw its bend."""
        self.zero_counters()
        run = WireRun(job=job)
        run.wire_theta_rad = self.noise.draw_wire_theta(self._nominal[self._default_beta],
                                                        self.rng)
        self.wires.pop(job, None)
        self.wire, self.wires[job] = run, run
        while len(self.wires) > self.max_wire_records:  # bounded memory: forget the oldest
            old = next(iter(self.wires))
            del self.wires[old]
            self.pinches = [p for p in self.pinches if p.job != old]
            self.dropped_wires += 1
            del self.faults[:-self.max_wire_records]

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
        # another level bends by its calibrated share of this wire's bend, with the same
        # share of the scatter (scatter proportional to the bend)
        share = self._nominal[beta] / self._nominal[self._default_beta]
        theta = share * self.noise.draw_pinch(self.wire.wire_theta_rad, self.rng)
        self.wire.state.pinch(theta)
        self.wire.bends_rad.append(theta)
        self.pinches.append(PinchRecord(self.wire.job, ordinal, step_id, theta, beta))


@dataclass(frozen=True)
class FirmwareSettings:
    """Firmware parameters of the virtual robot.

    Attributes
    ----------
    rx_frames : frames the receive queue holds per connection (advertised in HELLO as ``rx``)
    keepalive_s : period of ``busy`` replies while a step executes, s
    time_scale : simulated motion time factor (0 = steps complete at once)
    reply_cache : replies kept to answer duplicated frames identically
    session_idle_s : the session owner's connection counts as gone after this long
        without a frame from it (and no step running), s; another host may then take over
    max_boot_records : boot ids kept in :attr:`VirtualFirmware.boot_ids`
    """

    rx_frames: int = 4
    keepalive_s: float = 0.5
    time_scale: float = 0.0
    reply_cache: int = 32
    session_idle_s: float = 5.0
    max_boot_records: int = 64


@dataclass
class _Connection:
    """One transport connection's state (a serial line is a single connection)."""

    auth_required: bool
    nonce: str
    line: bytearray = field(default_factory=bytearray)
    out: bytearray = field(default_factory=bytearray)
    authenticated: bool = False
    failed: bool = False
    challenged: tuple[str, str] | None = None  # (session, host nonce) of the last HELLO
    queued: int = 0

    @property
    def trusted(self) -> bool:
        return self.authenticated or not self.auth_required


def _default_boot_id() -> str:
    return secrets.token_hex(4)


class VirtualFirmware:
    """The firmware's protocol state machine (``docs/protocol.md``).

    Use :meth:`receive` with bytes from a host and :meth:`poll` for bytes to send; both
    take the transport connection (``conn``, default 0 = the only connection of a serial
    line or the in-memory port). A TCP server opens one connection per client with
    :meth:`open_connection` and closes it with :meth:`close_connection`.

    Parameters
    ----------
    hardware : the bench
    clock : time source (keepalives, session idle time)
    rng : unused by the protocol (kept for callers that pass one); boot ids and nonces
        come from OS entropy so that every start differs
    settings : :class:`FirmwareSettings`
    secret : the shared secret; when set every connection must authenticate at HELLO
    boot_id_source : returns a new boot id (default: 32 random bits from the OS)

    Interlocks the firmware enforces itself (whatever the host does): one session owner
    at a time, no second ``JOB`` on a wire already worked on until ``NEWWIRE`` confirms a
    new wire (this flag survives a reboot, as non-volatile memory would), authentication
    before anything on a connection that requires it.
    """

    def __init__(self, hardware: VirtualBenchHardware, *, clock: Clock | None = None,
                 rng: np.random.Generator | None = None,
                 settings: FirmwareSettings | None = None, secret: bytes | None = None,
                 boot_id_source: Callable[[], str] | None = None) -> None:
        self.hw = hardware
        self.clock = clock or SystemClock()
        self.rng = rng if rng is not None else np.random.default_rng()
        self.cfg = settings or FirmwareSettings()
        self.secret = secret
        self._boot_id_source = boot_id_source or _default_boot_id
        self.step_listeners: list[Any] = []
        self.boot_ids: list[str] = []
        self._conns: dict[int, _Connection] = {0: self._fresh_connection()}
        self._next_conn = 1
        # non-volatile: a wire that a job has worked on stays in the machine over a reset
        self.wire_used = False
        self.boot()

    def _fresh_connection(self) -> _Connection:
        return _Connection(auth_required=self.secret is not None, nonce=new_nonce())

    # -- power ----------------------------------------------------------------------
    def boot(self) -> None:
        """Power-on / reset: RAM state is lost, a new boot id is drawn and announced."""
        self.boot_id = self._boot_id_source()
        self.boot_ids.append(self.boot_id)
        del self.boot_ids[:-self.cfg.max_boot_records]
        self.session: str | None = None
        self.owner: int | None = None
        self._owner_seen = self.clock.now()
        self.expected = 0
        self._rs_for: int | None = None
        self.job: str | None = None
        self.n_steps = 0
        self.last = -1
        self.halted: str | None = None
        self.settings = {"RV": 1000, "XV": 1000, "SV": 0}
        self._queue: deque[tuple[int, bytes]] = deque()
        self._cache: OrderedDict[int, str] = OrderedDict()
        self._busy_until: float | None = None
        self._pending: str | None = None
        self._pending_seq = 0
        self._pending_conn = 0
        self._next_keepalive = 0.0
        self._reboot_requested = False
        for cid in list(self._conns):  # a reset forgets every authentication
            self._conns[cid] = self._fresh_connection()
        self.hw.zero_counters()
        self._broadcast(f"start boot={self.boot_id} proto={PROTOCOL_VERSION}")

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

    # -- connections ----------------------------------------------------------------
    def open_connection(self) -> int:
        """A new transport connection (a TCP client); returns its id."""
        cid = self._next_conn
        self._next_conn += 1
        self._conns[cid] = self._fresh_connection()
        return cid

    def close_connection(self, conn: int) -> None:
        """The transport connection closed: its frames are dropped, its session released."""
        self._conns.pop(conn, None)
        self._queue = deque((c, ln) for c, ln in self._queue if c != conn)
        if self.owner == conn:
            self.owner = None

    def connection_failed(self, conn: int) -> bool:
        """True if ``conn`` failed authentication (the transport should close it)."""
        c = self._conns.get(conn)
        return c is not None and c.failed

    @property
    def connections(self) -> int:
        return len(self._conns)

    def _emit(self, body: str, conn: int = 0) -> None:
        c = self._conns.get(conn)
        if c is not None:
            c.out += encode_reply(body)

    def _broadcast(self, body: str) -> None:
        for c in self._conns.values():
            c.out += encode_reply(body)

    def discard_output(self, conn: int = 0) -> None:
        """Drop replies not yet sent (the connection they were for is gone)."""
        c = self._conns.get(conn)
        if c is not None:
            c.out.clear()

    def new_connection(self, conn: int = 0) -> None:
        """Connection ``conn`` was re-opened (a serial line, the in-memory port): forget a
        partial line, unsent replies and its authentication."""
        self._conns[conn] = self._fresh_connection()
        self._queue = deque((c, ln) for c, ln in self._queue if c != conn)

    def receive(self, data: bytes, conn: int = 0) -> None:
        """Bytes from a host; complete lines are queued, the e-stop line acts at once."""
        c = self._conns.get(conn)
        if c is None or c.failed:
            return
        for b in data:
            if b != 0x0A:
                c.line.append(b)
                if len(c.line) > MAX_LINE:
                    c.line.clear()
                    self._bad_frame(conn)
                continue
            line = bytes(c.line).rstrip(b"\r")
            c.line.clear()
            if line + b"\n" == ESTOP_LINE:
                if c.trusted:  # an unauthenticated connection may not even stop the robot
                    self._halt("estop")
            elif line:
                if c.queued >= self.cfg.rx_frames:
                    continue  # receive queue overflow: the frame is lost, resend follows
                c.queued += 1
                self._queue.append((conn, line))
        self._run()

    def poll(self, conn: int = 0) -> bytes:
        """Bytes to send to the host on ``conn`` now (after running what is due)."""
        self._run()
        c = self._conns.get(conn)
        if c is None:
            return b""
        out = bytes(c.out)
        c.out.clear()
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
                    self._emit(f"busy {self._pending_seq}", self._pending_conn)
                    self._next_keepalive = now + self.cfg.keepalive_s
                return
            self._finish_pending()
        while self._queue and self._busy_until is None:
            conn, line = self._queue.popleft()
            c = self._conns.get(conn)
            if c is None:
                continue
            c.queued -= 1
            self._handle(conn, line)
            if self._reboot_requested:
                self.boot()
                return

    def _finish_pending(self) -> None:
        if self._pending is not None:
            self._emit(self._pending, self._pending_conn)
            self._owner_seen = self.clock.now()
        self._pending, self._busy_until = None, None

    def _bad_frame(self, conn: int) -> None:
        if conn == self.owner and self.session is not None and self._rs_for != self.expected:
            self._rs_for = self.expected
            self._emit(f"rs {self.expected}", conn)

    def _reply(self, seq: int, body: str, duration_s: float = 0.0) -> None:
        """Reply to the session owner's frame ``seq`` (cached for duplicates)."""
        self._cache[seq] = body
        while len(self._cache) > self.cfg.reply_cache:
            self._cache.popitem(last=False)
        delay = duration_s * self.cfg.time_scale
        conn = self.owner if self.owner is not None else 0
        if delay > 0:
            now = self.clock.now()
            self._pending, self._pending_seq, self._pending_conn = body, seq, conn
            self._busy_until = now + delay
            self._next_keepalive = now + self.cfg.keepalive_s
        else:
            self._emit(body, conn)

    def _owner_active(self) -> bool:
        if self.owner is None or self.owner not in self._conns:
            return False
        if self._busy_until is not None:
            return True
        return self.clock.now() - self._owner_seen < self.cfg.session_idle_s

    def _handle(self, conn: int, line: bytes) -> None:
        frame = decode_frame(line)
        if frame is None:
            self._bad_frame(conn)
            return
        seq, body = frame
        words = body.split(" ")
        c = self._conns[conn]
        if words[0] == "HELLO":
            self._hello(conn, c, seq, words)
            return
        if words[0] == "AUTH":
            self._auth(conn, c, seq, words)
            return
        if not c.trusted:
            self._emit(f"er {seq} auth authenticate first: HELLO SESSION NONCE, then AUTH", conn)
            return
        if conn != self.owner or self.session is None:
            self._emit(f"er {seq} nosession send HELLO first", conn)
            return
        self._owner_seen = self.clock.now()
        if seq < self.expected:
            self._emit(self._cache.get(seq, f"ok {seq} dup"), conn)  # duplicate: answer again
            return
        if seq > self.expected:
            self._bad_frame(conn)  # a frame was lost: ask for it
            return
        self.expected, self._rs_for = seq + 1, None
        handler = {"JOB": self._job, "NEWWIRE": self._newwire, "SET": self._set,
                   "STEP": self._step, "LAST": self._last, "ESTOP": self._estop}.get(words[0])
        if handler is None:
            self._reply(seq, f"er {seq} unknown command {words[0]}")
        else:
            handler(seq, body, words)

    def _status(self) -> str:
        return format_fields(job=self.job or "-", last=self.last, nsteps=self.n_steps,
                             state=self.state, wire="used" if self.wire_used else "new")

    def _hello(self, conn: int, c: _Connection, seq: int, words: list[str]) -> None:
        if len(words) not in (2, 3) or not all(is_token(w) for w in words[1:]):
            self._emit(f"er {seq} syntax HELLO SESSION [NONCE]", conn)
            return
        session = words[1]
        if not c.trusted:
            if len(words) != 3 or not _is_nonce(words[2]):
                self._emit(f"er {seq} auth this robot requires the shared secret: HELLO "
                           "SESSION NONCE (32 hex digits), then AUTH PROOF", conn)
                return
            c.challenged = (session, words[2])
            assert self.secret is not None
            robot_proof = proof(self.secret, "robot", c.nonce, words[2], session)
            self._emit(f"ok {seq} session={session} auth={AUTH_SCHEME} nonce={c.nonce} "
                       f"proof={robot_proof}", conn)
            return
        self._claim(conn, seq, session)

    def _auth(self, conn: int, c: _Connection, seq: int, words: list[str]) -> None:
        if not c.auth_required:
            self._emit(f"er {seq} syntax AUTH: this connection needs no authentication", conn)
            return
        if c.challenged is None or len(words) != 2:
            self._emit(f"er {seq} auth send HELLO SESSION NONCE first, then AUTH PROOF", conn)
            return
        session, host_nonce = c.challenged
        assert self.secret is not None
        if not proof_matches(proof(self.secret, "host", c.nonce, host_nonce, session),
                             words[1]):
            c.failed = True  # one guess per connection; the transport closes it
            self._emit(f"er {seq} auth wrong proof: the host's shared secret is not this "
                       "robot's", conn)
            return
        c.authenticated = True
        if conn == self.owner and session == self.session and seq < self.expected:
            self._emit(self._cache.get(seq, f"ok {seq} dup"), conn)  # a resent AUTH
            return
        self._claim(conn, seq, session)

    def _claim(self, conn: int, seq: int, session: str) -> None:
        """Give the session to ``conn`` unless another live host holds it."""
        if self.owner is not None and self.owner != conn and self._owner_active():
            age = self.clock.now() - self._owner_seen
            self._emit(f"er {seq} owned state={self.state} another host holds the robot "
                       f"(active {age:.1f} s ago); try again when it has finished", conn)
            return
        if conn != self.owner or session != self.session:
            # a new session (or a new owner): sequence numbers restart here
            self.owner, self.session = conn, session
            self.expected, self._rs_for = seq + 1, None
            self._cache.clear()
        elif seq < self.expected:  # a duplicate of an answered frame
            self._emit(self._cache.get(seq, f"ok {seq} dup"), conn)
            return
        else:  # the same session asks again (its answer was lost)
            self.expected, self._rs_for = seq + 1, None
        self._owner_seen = self.clock.now()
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
            if self.wire_used:
                self._reply(seq, f"er {seq} newwire state={self.state} the wire in the robot "
                            "was already worked on; load a new wire and confirm it (NEWWIRE) "
                            "before a new job")
                return
            n_steps = int(words[3])
            if not 1 <= n_steps <= MAX_JOB_STEPS:
                self._reply(seq, f"er {seq} range JOB NSTEPS {n_steps} outside "
                            f"1..{MAX_JOB_STEPS}")
                return
            self.job, self.n_steps, self.last = words[1], n_steps, -1
            self.wire_used = True
            self.hw.load_wire(self.job)
        self._reply(seq, f"ok {seq} {self._status()}")

    def _newwire(self, seq: int, body: str, words: list[str]) -> None:
        if self.halted:
            self._reply(seq, f"er {seq} {self.halted} halted: restart the board")
            return
        if len(words) != 1:
            self._reply(seq, f"er {seq} syntax NEWWIRE")
            return
        # the operator confirmed a fresh wire: the old job is closed, a new one may start
        self.wire_used = False
        self.job, self.n_steps, self.last = None, 0, -1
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
            for c in self._conns.values():
                c.queued = 0
            self._finish_pending()
            self._broadcast(f"halt {reason}")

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

"""Host side of one connection to the firmware: opening the port, framing, acks, resends.

:func:`open_port` opens any pyserial URL (``/dev/ttyACM0``, ``socket://HOST:PORT``,
``loop://``) without resetting the board: it never drops DTR or RTS (pyserial keeps
both asserted, as the kernel set them at open) and clears ``HUPCL`` on a tty so that
closing the port does not drop DTR either (which would reset an auto-reset board at
the next open).

:class:`Link` is one session: the ``HELLO`` handshake, then go-back-N streaming of
frames with a window, resend on ``rs``, resend from the oldest unacknowledged frame
on a timeout, keepalive on ``busy``. It raises :class:`ConnectionLostError` when the port
fails or no progress is made after ``max_retries`` resends; reconnecting and resuming
is the job layer's business (``_sender``).
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import serial

from ._auth import (
    AUTH_SCHEME,
    SECRET_ENV,
    SECRET_FILE_ENV,
    AuthError,
    new_nonce,
    proof,
    proof_matches,
)
from ._clock import Clock, SystemClock
from ._errors import (
    EmergencyStopError,
    FirmwareError,
    FirmwareRebootedError,
    LinkError,
    ProtocolError,
    RobotBusyError,
    StepTimeoutError,
)
from ._protocol import (
    ESTOP_LINE,
    MAX_LINE,
    PROTOCOL_VERSION,
    Reply,
    decode_frame,
    decode_reply,
    encode_frame,
)

DEFAULT_BAUD = 115200

RESTART_HINT = ("restart the board (power cycle or reset; for the virtual robot, stop and "
                "rerun plan-tip firmware-sim) once the wire is safe")
"""How to leave the halted state, said in every emergency-stop message."""


class Port(Protocol):
    """The part of a pyserial port the link uses."""

    timeout: float | None

    def read(self, size: int = 1) -> bytes: ...

    def write(self, data: bytes) -> int | None: ...

    def close(self) -> None: ...

    @property
    def in_waiting(self) -> int: ...


class ConnectionLostError(LinkError):
    """The port failed or the firmware stopped answering; reconnect and ask."""


class PortOpenError(LinkError):
    """The port cannot be opened at all (no such device, connection refused, ...).

    Attributes
    ----------
    url : the pyserial URL
    reason : the operating system's reason, short and lower case (``connection refused``)
    hint : what to check, ending the message
    """

    def __init__(self, url: str, reason: str, hint: str) -> None:
        super().__init__(f"cannot open port {url!r} ({reason}); {hint}")
        self.url, self.reason, self.hint = url, reason, hint


def _open_reason(exc: BaseException) -> str:
    """The short reason of a failed open, from the OS error pyserial wraps (innermost first)."""
    chain: list[BaseException] = []
    seen: BaseException | None = exc
    while seen is not None and len(chain) < 8:
        chain.append(seen)
        seen = seen.__context__
    for e in reversed(chain):
        text = None
        if isinstance(e, OSError) and e.strerror:
            text = e.strerror
        elif type(e).__name__ == "error" and len(e.args) == 2 and isinstance(e.args[1], str):
            text = e.args[1]  # termios.error(errno, text)
        elif isinstance(e, TypeError):  # pyserial's parse of a URL without a port number
            text = "the URL lacks HOST:PORT"
        if text:
            return text[:1].lower() + text[1:]
    text = str(exc)
    head, sep, tail = text.partition(": ")
    return (tail if sep and head.lower().startswith("could not") else text) or type(exc).__name__


def _open_hint(url: str, reason: str) -> str:
    if url.startswith(("socket://", "rfc2217://")):
        return "is the robot (or plan-tip firmware-sim) running and the URL right?"
    if "permission" in reason:
        return ("may this user open serial ports (on Linux: the dialout group, then log in "
                "again)?")
    return ("is the robot plugged in, the device name right (e.g. /dev/ttyACM0, COM3) and no "
            "other program using it?")


@dataclass(frozen=True)
class LinkTimeouts:
    """Timing of the link, s. Defaults suit USB serial and loopback TCP.

    Attributes
    ----------
    ack_s : wait for a reply to the oldest frame in flight before resending it
    read_s : port read timeout (the polling period)
    max_retries : resends without progress before the connection counts as lost
    reconnect_attempts : connection attempts before giving up (the job is resumable)
    reconnect_delay_s : wait between attempts
    window : frames in flight at most (also bounded by the firmware's ``rx``)
    frame_deadline_s : overall deadline of one frame (a step: at least this, see
        ``step_deadline_factor``): a firmware that answers ``busy`` for longer is given up
    step_deadline_factor : a step may take this many times its estimated duration
    keepalive_s : while the host waits (the user's confirmation) it sends ``LAST`` this
        often, so the firmware does not hand the session to another host
    """

    ack_s: float = 1.0
    read_s: float = 0.02
    max_retries: int = 8
    reconnect_attempts: int = 6
    reconnect_delay_s: float = 0.5
    window: int = 4
    frame_deadline_s: float = 30.0
    step_deadline_factor: float = 3.0
    keepalive_s: float = 1.5


def clear_hupcl(port: Any) -> bool:
    """Clear HUPCL on a tty port so closing it does not drop DTR; True if done.

    A no-op (False) for ports without a file descriptor (socket://, loop://) and on
    platforms without termios.
    """
    try:
        import termios
    except ImportError:  # Windows: no termios, the driver decides
        return False
    fd = getattr(port, "fd", None)
    if not isinstance(fd, int):
        return False
    try:
        attrs = termios.tcgetattr(fd)
        attrs[2] &= ~termios.HUPCL
        termios.tcsetattr(fd, termios.TCSANOW, attrs)
    except termios.error:
        return False
    return True


def open_port(url: str, baudrate: int = DEFAULT_BAUD, read_timeout_s: float = 0.02) -> Any:
    """Open a pyserial URL without resetting the board (see module docstring).

    Raises
    ------
    PortOpenError
        If the port cannot be opened: the URL, the OS's reason and what to check.
    """
    try:
        port = serial.serial_for_url(url, baudrate=baudrate, timeout=read_timeout_s,
                                     write_timeout=2.0, do_not_open=True)
        # no hardware handshake and no DTR/RTS assignment: pyserial then keeps both
        # lines asserted, as the kernel set them at open, so there is no edge
        port.dsrdtr = False
        port.rtscts = False
        port.open()
    except (serial.SerialException, ValueError, OSError) as exc:
        reason = _open_reason(exc)
        raise PortOpenError(url, reason, _open_hint(url, reason)) from None
    clear_hupcl(port)
    return port


@dataclass
class LinkStats:
    """Counters of one or more sessions."""

    frames_sent: int = 0
    resends: int = 0
    timeouts: int = 0
    bad_replies: int = 0
    busy: int = 0
    extra: dict[str, int] = field(default_factory=dict)

    def merge(self, other: LinkStats) -> None:
        for name in ("frames_sent", "resends", "timeouts", "bad_replies", "busy"):
            setattr(self, name, getattr(self, name) + getattr(other, name))


@dataclass(frozen=True)
class Hello:
    """The firmware's answer to ``HELLO``: who it is and what it has done."""

    boot_id: str
    protocol: int
    rx_frames: int
    job: str | None
    last: int
    n_steps: int
    state: str
    wire: str = "new"
    authenticated: bool = False


class Link:
    """One session over an open port.

    Parameters
    ----------
    port : an open port (pyserial object or any :class:`Port`)
    clock : time source for deadlines
    timeouts : :class:`LinkTimeouts`
    secret : the shared secret (``robot.load_secret``); answers the firmware's challenge
    require_auth : refuse a firmware that does not authenticate (a TCP link that can
        leave the machine)
    """

    def __init__(self, port: Port, clock: Clock | None = None,
                 timeouts: LinkTimeouts | None = None, secret: bytes | None = None,
                 require_auth: bool = False) -> None:
        self.port = port
        self.secret, self.require_auth = secret, require_auth
        self.clock = clock or SystemClock()
        self.t = timeouts or LinkTimeouts()
        self.stats = LinkStats()
        self._seq = 0
        self._window = 1
        self._rx = bytearray()
        self._lines: list[bytes] = []

    # -- bytes --------------------------------------------------------------------------
    def _write(self, data: bytes) -> None:
        try:
            self.port.write(data)
        except (serial.SerialException, OSError) as exc:
            # pyserial's own message may already say "write failed: ..."
            raise ConnectionLostError(
                f"write failed: {str(exc).removeprefix('write failed: ')}") from None

    def _read_line(self, deadline: float) -> bytes | None:
        while not self._lines:
            if self.clock.now() >= deadline:
                return None
            try:
                waiting = self.port.in_waiting
                chunk = self.port.read(max(1, min(waiting, 4096)))
            except (serial.SerialException, OSError) as exc:
                raise ConnectionLostError(f"read failed: {exc}") from None
            if not chunk:
                continue
            self._rx += chunk
            while b"\n" in self._rx:
                line, _, rest = bytes(self._rx).partition(b"\n")
                self._rx = bytearray(rest)
                self._lines.append(line.rstrip(b"\r"))
            if len(self._rx) > MAX_LINE:  # garbage without a newline
                self._rx.clear()
                self.stats.bad_replies += 1
        return self._lines.pop(0)

    def _read_reply(self, deadline: float) -> Reply | None:
        while True:
            line = self._read_line(deadline)
            if line is None:
                return None
            reply = decode_reply(line)
            if reply is not None:
                return self._screen(reply)
            if decode_frame(line) is not None:
                raise LinkError("the port echoes what the host sends (loop:// or a "
                                "misconfigured adapter): no firmware is answering")
            self.stats.bad_replies += 1

    @staticmethod
    def _screen(reply: Reply) -> Reply:
        if reply.kind == "start":
            boot = reply.fields.get("boot", "?")
            raise FirmwareRebootedError(f"the firmware restarted (boot id {boot})", boot)
        if reply.kind == "halt":
            code = reply.words[0] if reply.words else ""
            text = " ".join(reply.words[1:])
            if code == "estop":
                raise EmergencyStopError(f"the robot reports an emergency stop; {RESTART_HINT}")
            raise FirmwareError(f"the robot halted: {code} {text}".rstrip(), code)
        return reply

    # -- frames -------------------------------------------------------------------------
    def transact(self, bodies: list[str],
                 on_ack: Callable[[int, Reply | None], None] | None = None,
                 deadlines_s: list[float] | None = None,
                 describe: Callable[[int], str] | None = None) -> list[Reply | None]:
        """Send frame bodies in order and return each one's ``ok`` reply.

        ``on_ack(i, reply)`` is called as frame ``i`` is confirmed; ``reply`` is None
        when the confirmation was implied by a later ``ok`` or by ``rs`` (the firmware
        handles frames strictly in order). ``deadlines_s[i]`` is the longest frame ``i``
        may stay the oldest unconfirmed one, ``busy`` replies or not (default
        ``frame_deadline_s``); ``describe(i)`` names it in the timeout message.

        Raises
        ------
        ConnectionLostError, FirmwareError, EmergencyStopError, FirmwareRebootedError,
        RobotBusyError, AuthError, StepTimeoutError
        """
        first = self._seq
        frames = [encode_frame(first + i, b) for i, b in enumerate(bodies)]
        self._seq += len(frames)
        replies: list[Reply | None] = [None] * len(frames)
        base = sent = retries = 0
        deadline = self.clock.now() + self.t.ack_s

        def limit(i: int) -> float:
            return deadlines_s[i] if deadlines_s is not None else self.t.frame_deadline_s

        overall = self.clock.now() + limit(0)

        def confirm(upto: int, reply: Reply | None) -> None:
            nonlocal base, retries, deadline, overall
            for i in range(base, upto + 1):
                r = reply if i == upto else None
                replies[i] = r
                if on_ack is not None:
                    on_ack(i, r)
            base, retries = upto + 1, 0
            deadline = self.clock.now() + self.t.ack_s
            if base < len(frames):
                overall = self.clock.now() + limit(base)

        while base < len(frames):
            if self.clock.now() > overall:
                what = describe(base) if describe is not None else bodies[base].split()[0]
                raise StepTimeoutError(f"{what} did not finish within {limit(base):.0f} s "
                                       "(the robot kept answering busy)")
            while sent < len(frames) and sent - base < self._window:
                self._write(frames[sent])
                self.stats.frames_sent += 1
                sent += 1
            reply = self._read_reply(deadline)
            if reply is None:
                self.stats.timeouts += 1
                retries += 1
                if retries > self.t.max_retries:
                    raise ConnectionLostError(f"no answer after {self.t.max_retries} resends")
                self.stats.resends += sent - base
                sent = base
                deadline = self.clock.now() + self.t.ack_s
                continue
            idx = None if reply.seq is None else reply.seq - first
            if reply.kind == "busy":
                self.stats.busy += 1
                if idx is not None and base <= idx < sent:
                    deadline = self.clock.now() + self.t.ack_s
            elif reply.kind == "ok":
                if idx is not None and base <= idx < sent:
                    confirm(idx, reply)
            elif reply.kind == "rs":
                if idx is not None and base <= idx <= sent:
                    if idx > base:
                        confirm(idx - 1, None)
                    if idx == sent:
                        continue
                    retries += 1
                    if retries > self.t.max_retries:
                        raise ConnectionLostError(f"frame {reply.seq} failed "
                                             f"{self.t.max_retries} times")
                    self.stats.resends += sent - idx
                    sent = idx
            elif reply.kind == "er" and idx is not None and base <= idx < sent:
                code = reply.words[0] if reply.words else "?"
                text = " ".join(reply.words[1:])
                if code == "estop":
                    raise EmergencyStopError(f"the robot is in emergency stop; {RESTART_HINT}")
                if code == "nosession":
                    # the firmware forgot our session (it restarted, or another host took
                    # over an idle session): reconnect and compare
                    raise ConnectionLostError("the firmware has no session (did it restart?)")
                if code == "owned":
                    raise RobotBusyError(f"the robot is in use by another host (its state: "
                                         f"{reply.fields.get('state', '?')}); try again when "
                                         "that host has finished")
                if code == "auth":
                    raise AuthError(f"the robot refused the authentication: {text}; check "
                                    f"that host and robot read the same secret "
                                    f"(${SECRET_FILE_ENV} or ${SECRET_ENV})")
                raise FirmwareError(f"the robot refused {bodies[idx].split()[0]}: {code} "
                                    f"{text}".rstrip(), code)
        return replies

    def hello(self, session: str) -> Hello:
        """Open a session: resynchronise framing, authenticate, learn the firmware's state.

        Raises
        ------
        AuthError
            The robot asks for a secret the host does not have, its proof is wrong, or
            it does not authenticate although ``require_auth``.
        RobotBusyError
            Another host holds the session.
        """
        self._seq = 0
        self._window = 1
        self._write(b"\n")  # ends any partial line the firmware holds
        host_nonce = new_nonce()
        reply = self._ask(f"HELLO {session} {host_nonce}", session)
        authenticated = False
        if "auth" in reply.fields:
            self._check_robot_proof(reply, session, host_nonce)
            assert self.secret is not None
            robot_nonce = reply.fields["nonce"]
            host_proof = proof(self.secret, "host", robot_nonce, host_nonce, session)
            reply = self._ask(f"AUTH {host_proof}", session)
            authenticated = True
        elif self.require_auth:
            raise AuthError("the robot did not authenticate itself, but this link can leave "
                            "the machine: configure the same shared secret on the robot "
                            "(firmware) and the host; nothing was sent")
        f = reply.fields
        try:
            hello = Hello(boot_id=f["boot"], protocol=int(f["proto"]), rx_frames=int(f["rx"]),
                          job=None if f["job"] == "-" else f["job"], last=int(f["last"]),
                          n_steps=int(f["nsteps"]), state=f["state"],
                          wire=f.get("wire", "new"), authenticated=authenticated)
        except (KeyError, ValueError):
            if "proto" in f and f["proto"] != str(PROTOCOL_VERSION):
                hello = None
            else:
                raise ProtocolError(f"malformed HELLO reply {reply.fields}") from None
        proto = f.get("proto")
        if hello is None or hello.protocol != PROTOCOL_VERSION:
            raise LinkError(f"the firmware speaks protocol {proto}, this host "
                            f"speaks {PROTOCOL_VERSION}; update one of them")
        self._window = max(1, min(self.t.window, hello.rx_frames))
        return hello

    def _ask(self, body: str, session: str) -> Reply:
        """One handshake frame, repeated while an ``rs`` confirmed it without its answer."""
        for _ in range(self.t.max_retries):
            (reply,) = self.transact([body])
            if reply is not None and reply.fields.get("session") == session:
                return reply
        raise ConnectionLostError(f"{body.split()[0]} was not answered for this session")

    def _check_robot_proof(self, reply: Reply, session: str, host_nonce: str) -> None:
        f = reply.fields
        if self.secret is None:
            raise AuthError(f"the robot requires the shared secret and this host has none: "
                            f"put it in a file (chmod 600) and set ${SECRET_FILE_ENV} to its "
                            f"path, or set ${SECRET_ENV}; nothing was sent")
        if f.get("auth") != AUTH_SCHEME or "nonce" not in f or "proof" not in f:
            raise AuthError(f"the robot asks for authentication scheme {f.get('auth')!r}, "
                            f"this host speaks {AUTH_SCHEME!r}; update one of them")
        expected = proof(self.secret, "robot", f["nonce"], host_nonce, session)
        if not proof_matches(expected, f["proof"]):
            raise AuthError("the robot's proof is wrong: it does not know this host's secret "
                            "(another device at this address, or a different secret); "
                            "nothing was sent")

    def keepalive(self) -> None:
        """Ask ``LAST`` (cheap and idempotent) so the firmware keeps this session."""
        self.transact(["LAST"])

    def send_estop(self) -> None:
        """Send the unframed emergency line three times (no reply awaited)."""
        with contextlib.suppress(serial.SerialException, OSError):
            for _ in range(3):
                self.port.write(ESTOP_LINE)

    def close(self) -> None:
        with contextlib.suppress(serial.SerialException, OSError):
            self.port.close()

"""Connecting the virtual robot to a host, with seeded fault injection.

- :class:`FaultSpec`: what goes wrong: per-byte drop, duplication and corruption
  rates (both directions), connections cut right after given steps execute (so
  the step's reply is lost), a reboot after a given step, host crashes after given
  numbers of host writes (in-process only).
- :class:`FaultInjector`: applies a spec with its own generator and counts every
  fault by kind.
- :class:`VirtualBench` + :class:`MemoryPort`: an in-process, single-threaded
  transport with a :class:`~robot._clock.ManualClock`: a timeout costs no real time,
  so hundreds of fault schedules run in seconds and every run is reproducible.
- :func:`serve_tcp` and :func:`serve_pty`: the same firmware behind loopback TCP
  (``socket://HOST:PORT``) or a pseudo-terminal, for ``plan-tip firmware-sim``.
"""

from __future__ import annotations

import contextlib
import os
import select
import socket
import threading
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import serial

from ._auth import SECRET_ENV, SECRET_FILE_ENV, AuthError, is_loopback
from ._clock import ManualClock
from ._errors import RobotError
from ._firmware_sim import VirtualFirmware


class HostCrashError(Exception):
    """Raised inside the host by a :class:`MemoryPort` to simulate a host crash."""


@dataclass(frozen=True)
class FaultSpec:
    """A fault schedule (rates per byte and direction; steps are ordinals)."""

    drop_rate: float = 0.0
    dup_rate: float = 0.0
    corrupt_rate: float = 0.0
    cut_after_steps: tuple[int, ...] = ()
    reboot_after_step: int | None = None
    host_crash_after_writes: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        for name in ("drop_rate", "dup_rate", "corrupt_rate"):
            v = getattr(self, name)
            if not 0.0 <= v <= 0.2:
                raise RobotError(f"faults: {name} = {v!r} must be in [0, 0.2] per byte")

    @classmethod
    def parse(cls, text: str) -> FaultSpec:
        """``drop=1e-3,dup=1e-3,corrupt=1e-3,cut=20+45,reboot=60`` (any subset)."""
        kw: dict[str, object] = {}
        names = {"drop": "drop_rate", "dup": "dup_rate", "corrupt": "corrupt_rate"}
        for item in filter(None, (t.strip() for t in text.split(","))):
            key, eq, value = item.partition("=")
            try:
                if key in names and eq:
                    kw[names[key]] = float(value)
                elif key == "cut" and eq:
                    kw["cut_after_steps"] = tuple(int(v) for v in value.split("+"))
                elif key == "reboot" and eq:
                    kw["reboot_after_step"] = int(value)
                else:
                    raise ValueError
            except ValueError:
                raise RobotError(f"--faults item {item!r}: expected drop=RATE, dup=RATE, "
                                 "corrupt=RATE, cut=STEP[+STEP...] or reboot=STEP") from None
        return cls(**kw)  # type: ignore[arg-type]

    @classmethod
    def random(cls, rng: np.random.Generator, n_steps: int, *, max_rate: float = 3e-3,
               reboot: bool = False) -> FaultSpec:
        """A schedule mixing every kind: byte faults, 1-3 cuts, 1-2 host crashes."""
        rates = rng.uniform(0.0, max_rate, size=3)
        cuts = tuple(sorted(int(c) for c in rng.choice(n_steps, size=int(rng.integers(1, 4)),
                                                       replace=False)))
        crashes = tuple(sorted(int(c) for c in rng.integers(2, max(3, n_steps),
                                                            size=int(rng.integers(1, 3)))))
        return cls(drop_rate=float(rates[0]), dup_rate=float(rates[1]),
                   corrupt_rate=float(rates[2]), cut_after_steps=cuts,
                   reboot_after_step=int(rng.integers(1, n_steps - 1)) if reboot else None,
                   host_crash_after_writes=crashes)


class FaultInjector:
    """Applies a :class:`FaultSpec` to a firmware's traffic; ``counts`` by kind."""

    def __init__(self, spec: FaultSpec, rng: np.random.Generator,
                 firmware: VirtualFirmware) -> None:
        self.spec, self.rng, self.fw = spec, rng, firmware
        self.counts: Counter[str] = Counter()
        self._cuts = set(spec.cut_after_steps)
        self._reboot_at = spec.reboot_after_step
        self._cut_pending = self._reboot_pending = False
        firmware.step_listeners.append(self._on_step)

    def _on_step(self, ordinal: int) -> None:
        if ordinal in self._cuts:
            self._cuts.discard(ordinal)
            self._cut_pending = True
        if ordinal == self._reboot_at:
            # reboot before the firmware handles anything else (the step's reply is lost)
            self._reboot_at = None
            self._reboot_pending = True
            self.counts["reboots"] += 1
            self.fw.request_reboot()

    def mangle(self, data: bytes) -> bytes:
        """``data`` after seeded drops, duplications and corruptions (per byte)."""
        s = self.spec
        if not data or s.drop_rate + s.dup_rate + s.corrupt_rate == 0:
            return data
        u = self.rng.random(len(data))
        out = bytearray()
        for b, x in zip(data, u, strict=True):
            if x < s.drop_rate:
                self.counts["dropped_bytes"] += 1
            elif x < s.drop_rate + s.dup_rate:
                self.counts["duplicated_bytes"] += 1
                out += bytes((b, b))
            elif x < s.drop_rate + s.dup_rate + s.corrupt_rate:
                self.counts["corrupted_bytes"] += 1
                out.append(b ^ int(self.rng.integers(1, 256)))
            else:
                out.append(b)
        return bytes(out)

    def after_receive(self, cut_on_reboot: bool = True) -> bool:
        """Apply due cuts and reboots; True if the connection must be closed now."""
        cut = False
        if self._reboot_pending:
            self._reboot_pending = False
            if cut_on_reboot:  # a USB board vanishes from the bus while it restarts
                self.fw.discard_output()
                cut = True
        if self._cut_pending:
            self._cut_pending = False
            self.counts["cut_connections"] += 1
            self.fw.discard_output()
            cut = True
        return cut


class VirtualBench:
    """An in-process robot: firmware + faults + manual clock; ``open_port`` connects."""

    def __init__(self, firmware: VirtualFirmware, faults: FaultSpec | None = None,
                 rng: np.random.Generator | None = None, clock: ManualClock | None = None
                 ) -> None:
        self.fw = firmware
        self.clock = clock or (firmware.clock if isinstance(firmware.clock, ManualClock)
                               else ManualClock())
        self.injector = FaultInjector(faults or FaultSpec(),
                                      rng if rng is not None else np.random.default_rng(0),
                                      firmware)
        self.host_writes = 0
        self._crashes = set(self.injector.spec.host_crash_after_writes)
        self._port: MemoryPort | None = None

    @property
    def counts(self) -> Counter[str]:
        return self.injector.counts

    def open_port(self) -> MemoryPort:
        if self._port is not None:
            self._port.cut = True
        self.fw.new_connection()
        self._port = MemoryPort(self)
        return self._port


class MemoryPort:
    """A pyserial-like port wired straight into a :class:`VirtualBench`."""

    def __init__(self, bench: VirtualBench, timeout: float = 0.02) -> None:
        self.bench, self.timeout = bench, timeout
        self.cut = False
        self._rx = bytearray()

    def _check(self) -> None:
        if self.cut:
            raise serial.SerialException("connection lost (virtual cable cut)")

    def _pump(self) -> None:
        out = self.bench.fw.poll()
        if out and not self.cut:
            self._rx += self.bench.injector.mangle(out)

    def write(self, data: bytes) -> int:
        self._check()
        b = self.bench
        b.host_writes += 1
        crash = b.host_writes in b._crashes
        b.fw.receive(b.injector.mangle(bytes(data)))
        if b.injector.after_receive():
            self.cut = True
        self._pump()
        if crash:
            b._crashes.discard(b.host_writes)
            b.counts["host_crashes"] += 1
            raise HostCrashError(f"simulated host crash after write {b.host_writes}")
        return len(data)

    @property
    def in_waiting(self) -> int:
        self._check()
        self._pump()
        return len(self._rx)

    def read(self, size: int = 1) -> bytes:
        self._check()
        self._pump()
        if not self._rx:
            nxt = self.bench.fw.next_event_s()
            now = self.bench.clock.now()
            wait = self.timeout if nxt is None else min(self.timeout, max(0.0, nxt - now))
            self.bench.clock.sleep(wait if wait > 0 else self.timeout)
            self._pump()
        out = bytes(self._rx[:size])
        del self._rx[:size]
        return out

    def close(self) -> None:
        self.cut = True


# -- real transports for ``plan-tip firmware-sim`` ---------------------------------------

MAX_TCP_CLIENTS = 8
_MAX_UNSENT = 64 * 1024  # bytes queued for a client that does not read; beyond: dropped


def serve_tcp(fw: VirtualFirmware, host: str, port: int, *,
              injector: FaultInjector | None = None, stop: threading.Event | None = None,
              on_ready: Callable[[str], None] | None = None,
              until: Callable[[], bool] | None = None,
              max_clients: int = MAX_TCP_CLIENTS) -> None:
    """Serve the firmware on TCP until ``stop`` or ``until()``.

    Up to ``max_clients`` clients are connected at once, each a firmware connection of
    its own: an idle or silent client never blocks another (the firmware decides who
    owns the session; docs/protocol.md section 3). A client that failed authentication
    or does not read its replies is disconnected. ``on_ready`` gets the URL to connect
    to (``socket://HOST:PORT``); ``injector`` (built for ``fw``) applies faults.

    Raises
    ------
    AuthError
        ``host`` is not a loopback address and the firmware has no shared secret.
    OSError
        The address cannot be bound.
    """
    if not is_loopback(host) and fw.secret is None:
        raise AuthError(f"refusing to listen on {host or 'every interface'}:{port} without a "
                        f"shared secret: any machine that reaches it could command bends; "
                        f"set {SECRET_FILE_ENV} (a file holding the secret) or {SECRET_ENV}, "
                        "or listen on 127.0.0.1")
    stop = stop or threading.Event()
    injector = injector or FaultInjector(FaultSpec(), np.random.default_rng(), fw)
    clients: dict[socket.socket, tuple[int, bytearray]] = {}

    def drop(c: socket.socket) -> None:
        cid, _ = clients.pop(c)
        fw.close_connection(cid)
        with contextlib.suppress(OSError):
            c.close()

    def flush(c: socket.socket) -> bool:
        """Send what is queued for ``c``; False if the client must be dropped."""
        cid, unsent = clients[c]
        unsent += injector.mangle(fw.poll(cid))
        if unsent:
            try:
                n = c.send(unsent)
            except BlockingIOError:
                n = 0
            except OSError:
                return False
            del unsent[:n]
        return len(unsent) <= _MAX_UNSENT and not fw.connection_failed(cid)

    with socket.create_server((host, port)) as srv:
        srv.setblocking(False)
        h, p = srv.getsockname()[:2]
        if on_ready is not None:
            on_ready(f"socket://{h}:{p}")
        try:
            while not stop.is_set() and not (until is not None and until()):
                readable = select.select([srv, *clients], [], [], 0.005)[0]
                for s in readable:
                    if s is srv:
                        with contextlib.suppress(BlockingIOError, OSError):
                            conn, _ = srv.accept()
                            if len(clients) >= max_clients:
                                conn.close()  # full: refuse rather than queue silently
                                continue
                            conn.setblocking(False)
                            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                            clients[conn] = (fw.open_connection(), bytearray())
                        continue
                    try:
                        data = s.recv(4096)
                    except (BlockingIOError, InterruptedError):
                        continue
                    except OSError:
                        data = b""
                    if not data:
                        drop(s)
                        continue
                    fw.receive(injector.mangle(data), clients[s][0])
                    if injector.after_receive(True):
                        drop(s)
                for c in list(clients):
                    if not flush(c):
                        drop(c)
        finally:
            for c in list(clients):
                drop(c)


def open_pty() -> tuple[int, int, str]:
    """A raw pseudo-terminal: ``(master_fd, slave_fd, slave_path)``.

    The slave is put in raw mode at once (a cooked pty would echo the firmware's
    replies back to it); the caller keeps ``slave_fd`` open so the pty survives the
    host closing and reopening it.
    """
    import tty

    master, slave = os.openpty()
    tty.setraw(slave)
    return master, slave, os.ttyname(slave)


def serve_pty(fw: VirtualFirmware, master_fd: int, *, injector: FaultInjector | None = None,
              stop: threading.Event | None = None,
              until: Callable[[], bool] | None = None) -> None:
    """Serve the firmware on a pty master until ``stop`` or ``until()``.

    A reboot emits the boot banner on the still-open line (a pty cannot be cut).
    """
    stop = stop or threading.Event()
    injector = injector or FaultInjector(FaultSpec(), np.random.default_rng(), fw)
    fw.new_connection()
    while not stop.is_set() and not (until is not None and until()):
        if fw.connection_failed(0):  # a wrong secret: one guess per second on a line
            stop.wait(1.0)
            fw.new_connection()
        if select.select([master_fd], [], [], 0.005)[0]:
            try:
                data = os.read(master_fd, 4096)
            except OSError:  # EIO while no host holds the slave: nothing to read
                data = b""
            if data:
                fw.receive(injector.mangle(data))
                injector.after_receive(cut_on_reboot=False)
        out = fw.poll()
        if out:
            with contextlib.suppress(OSError):
                os.write(master_fd, injector.mangle(out))

"""The firmware's own interlocks (docs/protocol.md sections 3, 4, 6 and 10), tested on the
virtual robot: one host at a time, no second job on a used wire without NEWWIRE, idle
connections never block, bounded records, boot ids, the host's step deadline and the
shared-secret handshake."""

from __future__ import annotations

import socket
import threading
import time

import numpy as np
import pytest

import plancore
from robot import (
    FirmwareError,
    FirmwareRebootedError,
    FirmwareSettings,
    Journal,
    Link,
    LinkTimeouts,
    ManualClock,
    VirtualBench,
    VirtualBenchHardware,
    VirtualFirmware,
    decode_reply,
    encode_frame,
    open_port,
    send_program,
    serve_tcp,
)
from robot._auth import AuthError, load_secret, proof
from robot._errors import RobotBusyError, StepTimeoutError
from robot._protocol import encode_reply, step_body
from robot._sender import _confirm_keeping_session

SECRET = b"0123456789abcdef0123456789abcdef"


class _Raw:
    """Raw frames on one firmware connection (no host link)."""

    def __init__(self, fw: VirtualFirmware, conn: int | None = None) -> None:
        self.fw = fw
        self.conn = fw.open_connection() if conn is None else conn

    def send(self, seq: int, body: str):
        self.fw.receive(encode_frame(seq, body), self.conn)
        return [decode_reply(ln) for ln in self.fw.poll(self.conn).split(b"\n") if ln]


def _fw(profile, clock=None, **kw):
    hw = VirtualBenchHardware(profile)
    fw = VirtualFirmware(hw, clock=clock or ManualClock(), **kw)
    fw.poll()
    return hw, fw


# -- one host at a time ----------------------------------------------------------------

def test_a_second_host_is_refused_while_the_first_is_active(profile):
    clock = ManualClock()
    _, fw = _fw(profile, clock)
    a, b = _Raw(fw), _Raw(fw)
    assert a.send(0, "HELLO aaaa1111")[0].kind == "ok"
    (r,) = b.send(0, "HELLO bbbb2222")
    assert r.kind == "er" and r.words[0] == "owned" and r.fields["state"] == "idle"
    # the second host cannot sneak a JOB in either
    (r,) = b.send(1, "JOB j2 abc 10")
    assert r.kind == "er" and r.words[0] == "nosession" and fw.job is None
    # the owner keeps working
    (r,) = a.send(1, "JOB j1 abc 10")
    assert r.kind == "ok" and fw.job == "j1"
    # an idle owner (no frame for session_idle_s) no longer blocks the robot
    clock.advance(FirmwareSettings().session_idle_s + 0.1)
    assert b.send(0, "HELLO bbbb2222")[0].kind == "ok"
    (r,) = a.send(2, "LAST")
    assert r.kind == "er" and r.words[0] == "nosession"  # the old owner lost its session


def test_a_closed_connection_releases_the_session(profile):
    _, fw = _fw(profile)
    a, b = _Raw(fw), _Raw(fw)
    a.send(0, "HELLO aaaa1111")
    fw.close_connection(a.conn)
    assert b.send(0, "HELLO bbbb2222")[0].kind == "ok"


def test_two_concurrent_sends_on_tcp_shape_one_wire_only(build, profile, serve_robot, tmp_path):
    prog = build.program(plancore.paper_shape("C"))
    hw = VirtualBenchHardware(profile)
    fw = VirtualFirmware(hw, settings=FirmwareSettings(time_scale=0.02))
    url = serve_robot(fw)
    outcomes: list[object] = []

    def one(i: int) -> None:
        try:
            send_program(prog, lambda: open_port(url), tmp_path / f"p{i}.journal",
                         port_name=url)
            outcomes.append("done")
        except (RobotBusyError, FirmwareError) as exc:
            outcomes.append(exc)

    threads = [threading.Thread(target=one, args=(i,)) for i in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(120)
    assert outcomes.count("done") == 1, outcomes
    (refusal,) = [o for o in outcomes if o != "done"]
    assert "another host" in str(refusal) or "already shaped" in str(refusal)
    assert len(hw.pinches) == len(prog.pinch_ids)  # one wire's worth, not two


# -- a used wire needs NEWWIRE ---------------------------------------------------------

def test_no_second_job_on_a_used_wire_until_newwire(profile):
    hw, fw = _fw(profile)
    a = _Raw(fw, 0)
    a.send(0, "HELLO aaaa1111")
    assert a.send(1, "JOB j1 abc 3")[0].kind == "ok"
    assert a.send(2, "JOB j1 abc 3")[0].kind == "ok"  # the same job: idempotent
    (r,) = a.send(3, "JOB j2 abc 3")
    assert r.kind == "er" and r.words[0] == "newwire" and fw.job == "j1"
    # the flag survives a reboot: the half-bent wire is still in the machine
    fw.reboot()
    a.send(0, "HELLO cccc3333")
    (r,) = a.send(1, "JOB j3 abc 3")
    assert r.kind == "er" and r.words[0] == "newwire"
    (r,) = a.send(2, "NEWWIRE")
    assert r.kind == "ok" and r.fields["state"] == "idle" and r.fields["wire"] == "new"
    assert a.send(3, "JOB j3 abc 3")[0].kind == "ok" and fw.job == "j3"


def test_a_copy_of_a_completed_plan_elsewhere_is_refused_by_the_robot(build, profile, tmp_path):
    prog = build.program(plancore.paper_shape("C", n=3))
    clock = ManualClock()
    hw = VirtualBenchHardware(profile)
    bench = VirtualBench(VirtualFirmware(hw, clock=clock), clock=clock)
    send_program(prog, bench.open_port, tmp_path / "a" / "plan.json.journal", clock=clock)
    n = len(hw.pinches)
    (tmp_path / "b").mkdir()
    with pytest.raises(FirmwareError, match="already shaped.*load a new wire.*--restart"):
        send_program(prog, bench.open_port, tmp_path / "b" / "plan.json.journal", clock=clock)
    assert len(hw.pinches) == n
    assert not (tmp_path / "b" / "plan.json.journal").exists()
    # a host that skips its own check still cannot start a job: the firmware refuses
    raw = _Raw(bench.fw, 0)
    raw.send(0, "HELLO dddd4444")
    assert raw.send(1, f"JOB jx {prog.identity[:12]} {len(prog.steps)}")[0].words[0] == "newwire"
    # with --restart (a new wire), it runs again
    rep = send_program(prog, bench.open_port, tmp_path / "b" / "plan.json.journal",
                       clock=clock, restart=True)
    assert rep.completed and len(hw.pinches) == 2 * n


def test_job_identity_ignores_the_file_but_not_the_commands(build, profile, tmp_path):
    cmds = plancore.paper_shape("S", n=4)
    p1 = build.program(cmds)
    p2 = build.program(cmds, solver={"wall_time_s": 0.123}, provenance={"mesh": "/other"})
    assert p1.plan.sha256 != p2.plan.sha256 and p1.identity == p2.identity
    other = plancore.CommandSequence(cmds.rolls_rad, (cmds.counts[0] + 1, *cmds.counts[1:]),
                                     cmds.feeds_mm)
    assert build.program(other).identity != p1.identity
    # the journal of the first file refuses the re-planned copy as completed
    clock = ManualClock()
    bench = VirtualBench(VirtualFirmware(VirtualBenchHardware(profile), clock=clock),
                         clock=clock)
    journal = tmp_path / "plan.json.journal"
    send_program(p1, bench.open_port, journal, clock=clock)
    assert Journal(journal).load().header["job_identity"] == p1.identity
    with pytest.raises(Exception, match="already executed to the end"):
        send_program(p2, bench.open_port, journal, clock=clock)


# -- idle connections, bounded memory, boot ids ----------------------------------------

def test_idle_tcp_clients_do_not_block_a_send(build, profile, tmp_path):
    prog = build.program(plancore.paper_shape("C", n=3))
    fw = VirtualFirmware(VirtualBenchHardware(profile),
                         settings=FirmwareSettings(session_idle_s=0.3))
    stop, ready = threading.Event(), []
    t = threading.Thread(target=serve_tcp, args=(fw, "127.0.0.1", 0),
                         kwargs={"stop": stop, "on_ready": ready.append}, daemon=True)
    t.start()
    while not ready:
        time.sleep(0.01)
    host, port = ready[0].removeprefix("socket://").rsplit(":", 1)
    silent = socket.create_connection((host, int(port)))  # never sends a byte
    hello_then_silent = socket.create_connection((host, int(port)))
    hello_then_silent.sendall(b"\n" + encode_frame(0, "HELLO eeee5555"))
    time.sleep(0.5)  # its session goes idle
    try:
        t0 = time.monotonic()
        rep = send_program(prog, lambda: open_port(ready[0]), tmp_path / "j", port_name=ready[0])
        assert rep.completed
        assert time.monotonic() - t0 < 20  # not the 60 s of a blocked accept
    finally:
        silent.close()
        hello_then_silent.close()
        stop.set()
        t.join(5)


def test_job_records_stay_bounded(profile):
    hw, fw = _fw(profile)
    a = _Raw(fw, 0)
    a.send(0, "HELLO aaaa1111")
    seq = 1
    for i in range(10_000):
        a.send(seq, "NEWWIRE")
        a.send(seq + 1, f"JOB j{i} abc 5")
        seq += 2
    assert fw.job == "j9999"
    assert len(hw.wires) <= hw.max_wire_records and hw.dropped_wires == 10_000 - len(hw.wires)
    assert len(fw._cache) <= fw.cfg.reply_cache
    (r,) = a.send(seq, "JOB huge abc 999999999")  # a job record of any size is refused
    assert r.kind == "er"


def test_boot_id_differs_on_every_start_whatever_the_seed(profile):
    ids = {VirtualFirmware(VirtualBenchHardware(profile), rng=np.random.default_rng(0)).boot_id
           for _ in range(20)}
    assert len(ids) == 20
    fw = VirtualFirmware(VirtualBenchHardware(profile), rng=np.random.default_rng(0))
    before = fw.boot_id
    fw.reboot()
    assert fw.boot_id != before


def test_restart_message_says_what_happened_and_to_remove_the_wire(build, profile, tmp_path):
    from robot import FaultSpec, run_schedule

    prog = build.program(plancore.paper_shape("C"))
    res = run_schedule(prog, FaultSpec(reboot_after_step=8), 3, tmp_path / "j")
    assert res.outcome == "reboot-stopped"
    msg = res.message
    assert "None" not in msg and "restarted during the job" in msg
    # it never suggests --restart before saying the half-bent wire must come out
    assert msg.index("Remove it") < msg.index("--restart")


# -- the host's overall deadline -------------------------------------------------------

class _BusyForever:
    """A port whose firmware answers HELLO and SET, then ``busy`` to every step forever."""

    def __init__(self, clock: ManualClock) -> None:
        self.clock, self.timeout, self._rx = clock, 0.02, bytearray()

    def write(self, data: bytes) -> int:
        for line in bytes(data).split(b"\n"):
            if not line.startswith(b"N"):
                continue
            seq_text, body = line.decode().split(" ", 1)
            seq = int(seq_text[1:])
            if body.startswith("HELLO"):
                session = body.split()[1]
                self._rx += encode_reply(f"ok {seq} session={session} boot=12345678 proto=2 "
                                         "rx=4 job=- last=-1 nsteps=0 state=idle wire=new")
            elif body.startswith(("SET", "JOB")):
                self._rx += encode_reply(f"ok {seq} job=j last=-1 nsteps=9 state=ready")
            else:
                self._busy = seq
        return len(data)

    @property
    def in_waiting(self) -> int:
        return len(self._rx)

    def read(self, size: int = 1) -> bytes:
        if not self._rx and getattr(self, "_busy", None) is not None:
            self.clock.sleep(0.4)
            self._rx += encode_reply(f"busy {self._busy}")
        out = bytes(self._rx[:size])
        del self._rx[:size]
        if not out:
            self.clock.sleep(self.timeout)
        return out

    def close(self) -> None:
        pass


def test_a_firmware_that_answers_busy_forever_is_given_up(build, tmp_path):
    prog = build.program(plancore.paper_shape("C", n=2))
    clock = ManualClock()
    t = LinkTimeouts(frame_deadline_s=30.0)
    with pytest.raises(StepTimeoutError, match="did not finish within 30 s.*--estop"):
        send_program(prog, lambda: _BusyForever(clock), tmp_path / "j", clock=clock,
                     timeouts=t)
    assert clock.now() < 60  # simulated time: gave up at the deadline, not never


def test_the_host_keeps_its_session_while_the_user_reads(build, profile):
    clock = ManualClock()
    fw = VirtualFirmware(VirtualBenchHardware(profile), clock=clock)
    bench = VirtualBench(fw, clock=clock)
    link = Link(bench.open_port(), clock)
    link.hello("aaaa1111")
    release = threading.Event()
    writes = bench.host_writes

    def slow_user(step, resumed):
        release.wait(0.25)
        return True

    assert _confirm_keeping_session(link, slow_user, None, False, interval_s=0.05)
    assert bench.host_writes - writes >= 2  # LAST keepalives went out while waiting


# -- authentication --------------------------------------------------------------------

def _auth_bench(profile, secret=SECRET):
    clock = ManualClock()
    hw = VirtualBenchHardware(profile)
    fw = VirtualFirmware(hw, clock=clock, secret=secret)
    return VirtualBench(fw, clock=clock), hw, clock


def test_a_robot_with_a_secret_runs_only_for_a_host_that_proves_it(build, profile, tmp_path):
    prog = build.program(plancore.paper_shape("C", n=3))
    bench, hw, clock = _auth_bench(profile)
    with pytest.raises(AuthError, match="requires the shared secret"):
        send_program(prog, bench.open_port, tmp_path / "j1", clock=clock)
    with pytest.raises(AuthError, match="proof is wrong"):
        send_program(prog, bench.open_port, tmp_path / "j2", clock=clock,
                     secret=b"another secret of 32 bytes......")
    assert hw.pinches == [] and bench.fw.job is None
    rep = send_program(prog, bench.open_port, tmp_path / "j3", clock=clock, secret=SECRET)
    assert rep.completed and len(hw.pinches) == len(prog.pinch_ids)


def test_unauthenticated_connections_can_do_nothing(profile):
    _, fw = _fw(profile, secret=SECRET)
    a = _Raw(fw)
    (r,) = a.send(0, "HELLO aaaa1111 " + "0" * 32)
    assert r.fields["auth"] == "hmac-sha256" and "boot" not in r.fields  # no state leaked
    assert a.send(1, "JOB j1 abc 3")[0].words[0] == "auth"
    fw.receive(b"ESTOP!\n", a.conn)
    assert fw.state != "halted"
    # the robot's proof is an HMAC of both nonces: a host with the secret can check it
    assert r.fields["proof"] == proof(SECRET, "robot", r.fields["nonce"], "0" * 32, "aaaa1111")
    # a proof recorded on one connection is useless on another (a fresh nonce)
    good = proof(SECRET, "host", r.fields["nonce"], "0" * 32, "aaaa1111")
    b = _Raw(fw)
    (rb,) = b.send(0, "HELLO aaaa1111 " + "0" * 32)
    assert rb.fields["nonce"] != r.fields["nonce"]
    assert b.send(1, f"AUTH {good}")[0].words[0] == "auth" and fw.connection_failed(b.conn)
    # on its own connection it opens the session
    (ok,) = a.send(1, f"AUTH {good}")
    assert ok.kind == "ok" and ok.fields["state"] == "idle" and "boot" in ok.fields


def test_listening_beyond_loopback_needs_a_secret(profile):
    fw = VirtualFirmware(VirtualBenchHardware(profile))
    with pytest.raises(AuthError, match="refusing to listen on 0.0.0.0"):
        serve_tcp(fw, "0.0.0.0", 0)


def test_a_host_refuses_a_remote_robot_without_a_secret(build, tmp_path):
    prog = build.program(plancore.paper_shape("C", n=2))
    opened = []
    with pytest.raises(AuthError, match="leaves this machine.*nothing was sent"):
        send_program(prog, lambda: opened.append(1), tmp_path / "j",
                     port_name="socket://192.0.2.7:5555")
    assert opened == []


def test_secret_from_file_or_environment(tmp_path):
    f = tmp_path / "secret"
    f.write_text("  " + SECRET.decode() + "\n")
    f.chmod(0o600)
    assert load_secret(f, env={}) == SECRET
    assert load_secret(None, env={"TIPPLAN_ROBOT_SECRET_FILE": str(f)}) == SECRET
    assert load_secret(None, env={"TIPPLAN_ROBOT_SECRET": SECRET.decode()}) == SECRET
    assert load_secret(None, env={}) is None
    f.chmod(0o644)
    with pytest.raises(AuthError, match="chmod 600"):
        load_secret(f, env={})
    short = tmp_path / "short"
    short.write_text("abc")
    short.chmod(0o600)
    with pytest.raises(AuthError, match="at least 16"):
        load_secret(short, env={})


def test_no_secret_value_on_the_command_line():
    from tipplan_cli.main import _discover, build_parser

    parser = build_parser(_discover())
    sub = next(a for a in parser._actions if a.dest == "command")
    for name in ("send", "firmware-sim"):
        options = [o for a in sub.choices[name]._actions for o in a.option_strings
                   if "secret" in o]
        assert options == ["--secret-file"], name  # a path, never the secret itself


def test_a_stale_steps_body_is_the_same_everywhere(build):
    # the protocol change keeps STEP bodies as they were (a closed-loop sender reuses them)
    prog = build.program(plancore.paper_shape("C", n=2))
    assert step_body(prog.steps[0]).startswith("STEP 0 1.0.0 ")


def test_a_rebooted_robot_is_never_continued(build, profile, tmp_path):
    prog = build.program(plancore.paper_shape("C"))
    clock = ManualClock()
    hw = VirtualBenchHardware(profile)
    fw = VirtualFirmware(hw, clock=clock)
    bench = VirtualBench(fw, clock=clock)
    fw.step_listeners.append(lambda o: fw.request_reboot() if o == 6 else None)
    with pytest.raises(FirmwareRebootedError):
        send_program(prog, bench.open_port, tmp_path / "j", clock=clock)
    n = len(hw.pinches)
    fw.step_listeners.clear()
    with pytest.raises(FirmwareRebootedError):  # run again: still refused, nothing moves
        send_program(prog, bench.open_port, tmp_path / "j", clock=clock)
    assert len(hw.pinches) == n

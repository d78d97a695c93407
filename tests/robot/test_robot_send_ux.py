"""What ``plan-tip send`` tells a user: unreachable port, a plan already shaped, e-stop.

From a new user's trial: an unreachable port must fail at once with one clear line and
no resume hint (nothing was sent); a plan whose journal records a completed job must
not bend the same wire again; the e-stop messages must say how to restart the virtual
robot as well as a board.
"""

from __future__ import annotations

import io
import json
import os
import re
import socket
import sys
import threading
import time

import numpy as np
import pytest

import plancore
from robot import (
    ESTOP_LINE,
    EmergencyStopError,
    FaultSpec,
    HostCrashError,
    Journal,
    JournalError,
    LinkError,
    LinkTimeouts,
    ManualClock,
    VirtualBench,
    VirtualBenchHardware,
    VirtualFirmware,
    open_port,
    send_program,
)
from robot._link import PortOpenError
from tipplan_cli.commands.firmware_sim import _HaltNotice
from tipplan_cli.main import main


@pytest.fixture
def plan_file(build, tmp_path):
    path = tmp_path / "plan.json"
    path.write_text(json.dumps(build.doc(plancore.paper_shape("S"))), encoding="utf-8")
    return path


@pytest.fixture
def tcp_robot(profile, serve_robot):
    hw = VirtualBenchHardware(profile)
    fw = VirtualFirmware(hw, rng=np.random.default_rng(11))
    return serve_robot(fw), fw, hw


@pytest.fixture
def closed_url():
    """A socket:// URL on which nothing listens (a port bound, then released)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    return f"socket://127.0.0.1:{port}"


def _bench(prog, spec=None, seed=0):
    clock = ManualClock()
    hw = VirtualBenchHardware(prog.profile)
    fw = VirtualFirmware(hw, clock=clock, rng=np.random.default_rng(seed))
    return VirtualBench(fw, spec, np.random.default_rng(seed + 1), clock), hw, clock


def _error_lines(err: str) -> list[str]:
    return [ln for ln in err.splitlines() if "error:" in ln]


# -- 1. the port cannot be opened ----------------------------------------------------

def test_unreachable_port_is_one_clear_line_and_nothing_is_left(plan_file, closed_url, capsys):
    rc = main(["send", str(plan_file), "--port", closed_url, "--yes"])
    err = capsys.readouterr().err
    assert rc == 2
    (line,) = _error_lines(err)
    assert err.strip() == line  # nothing else: no progress bar, no notices
    assert line.startswith(f"plan-tip send: error: cannot open port '{closed_url}' "
                           "(connection refused); is the robot (or plan-tip firmware-sim) "
                           "running and the URL right? nothing was sent")
    assert "shaping" not in err
    assert line.lower().count("open port") == 1  # the reason is said once
    assert "run the same command again to resume" not in line
    assert not Journal.path_for(plan_file).exists()


def test_unreachable_port_is_not_retried(build, tmp_path):
    prog = build.program(plancore.paper_shape("C"))
    clock = ManualClock()
    calls = []

    def refused():
        calls.append(clock.now())
        raise PortOpenError("socket://127.0.0.1:1", "connection refused", "is it running?")

    with pytest.raises(PortOpenError, match="nothing was sent") as info:
        send_program(prog, refused, tmp_path / "p.journal", port_name="socket://127.0.0.1:1",
                     clock=clock)
    assert len(calls) == 1 and clock.now() == calls[0]  # one attempt, no waiting
    assert info.value.reason == "connection refused"
    assert not (tmp_path / "p.journal").exists()


def test_unreachable_port_when_resuming_names_the_saved_job(build, tmp_path):
    prog = build.program(plancore.paper_shape("C"))
    bench, hw, clock = _bench(prog, FaultSpec(host_crash_after_writes=(30,)))
    journal = tmp_path / "p.journal"
    with pytest.raises(HostCrashError):
        send_program(prog, bench.open_port, journal, clock=clock)
    state = Journal(journal).load()
    assert state is not None and not state.done and state.last_acked >= 0

    def refused():
        raise PortOpenError("/dev/ttyACM0", "no such file or directory", "plugged in?")

    with pytest.raises(PortOpenError) as info:
        send_program(prog, refused, journal, port_name="/dev/ttyACM0", clock=clock)
    msg = str(info.value)
    assert f"{state.last_acked + 1} of {len(prog.steps)} steps confirmed" in msg
    assert "run the same command again to resume" in msg and "nothing was sent" not in msg
    # and the job does resume once the port is back
    report = send_program(prog, bench.open_port, journal, clock=clock)
    assert report.resumed and report.completed
    assert [p.step_id for p in hw.pinches] == list(prog.pinch_ids)


def test_a_port_that_vanishes_mid_job_is_still_retried(build, tmp_path):
    prog = build.program(plancore.paper_shape("C"))
    bench, hw, clock = _bench(prog, FaultSpec(cut_after_steps=(12,)))
    opens = []

    def flaky():
        opens.append(1)
        if len(opens) in (2, 3):  # the USB device re-enumerates after the cut
            raise PortOpenError("/dev/ttyACM0", "no such file or directory", "plugged in?")
        return bench.open_port()

    report = send_program(prog, flaky, tmp_path / "p.journal", clock=clock)
    assert report.completed and report.reconnects == 1 and len(opens) == 4
    assert [p.step_id for p in hw.pinches] == list(prog.pinch_ids)


@pytest.mark.parametrize(("url", "reason"), [
    ("/dev/tipplan-no-such-device", "(no such file or directory)"),
    ("socket://127.0.0.1", "(the URL lacks HOST:PORT)"),
])
def test_open_port_reason_is_short(url, reason):
    with pytest.raises(PortOpenError) as info:
        open_port(url)
    msg = str(info.value)
    assert msg.startswith(f"cannot open port {url!r} {reason}; ")
    assert "errno" not in msg.lower() and msg.lower().count("open port") == 1


def test_silent_robot_says_nothing_was_sent(build, tmp_path, silent_robot_url):
    prog = build.program(plancore.paper_shape("C"))
    with pytest.raises(LinkError, match="no answer from the robot") as info:
        send_program(prog, lambda: open_port(silent_robot_url, read_timeout_s=0.005),
                     tmp_path / "p.journal",
                     timeouts=LinkTimeouts(ack_s=0.03, read_s=0.005, max_retries=1,
                                           reconnect_attempts=2, reconnect_delay_s=0.01))
    assert "nothing was sent" in str(info.value)
    assert "the job is saved" not in str(info.value)
    assert not (tmp_path / "p.journal").exists()


# -- 2. a plan already executed to the end -------------------------------------------

def test_completed_plan_is_refused_before_any_motion(build, tmp_path):
    prog = build.program(plancore.paper_shape("C"))
    bench, hw, clock = _bench(prog)
    journal = tmp_path / "p.journal"
    first = send_program(prog, bench.open_port, journal, clock=clock)
    n_pinches, session = len(hw.pinches), bench.fw.session
    opens = []

    def counted():
        opens.append(1)
        return bench.open_port()

    with pytest.raises(JournalError) as info:
        send_program(prog, counted, journal, clock=clock)
    msg = str(info.value)
    assert re.search(r"this plan was already executed to the end on \d{4}-\d\d-\d\d \d\d:\d\d "
                     rf"\(job {first.job}\); load a new wire and pass --restart", msg), msg
    assert opens == [] and len(hw.pinches) == n_pinches and bench.fw.session == session
    again = send_program(prog, counted, journal, clock=clock, restart=True)
    assert again.completed and again.job != first.job
    assert [p.step_id for p in hw.pinches if p.job == again.job] == list(prog.pinch_ids)


def test_completed_journal_without_a_time_uses_the_file_time(build, tmp_path):
    prog = build.program(plancore.paper_shape("C"))
    bench, _, clock = _bench(prog)
    journal = tmp_path / "p.journal"
    send_program(prog, bench.open_port, journal, clock=clock)
    lines = journal.read_text(encoding="utf-8").splitlines()
    assert json.loads(lines[-1])["done"] is True
    journal.write_text("\n".join([*lines[:-1], '{"done": true}']) + "\n", encoding="utf-8")
    stamp = 1_700_000_000  # 2023-11-14 22:13:20 UTC
    os.utime(journal, (stamp, stamp))
    expected = time.strftime("%Y-%m-%d %H:%M", time.localtime(stamp))
    with pytest.raises(JournalError, match=f"to the end on {expected} "):
        send_program(prog, bench.open_port, journal, clock=clock)


def test_cli_refuses_to_shape_the_same_wire_twice(plan_file, tcp_robot, capsys):
    url, fw, hw = tcp_robot
    assert main(["send", str(plan_file), "--port", url, "--yes"]) == 0
    job = re.search(r"done: job (\w+)", capsys.readouterr().out).group(1)
    n = len(hw.pinches)
    rc = main(["send", str(plan_file), "--port", url, "--yes"])
    (line,) = _error_lines(capsys.readouterr().err)
    assert rc == 2 and f"(job {job})" in line and "--restart" in line
    assert len(hw.pinches) == n
    assert main(["send", str(plan_file), "--port", url, "--yes", "--restart"]) == 0
    assert len(hw.pinches) == 2 * n


# -- 3. emergency stop: the board or the virtual robot -------------------------------

def test_estop_messages_name_the_virtual_robot_too(plan_file, tcp_robot, capsys):
    url, fw, hw = tcp_robot
    assert main(["send", "--estop", "--port", url]) == 0
    out = capsys.readouterr().out
    assert "restart the board" in out and "plan-tip firmware-sim" in out
    for _ in range(300):
        if fw.state == "halted":
            break
        threading.Event().wait(0.01)
    assert fw.state == "halted"
    rc = main(["send", str(plan_file), "--port", url, "--yes"])
    (line,) = _error_lines(capsys.readouterr().err)
    assert rc == 2 and "halted" in line and "nothing was sent" in line
    assert "restart the board" in line and "plan-tip firmware-sim" in line
    assert not Journal.path_for(plan_file).exists() and hw.pinches == []


def test_estop_during_a_job_then_resend_names_both_restarts(build, tmp_path):
    prog = build.program(plancore.paper_shape("C"))
    bench, hw, clock = _bench(prog)

    def progress(ordinal):
        if ordinal == 10:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        send_program(prog, bench.open_port, tmp_path / "p.journal", clock=clock,
                     progress=progress)
    with pytest.raises(EmergencyStopError, match="firmware-sim") as info:
        send_program(prog, bench.open_port, tmp_path / "p.journal", clock=clock)
    assert "the job stopped after step 10" in str(info.value)


def test_estop_to_an_unreachable_port_says_it_was_not_sent(closed_url, capsys):
    rc = main(["send", "--estop", "--port", closed_url])
    (line,) = _error_lines(capsys.readouterr().err)
    assert rc == 2 and "emergency stop was NOT sent" in line


def test_firmware_sim_says_once_that_it_halted(profile, capsys, monkeypatch):
    fw = VirtualFirmware(VirtualBenchHardware(profile), rng=np.random.default_rng(2))
    notice = _HaltNotice(fw, once=False)
    monkeypatch.setattr(sys, "stderr", io.StringIO())
    assert notice() is False and sys.stderr.getvalue() == ""
    fw.new_connection()
    fw.receive(ESTOP_LINE)
    fw.poll()
    assert fw.state == "halted"
    assert notice() is False and notice() is False
    text = sys.stderr.getvalue()
    assert text.count("virtual robot halted (estop)") == 1
    assert "run plan-tip firmware-sim again" in text

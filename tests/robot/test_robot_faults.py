"""Exactly once under faults: drops, duplication, corruption, cut cables, host restarts, reboots."""

from __future__ import annotations

import os
import threading
from collections import Counter

import numpy as np
import pytest

import plancore
from plancore.execution import ExecutionNoise, execute
from robot import (
    EmergencyStopError,
    FaultInjector,
    FaultSpec,
    FirmwareError,
    FirmwareRebootedError,
    HostCrashError,
    JournalError,
    LinkError,
    LinkTimeouts,
    ManualClock,
    VirtualBench,
    VirtualBenchHardware,
    VirtualFirmware,
    open_port,
    open_pty,
    run_schedule,
    send_program,
    serve_pty,
)

N_SCHEDULES = 60  # the benchmark runs 500 (benchmarks/bench_faults.py)


def _programs(build):
    progs = [build.program(plancore.paper_shape(name, pinches=p))
             for name in plancore.SHAPE_NAMES for p in (1, 2)]
    return progs


def test_seeded_fault_schedules_apply_every_pinch_exactly_once(build, tmp_path):
    progs = _programs(build)
    totals: Counter[str] = Counter()
    noise = ExecutionNoise(0.003, 0.002, 0.002, 0.01)
    for seed in range(N_SCHEDULES):
        prog = progs[seed % len(progs)]
        spec = FaultSpec.random(np.random.default_rng(seed), len(prog.steps))
        res = run_schedule(prog, spec, seed, tmp_path / "j.journal", noise=noise,
                           window=1 + seed % 4)
        assert res.outcome == "completed", res.message
        assert res.applied == res.expected, f"seed {seed}"
        assert res.applied_twice == 0 and res.skipped == 0 and not res.out_of_order
        # the noisy wire equals plancore's execution with the bench's generator: so no
        # feed or roll was repeated or lost either
        ref = execute(prog.plan.commands, prog.plan.calibration, noise,
                      np.random.default_rng(np.random.SeedSequence(seed).spawn(4)[0]))
        np.testing.assert_allclose(res.hardware.wire.shape(), ref.points, atol=1e-9)
        totals.update(res.counts)
        totals["host_restarts"] += res.host_runs - 1
    # every kind of fault happened, many times
    for kind in ("dropped_bytes", "duplicated_bytes", "corrupted_bytes", "cut_connections",
                 "host_crashes"):
        assert totals[kind] >= N_SCHEDULES // 2, (kind, totals)
    assert totals["host_restarts"] == totals["host_crashes"]


def test_reboot_mid_sequence_stops_the_host_with_a_clear_message(build, tmp_path):
    for seed in range(20):
        prog = build.program(plancore.paper_shape("Hook", pinches=2))
        spec = FaultSpec.random(np.random.default_rng(seed), len(prog.steps), reboot=True)
        res = run_schedule(prog, spec, seed, tmp_path / "j.journal")
        if res.counts["reboots"] == 0:
            assert res.outcome == "completed"  # a host crash ended the run before it
            continue
        assert res.outcome == "reboot-stopped"
        assert "firmware restarted during the job" in res.message
        assert "--restart" in res.message and "last confirmed step" in res.message
        assert res.pinches_after_reboot == 0
        assert res.applied_twice == 0 and res.skipped == 0 and not res.out_of_order
        assert len(res.applied) < len(res.expected)


def _bench(program, spec=None, seed=0):
    clock = ManualClock()
    hw = VirtualBenchHardware(program.profile)
    fw = VirtualFirmware(hw, clock=clock, rng=np.random.default_rng(seed))
    return VirtualBench(fw, spec, np.random.default_rng(seed + 1), clock), hw, clock


def test_restarted_host_after_reboot_still_refuses(build, tmp_path):
    prog = build.program(plancore.paper_shape("C"))
    bench, hw, clock = _bench(prog, FaultSpec(reboot_after_step=20))
    journal = tmp_path / "p.journal"
    with pytest.raises(FirmwareRebootedError):
        send_program(prog, bench.open_port, journal, clock=clock)
    n = len(hw.pinches)
    with pytest.raises(FirmwareRebootedError, match="boot id"):
        send_program(prog, bench.open_port, journal, clock=clock)
    assert len(hw.pinches) == n
    # the user inspected the wire and loads a new one
    send_program(prog, bench.open_port, journal, clock=clock, restart=True)
    job = hw.wire.job
    assert [p.step_id for p in hw.pinches if p.job == job] == list(prog.pinch_ids)


def test_reboot_seen_live_on_a_pty(build, tmp_path):
    prog = build.program(plancore.paper_shape("S"))
    hw = VirtualBenchHardware(prog.profile)
    fw = VirtualFirmware(hw, rng=np.random.default_rng(2))
    master, slave, path = open_pty()
    injector = FaultInjector(FaultSpec(reboot_after_step=15), np.random.default_rng(0), fw)
    stop = threading.Event()
    t = threading.Thread(target=serve_pty, args=(fw, master),
                         kwargs={"stop": stop, "injector": injector}, daemon=True)
    t.start()
    try:
        with pytest.raises(FirmwareRebootedError, match="restarted"):
            send_program(prog, lambda: open_port(path, read_timeout_s=0.005),
                         tmp_path / "p.journal",
                         timeouts=LinkTimeouts(ack_s=0.3, read_s=0.005))
    finally:
        stop.set()
        t.join(5)
        os.close(master)
        os.close(slave)
    assert max(p.ordinal for p in hw.pinches) <= 15


def test_resume_continues_after_the_last_executed_step(build, tmp_path):
    prog = build.program(plancore.paper_shape("Helix"))
    bench, hw, clock = _bench(prog, FaultSpec(host_crash_after_writes=(25,)))
    journal = tmp_path / "p.journal"
    with pytest.raises(HostCrashError):
        send_program(prog, bench.open_port, journal, clock=clock,
                     timeouts=LinkTimeouts(window=1))
    executed = bench.fw.last
    report = send_program(prog, bench.open_port, journal, clock=clock)
    assert report.resumed and report.first_ordinal == executed + 1
    assert [p.step_id for p in hw.pinches] == list(prog.pinch_ids)


def test_unfinished_job_without_journal_is_refused(build, tmp_path):
    prog = build.program(plancore.paper_shape("C"))
    bench, hw, clock = _bench(prog, FaultSpec(host_crash_after_writes=(30,)))
    with pytest.raises(HostCrashError):
        send_program(prog, bench.open_port, tmp_path / "a.journal", clock=clock)
    with pytest.raises(FirmwareError, match="unfinished job"):
        send_program(prog, bench.open_port, tmp_path / "other.journal", clock=clock)


def test_journal_of_another_plan_is_refused(build, tmp_path):
    a = build.program(plancore.paper_shape("C"))
    b = build.program(plancore.paper_shape("S"))
    bench, _, clock = _bench(a, FaultSpec(host_crash_after_writes=(12,)))
    with pytest.raises(HostCrashError):
        send_program(a, bench.open_port, tmp_path / "p.journal", clock=clock)
    with pytest.raises(JournalError, match="another plan"):
        send_program(b, bench.open_port, tmp_path / "p.journal", clock=clock)


def test_emergency_stop_halts_until_reboot(build, tmp_path):
    prog = build.program(plancore.paper_shape("C"))
    bench, hw, clock = _bench(prog)
    calls = []

    def progress(ordinal):
        calls.append(ordinal)
        if ordinal == 10:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        send_program(prog, bench.open_port, tmp_path / "p.journal", clock=clock,
                     progress=progress)
    assert bench.fw.state == "halted"
    n = len(hw.pinches)
    with pytest.raises(EmergencyStopError):
        send_program(prog, bench.open_port, tmp_path / "p.journal", clock=clock)
    assert len(hw.pinches) == n


def test_loop_url_is_detected_as_an_echo(build, tmp_path):
    prog = build.program(plancore.paper_shape("C"))
    with pytest.raises(LinkError, match="echoes"):
        send_program(prog, lambda: open_port("loop://"), tmp_path / "p.journal",
                     timeouts=LinkTimeouts(ack_s=0.05, read_s=0.005, reconnect_attempts=1))


def test_silent_robot_gives_a_resumable_link_error(build, tmp_path, silent_robot_url):
    prog = build.program(plancore.paper_shape("C"))
    with pytest.raises(LinkError, match="no answer from the robot.*resume"):
        send_program(prog, lambda: open_port(silent_robot_url, read_timeout_s=0.005),
                     tmp_path / "p.journal",
                     timeouts=LinkTimeouts(ack_s=0.03, read_s=0.005, max_retries=2,
                                           reconnect_attempts=2, reconnect_delay_s=0.01))


def test_faults_spec_parsing():
    spec = FaultSpec.parse("drop=1e-3,dup=2e-3,corrupt=3e-3,cut=4+9,reboot=12")
    assert spec == FaultSpec(1e-3, 2e-3, 3e-3, (4, 9), 12)
    with pytest.raises(Exception, match="expected"):
        FaultSpec.parse("explode=1")

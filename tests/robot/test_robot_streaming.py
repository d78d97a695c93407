"""Streaming plans to the virtual robot reproduces plancore's forward model (and its noise)."""

from __future__ import annotations

import math
import os
import threading

import numpy as np
import pytest

import plancore
from plancore.execution import ExecutionNoise, execute
from robot import (
    FirmwareSettings,
    LinkTimeouts,
    ManualClock,
    VirtualBench,
    VirtualBenchHardware,
    VirtualFirmware,
    check_plan,
    compile_plan,
    default_profile_text,
    open_port,
    open_pty,
    parse_profile,
    send_program,
    serve_pty,
    serve_tcp,
)


def _stream(program, tmp_path, *, bench_profile=None, noise=None, seed=0):
    clock = ManualClock()
    hw = VirtualBenchHardware(bench_profile or program.profile, noise,
                              np.random.default_rng(seed))
    fw = VirtualFirmware(hw, clock=clock, rng=np.random.default_rng(seed + 1))
    bench = VirtualBench(fw, clock=clock)
    report = send_program(program, bench.open_port, tmp_path / "plan.json.journal", clock=clock,
                          rng=np.random.default_rng(seed + 2))
    assert report.completed
    return hw


@pytest.mark.parametrize("name", plancore.SHAPE_NAMES)
def test_paper_shapes_reproduce_the_predicted_shape(build, tmp_path, name):
    cmds = plancore.paper_shape(name)
    prog = build.program(cmds)
    hw = _stream(prog, tmp_path)
    predicted = np.asarray(prog.plan.document["predicted_points_mm"])
    shape = hw.wire.shape()
    assert shape.shape == (cmds.n + 1, 3)
    np.testing.assert_allclose(shape, predicted, rtol=0, atol=1e-9)
    assert [p.step_id for p in hw.pinches] == list(prog.pinch_ids)
    assert hw.faults == []


def test_multi_pinch_plan_on_the_grid(build, tmp_path):
    rng = np.random.default_rng(4)
    rolls = build.profile.hardware_limits().quantize_roll(rng.uniform(-6, 6, 8))
    cmds = plancore.CommandSequence(tuple(rolls), tuple(rng.integers(0, 5, 8)),
                                    tuple(rng.integers(160, 1600, 8) / 320.0))
    prog = build.program(cmds)
    hw = _stream(prog, tmp_path)
    np.testing.assert_allclose(hw.wire.shape(), plancore.predict_shape(cmds, prog.plan.calibration),
                               rtol=0, atol=1e-9)


def test_noisy_execution_equals_plancore_execute_with_the_same_seed(build, tmp_path):
    cmds = plancore.paper_shape("Hook", pinches=2)
    prog = build.program(cmds)
    noise = ExecutionNoise(wire_theta_sigma_rad=0.004, pinch_theta_sigma_rad=0.003,
                           roll_sigma_rad=0.002, feed_sigma_mm=0.02)
    hw = _stream(prog, tmp_path, noise=noise, seed=11)
    ref = execute(cmds, prog.plan.calibration, noise, np.random.default_rng(11))
    np.testing.assert_allclose(hw.wire.shape(), ref.points, rtol=0, atol=1e-9)
    bends = np.add.reduceat(hw.wire.bends_rad, np.r_[0, np.cumsum(cmds.counts)[:-1]])
    np.testing.assert_allclose(bends[np.asarray(cmds.counts) > 0],
                               ref.bends_rad[np.asarray(cmds.counts) > 0], atol=1e-15)


def _torsion_signs(points):
    e = np.diff(points, axis=0)
    return np.sign([np.dot(np.cross(e[i], e[i + 1]), e[i + 2]) for i in range(len(e) - 2)])


def test_handedness_survives_the_motor_direction(build, tmp_path):
    # a right-handed helix (roll step -45 deg, see plancore.shapes) on a bench whose
    # nozzle motor turns the other way (direction -1)
    reversed_motor = parse_profile(default_profile_text().replace("direction = 1",
                                                                  "direction = -1"))
    cmds = plancore.CommandSequence.uniform(np.arange(10) * math.radians(-45), np.ones(10), 2.0)
    predicted = plancore.predict_shape(cmds, reversed_motor.calibration())
    assert np.all(_torsion_signs(predicted) > 0)  # right-handed
    right = build.program(cmds, reversed_motor)  # the profile knows the motor's sign
    hw = _stream(right, tmp_path, bench_profile=reversed_motor)
    assert np.all(_torsion_signs(hw.wire.shape()) > 0)
    np.testing.assert_allclose(hw.wire.shape(), predicted, atol=1e-9)
    wrong = build.program(cmds)  # a profile with the wrong sign mirrors the helix
    (tmp_path / "b").mkdir()
    hw2 = _stream(wrong, tmp_path / "b", bench_profile=reversed_motor)
    assert np.all(_torsion_signs(hw2.wire.shape()) < 0)


FAST = LinkTimeouts(ack_s=0.3, read_s=0.005, reconnect_delay_s=0.05)


def test_streaming_over_loopback_tcp(build, tmp_path):
    prog = build.program(plancore.paper_shape("S"))
    hw = VirtualBenchHardware(prog.profile)
    fw = VirtualFirmware(hw, rng=np.random.default_rng(3))
    stop, ready = threading.Event(), []
    t = threading.Thread(target=serve_tcp, args=(fw, "127.0.0.1", 0),
                         kwargs={"stop": stop, "on_ready": ready.append}, daemon=True)
    t.start()
    try:
        while not ready:
            stop.wait(0.01)
        url = ready[0]
        send_program(prog, lambda: open_port(url, read_timeout_s=0.005),
                     tmp_path / "p.journal", timeouts=FAST)
    finally:
        stop.set()
        t.join(5)
    np.testing.assert_allclose(hw.wire.shape(), prog.plan.document["predicted_points_mm"],
                               atol=1e-9)


@pytest.mark.skipif(not hasattr(os, "openpty"), reason="no pseudo-terminals on this platform")
def test_streaming_over_a_pty(build, tmp_path):
    prog = build.program(plancore.paper_shape("Angled"))
    hw = VirtualBenchHardware(prog.profile)
    fw = VirtualFirmware(hw, rng=np.random.default_rng(5))
    master, slave, path = open_pty()
    stop = threading.Event()
    t = threading.Thread(target=serve_pty, args=(fw, master), kwargs={"stop": stop},
                         daemon=True)
    t.start()
    try:
        send_program(prog, lambda: open_port(path, read_timeout_s=0.005),
                     tmp_path / "p.journal", timeouts=FAST)
    finally:
        stop.set()
        t.join(5)
        os.close(master)
        os.close(slave)
    np.testing.assert_allclose(hw.wire.shape(), prog.plan.document["predicted_points_mm"],
                               atol=1e-9)


def test_a_planner_plan_runs_on_the_virtual_robot(profile, tmp_path):
    planner = pytest.importorskip("plancore.planner", reason="the planner is not in this tree")
    cal = profile.calibration()
    target = plancore.predict_shape(plancore.paper_shape("Helix"), cal)
    result = planner.plan_tip(target, calibration=cal, limits=profile.hardware_limits(),
                              rng=np.random.default_rng(0), provenance={"file": "helix"})
    doc = plancore.loads_plan(plancore.dumps_plan(result.to_document()))
    prog = compile_plan(check_plan(doc, profile), profile)
    hw = _stream(prog, tmp_path)
    np.testing.assert_allclose(hw.wire.shape(), doc["predicted_points_mm"], rtol=0, atol=1e-9)


def test_long_steps_keep_the_link_alive_with_busy(build, tmp_path):
    # motion in simulated real time: the load step alone takes longer than the ack timeout
    prog = build.program(plancore.paper_shape("C", n=3))
    assert max(s.duration_s for s in prog.steps) > LinkTimeouts().ack_s
    clock = ManualClock()
    hw = VirtualBenchHardware(prog.profile)
    fw = VirtualFirmware(hw, clock=clock, rng=np.random.default_rng(1),
                         settings=FirmwareSettings(time_scale=1.0, keepalive_s=0.5))
    bench = VirtualBench(fw, clock=clock)
    report = send_program(prog, bench.open_port, tmp_path / "p.journal", clock=clock)
    assert report.completed and report.reconnects == 0
    assert report.stats.busy > 0 and report.stats.timeouts == 0 and report.stats.resends == 0
    # the simulated clock ran at least as long as the motions take
    assert clock.now() >= prog.duration_s
    assert [p.step_id for p in hw.pinches] == list(prog.pinch_ids)

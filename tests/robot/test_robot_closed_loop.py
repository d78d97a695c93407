"""Closed-loop streaming over the virtual robot: camera frames, re-planned steps, a cut
connection and a crashed host mid-job, each pinch applied exactly once."""

from __future__ import annotations

import json
import math
import time
from collections import Counter

import numpy as np
import pytest

import plancore
from plancore.closed_loop import ClosedLoopOptions
from plancore.execution import ExecutionNoise
from robot import (
    FaultSpec,
    HostCrashError,
    JournalError,
    LinkError,
    LinkTimeouts,
    ManualClock,
    VirtualBench,
    VirtualBenchHardware,
    VirtualFirmware,
)
from robot._camera import FolderCamera, VirtualCamera
from robot._closed_loop import send_closed_loop

NOISE = ExecutionNoise(wire_theta_sigma_rad=math.radians(0.3),
                       pinch_theta_sigma_rad=math.radians(0.5), roll_sigma_rad=math.radians(1))


def _bench(profile, spec, seed=0, theta=None):
    clock = ManualClock()
    hw = VirtualBenchHardware(profile, NOISE, np.random.default_rng(seed),
                              theta_per_pinch_rad=theta)
    fw = VirtualFirmware(hw, clock=clock, rng=np.random.default_rng(seed + 1))
    return VirtualBench(fw, spec, np.random.default_rng(seed + 2), clock), hw, clock


def _target(prog):
    return plancore.predict_shape(prog.plan.commands, prog.plan.calibration)


def test_closed_loop_job_survives_cuts_and_a_host_crash(build, tmp_path):
    prog = build.program(plancore.paper_shape("C"))
    theta = prog.plan.calibration.theta_per_pinch_rad * 1.06  # the wire bends 6 % more
    spec = FaultSpec(cut_after_steps=(7, 31, 58), host_crash_after_writes=(60,),
                     drop_rate=0.002)
    bench, hw, clock = _bench(prog.profile, spec, seed=3, theta=theta)
    camera = VirtualCamera(hw, 0.05, "3d", np.random.default_rng(9))
    journal = tmp_path / "plan.json.journal"
    runs, job = 0, None
    while runs < 20:
        runs += 1
        try:
            report, job = send_closed_loop(prog, _target(prog), camera, bench.open_port,
                                           journal, clock=clock,
                                           timeouts=LinkTimeouts(window=2),
                                           # no gate: every trim the loop wants is made,
                                           # this test is about trims through the cuts
                                           options=ClosedLoopOptions(act_z=0.0),
                                           rng=np.random.default_rng(runs))
            break
        except (HostCrashError, LinkError):
            continue  # the user runs the same command again
    assert job is not None and report.completed and runs > 1
    wire_job = hw.wire.job
    applied = [p.step_id for p in hw.pinches if p.job == wire_job]
    assert all(c == 1 for c in Counter(applied).values())
    pinch_slots = [s.id for s in job.steps.decided.values()
                   if s.id.pinch > 0 and any(mv.axis == "X" for mv in s.moves)]
    assert applied == sorted(pinch_slots, key=lambda sid: (sid.segment, sid.pinch))
    # the last bent segment was finished by trims at the profile's light level, each
    # once, through the cuts too
    m = prog.profile.hardware_limits().max_pinches
    trims = [p for p in hw.pinches if p.job == wire_job and p.step_id.pinch > m]
    assert trims and all(p.beta_deg == prog.profile.trim_pinch_level.beta_deg for p in trims)
    # the loop learnt the wire and shaped it closer than the plan would have
    assert job.ctrl.posterior.theta_mean_rad == pytest.approx(hw.wire.wire_theta_rad,
                                                              abs=math.radians(0.4))
    shape = hw.wire.shape()
    err = np.linalg.norm(shape[1:] - _target(prog)[1:], axis=1)
    assert err.mean() < 0.25


def test_folder_camera_round_trip(tmp_path):
    import json
    import threading

    from robot._camera import serve_folder_camera

    class _Wire:
        class state:  # noqa: N801 - a stand-in for WireProcessState
            points = np.array([[0, 0, 0], [0, -0.25, 1.98], [0, -0.75, 3.9]], dtype=float)

    class _Hw:
        wire = _Wire()

    stop = threading.Event()
    t = threading.Thread(target=serve_folder_camera, args=(tmp_path, _Hw()),
                         kwargs={"sigma_mm": 1e-9, "stop": stop}, daemon=True)
    t.start()
    try:
        meas = FolderCamera(tmp_path, timeout_s=5).measure(2, 0)
    finally:
        stop.set()
        t.join(5)
    assert meas.points_mm == pytest.approx(_Wire.state.points[1:], abs=1e-6)
    assert json.loads((tmp_path / "frame-0000.json").read_text())["frame"] == 0


def test_folder_camera_times_out_with_a_clear_message(tmp_path):
    cam = FolderCamera(tmp_path, timeout_s=0.05, sleep=lambda s: None)
    with pytest.raises(Exception, match="is the camera program running"):
        cam.measure(1, 0)


def test_a_finished_closed_loop_job_is_refused_and_its_journal_kept(build, tmp_path):
    prog = build.program(plancore.paper_shape("Angled"))
    bench, hw, clock = _bench(prog.profile, FaultSpec(), seed=5)
    camera = VirtualCamera(hw, 0.05, "3d", np.random.default_rng(2))
    journal = tmp_path / "plan.json.journal"
    report, job = send_closed_loop(prog, _target(prog), camera, bench.open_port, journal,
                                   clock=clock, rng=np.random.default_rng(0))
    assert report.completed
    cl = tmp_path / "plan.json.journal.closed-loop.jsonl"
    before = cl.read_bytes()
    kinds = [json.loads(x)["kind"] for x in before.decode().splitlines()]
    assert "estimate" in kinds  # the per-cycle estimate is in the journal for people
    with pytest.raises(JournalError, match="already executed to the end"):
        send_closed_loop(prog, _target(prog), camera, bench.open_port, journal, clock=clock,
                         rng=np.random.default_rng(1))
    assert cl.read_bytes() == before


def test_folder_camera_refuses_a_file_and_a_bad_timeout(tmp_path):
    f = tmp_path / "cam"
    f.write_text("not a folder")
    with pytest.raises(Exception, match="is a file, not a folder"):
        FolderCamera(f)
    with pytest.raises(Exception, match="positive number of seconds"):
        FolderCamera(tmp_path / "c2", timeout_s=0)


@pytest.mark.parametrize(("doc", "message"), [
    ({"frame": 0, "points_mm": [[0, 0, 2], [0, 0, 4]]}, r"expected 1 row .* got shape \(2, 3\)"),
    ({"frame": 0, "points_mm": [["two", 0, 2]]}, "must be a list of rows of numbers"),
    ({"frame": 3, "points_mm": [[0, 0, 2]]}, r"its \"frame\" is 3, expected 0"),
    ({"frame": 0}, r"no \"points_mm\""),
    ([1, 2], "expected a JSON object, got list"),
])
def test_folder_camera_names_what_is_wrong_with_a_frame(tmp_path, doc, message):
    (tmp_path / "frame-0000.json").write_text(json.dumps(doc))
    with pytest.raises(Exception, match=message) as info:
        FolderCamera(tmp_path, timeout_s=1).measure(1, 0)
    assert "replace frame-0000.json with a corrected frame" in str(info.value)


class _StraightWire:
    """A stand-in bench holding a wire of two bent segments (lab frame, mm)."""

    class wire:  # noqa: N801
        class state:  # noqa: N801
            points = np.array([[0, 0, 0], [0, -0.25, 1.98], [0, -0.75, 3.9]], dtype=float)


@pytest.mark.parametrize(("request_text", "message"), [
    ("{not json", "is not readable JSON"),
    ("[1, 2]", "expected a JSON object, got list"),
    ('{"frame": "zero", "segments_bent": 2}', r"its \"frame\" is 'zero', expected 0"),
    ('{"frame": 0}', r"\"segments_bent\" must be an integer >= 1, got None"),
    ('{"frame": 0, "segments_bent": 2, "mode": "4d"}', r"\"mode\" is '4d'"),
    ('{"frame": 0, "segments_bent": 5}', "2 segments protrude, the host expects 5"),
])
def test_virtual_camera_answers_a_malformed_request_with_a_clean_error(tmp_path,
                                                                       request_text, message):
    import threading

    from robot._camera import CameraError, serve_folder_camera

    (tmp_path / "request-0000.json").write_text(request_text)
    stop = threading.Event()
    t = threading.Thread(target=serve_folder_camera, args=(tmp_path, _StraightWire()),
                         kwargs={"sigma_mm": 1e-9, "stop": stop}, daemon=True)
    t.start()
    try:
        for _ in range(500):  # the camera answers the request the test wrote, not the host's
            if (tmp_path / "frame-0000.json").exists():
                break
            time.sleep(0.01)
        cam = FolderCamera(tmp_path, timeout_s=5)
        with pytest.raises(CameraError, match="the camera reports an error: .*" + message):
            cam.measure(2, 0)
        assert t.is_alive()  # it keeps serving: the next (good) request is answered
        meas = cam.measure(2, 1)
    finally:
        stop.set()
        t.join(5)
    assert meas.points_mm == pytest.approx(_StraightWire.wire.state.points[1:], abs=1e-6)
    body = json.loads((tmp_path / "frame-0000.json").read_text())
    assert body["frame"] == 0 and "error" in body


def test_frames_stating_an_implausible_noise_stop_the_job_before_the_next_bend(build, tmp_path):
    # the virtual robot's camera states sigma_mm 50 (firmware-sim --camera-sigma 50): the
    # host (its camera 0.05 mm) refuses the first frame, bends nothing more, journals
    # nothing of it; the same command with a camera that states its true noise continues
    import threading

    from plancore.closed_loop import ImplausibleMeasurementError
    from robot._camera import serve_folder_camera

    prog = build.program(plancore.paper_shape("C"))
    bench, hw, clock = _bench(prog.profile, FaultSpec(), seed=1)
    journal = tmp_path / "plan.json.journal"
    folder = tmp_path / "camera"

    def run_with(sigma, seed):
        stop = threading.Event()
        t = threading.Thread(target=serve_folder_camera, args=(folder, hw),
                             kwargs={"sigma_mm": sigma, "stop": stop,
                                     "rng": np.random.default_rng(4)}, daemon=True)
        t.start()
        try:
            return send_closed_loop(prog, _target(prog), FolderCamera(folder, timeout_s=10),
                                    bench.open_port, journal, clock=clock,
                                    rng=np.random.default_rng(seed))  # a new session id
        finally:
            stop.set()
            t.join(5)

    with pytest.raises(ImplausibleMeasurementError,
                       match=r"states sigma_mm = 50 mm, outside the plausible 0.01-0.25 mm"):
        run_with(50.0, 0)
    assert {p.step_id.segment for p in hw.pinches} == {1}  # no bend after segment 1's
    cl = tmp_path / "plan.json.journal.closed-loop.jsonl"
    assert "frame" not in [json.loads(x)["kind"] for x in cl.read_text().splitlines()]
    (folder / "frame-0000.json").unlink()  # the user deletes the refused frame
    report, job = run_with(0.05, 1)
    assert report.completed and len(job.ctrl.reports) >= 10


class _ScaledCamera:
    """A mis-calibrated camera: the virtual robot's frames, every coordinate x 1.05."""

    def __init__(self, hw, scale):
        self.inner, self.scale, self.sigma_mm = VirtualCamera(hw, 0.05, "3d",
                                                              np.random.default_rng(5)), scale, 0.05

    def measure(self, segments_bent, frame):
        from plancore.closed_loop import Measurement

        m = self.inner.measure(segments_bent, frame)
        return Measurement(m.segments_bent, self.scale * m.points_mm, m.sigma_mm, m.mode)


def test_a_camera_reading_5_percent_long_stops_the_job_by_the_third_bend(build, tmp_path):
    from plancore.closed_loop import ImplausibleMeasurementError

    prog = build.program(plancore.paper_shape("S"))
    bench, hw, clock = _bench(prog.profile, FaultSpec(), seed=2)
    with pytest.raises(ImplausibleMeasurementError,
                       match=r"camera frames up to segment [23]: they read the wire "
                             r"[3-7]\.\d \+/- \d\.\d % longer"):
        send_closed_loop(prog, _target(prog), _ScaledCamera(hw, 1.05), bench.open_port,
                         tmp_path / "plan.json.journal", clock=clock,
                         rng=np.random.default_rng(0))
    assert max(p.step_id.segment for p in hw.pinches) <= 3

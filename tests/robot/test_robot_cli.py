"""plan-tip send / export / firmware-sim: exit codes, one-line errors, end to end."""

from __future__ import annotations

import io
import json
import subprocess
import sys
import threading

import numpy as np
import pytest

import plancore
from robot import FORMATS, VirtualBenchHardware, VirtualFirmware
from tipplan_cli.main import main


@pytest.fixture
def plan_file(build, tmp_path):
    path = tmp_path / "plan.json"
    path.write_text(json.dumps(build.doc(plancore.paper_shape("S"), target={"file": "s.csv"})),
                    encoding="utf-8")
    return path


@pytest.fixture
def tcp_robot(profile, serve_robot):
    hw = VirtualBenchHardware(profile)
    fw = VirtualFirmware(hw, rng=np.random.default_rng(9))
    return serve_robot(fw), fw, hw


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def _one_line_error(capsys, code, rc):
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == code
    # one error line, last (a progress bar or prompt may come before it)
    errors = [ln for ln in err if "error:" in ln]
    assert len(errors) == 1 and err[-1] == errors[0] and errors[0].startswith("plan-tip ")
    return errors[0]


@pytest.mark.parametrize("fmt", sorted(FORMATS))
def test_export_every_format_to_stdout_and_file(plan_file, capsys, fmt, tmp_path):
    assert main(["export", str(plan_file), "--format", fmt]) == 0
    out = capsys.readouterr().out
    FORMATS[fmt].read(out)  # parses back
    target = tmp_path / f"out{FORMATS[fmt].suffix}"
    assert main(["export", str(plan_file), "--format", fmt, "--out", str(target)]) == 0
    assert target.read_text(encoding="utf-8") == out


def test_export_refuses_a_tampered_plan(plan_file, capsys):
    doc = json.loads(plan_file.read_text(encoding="utf-8"))
    doc["commands"]["counts"][0] = 4
    plan_file.write_text(json.dumps(doc), encoding="utf-8")
    line = _one_line_error(capsys, 2, main(["export", str(plan_file), "--format", "csv"]))
    assert "checksum mismatch" in line


def test_send_dry_run(plan_file, capsys):
    assert main(["send", str(plan_file), "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert "70 steps, 20 pinches" not in out  # S has one pinch per segment
    assert "10 pinches" in out and "roll error" in out


def test_send_dry_run_closed_loop_shows_the_job_layout(plan_file, capsys):
    assert main(["send", str(plan_file), "--dry-run", "--closed-loop"]) == 0
    out = capsys.readouterr().out
    # S: 10 segments; per segment 3 + 4 pinch + 7 trim slots + (v) + (vi), less one
    # feed, plus the load step: 1 + 10 * 16 - 1 = 160
    assert "closed loop: one job of 160 step slots" in out and "up to 7 trims" in out


def test_camera_without_closed_loop_is_refused(plan_file, capsys):
    line = _one_line_error(capsys, 2, main(["send", str(plan_file), "--dry-run",
                                             "--camera", "sim"]))
    assert "add --closed-loop" in line


def test_send_without_terminal_and_without_yes_is_refused(plan_file, capsys, monkeypatch,
                                                          tcp_robot):
    url, fw, _ = tcp_robot
    monkeypatch.setattr(sys, "stdin", io.StringIO(""))
    line = _one_line_error(capsys, 2, main(["send", str(plan_file), "--port", url]))
    assert "pass --yes" in line
    assert fw.session is None  # never connected


def test_send_streams_to_the_virtual_robot(plan_file, capsys, tcp_robot, build):
    url, fw, hw = tcp_robot
    assert main(["send", str(plan_file), "--port", url, "--yes"]) == 0
    assert "done: job" in capsys.readouterr().out
    doc = json.loads(plan_file.read_text(encoding="utf-8"))
    np.testing.assert_allclose(hw.wire.shape(), doc["predicted_points_mm"], atol=1e-9)
    assert len(hw.pinches) == 10


def test_declined_confirmation_stops_before_the_first_bend_then_resumes(plan_file, capsys,
                                                                        monkeypatch, tcp_robot):
    url, fw, hw = tcp_robot
    monkeypatch.setattr(sys, "stdin", _Tty("n\n"))
    line = _one_line_error(capsys, 2, main(["send", str(plan_file), "--port", url]))
    assert "stopped before step 4" in line
    assert hw.pinches == [] and fw.last == 3  # load, open, roll, close Stabilizer
    monkeypatch.setattr(sys, "stdin", _Tty("y\n"))
    assert main(["send", str(plan_file), "--port", url]) == 0
    assert "resumed at step 4" in capsys.readouterr().out
    assert len(hw.pinches) == 10


def test_send_refuses_a_plan_for_another_calibration_before_any_motion(build, tmp_path, capsys,
                                                                       tcp_robot):
    url, fw, hw = tcp_robot
    doc = build.doc(plancore.paper_shape("C"),
                    calibration=plancore.Calibration.from_degrees(6.89))
    path = tmp_path / "other.json"
    path.write_text(plancore.dumps_plan(doc), encoding="utf-8")
    line = _one_line_error(capsys, 2, main(["send", str(path), "--port", url, "--yes"]))
    assert "calibration" in line and "--force" in line
    assert fw.session is None and hw.pinches == []
    assert main(["send", str(path), "--port", url, "--yes", "--force"]) == 0
    assert "warning (--force)" in capsys.readouterr().err


def test_send_estop(tcp_robot, capsys):
    url, fw, _ = tcp_robot
    assert main(["send", "--estop", "--port", url]) == 0
    for _ in range(200):
        if fw.state == "halted":
            break
        threading.Event().wait(0.01)
    assert fw.state == "halted"


@pytest.mark.parametrize("argv", [
    ["send"],
    ["send", "plan.json"],
    ["firmware-sim", "--listen", "nohost"],
    ["firmware-sim", "--listen", "127.0.0.1:5555", "--noise", "pinch=-1"],
    ["firmware-sim", "--listen", "127.0.0.1:5555", "--faults", "melt=1"],
])
def test_usage_errors_are_one_line(argv, capsys, tmp_path, monkeypatch, build):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "plan.json").write_text(json.dumps(build.doc(plancore.paper_shape("C"))),
                                        encoding="utf-8")
    _one_line_error(capsys, 2, main(argv))


def test_firmware_sim_process_end_to_end(plan_file, tmp_path, capsys):
    record = tmp_path / "record.json"
    proc = subprocess.Popen(
        [sys.executable, "-m", "tipplan_cli.main", "firmware-sim", "--listen", "127.0.0.1:0",
         "--once", "--record", str(record), "--seed", "4", "--faults", "corrupt=2e-3,cut=9"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()
        assert line.startswith("virtual robot listening on socket://"), line
        url = line.split()[4]
        assert main(["send", str(plan_file), "--port", url, "--yes"]) == 0
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0
    rec = json.loads(record.read_text(encoding="utf-8"))
    assert [p["step_id"] for p in rec["pinches"]] == [f"{k}.4.1" for k in range(1, 11)]
    assert rec["fault_counts"]["cut_connections"] == 1
    (wire,) = rec["wires"].values()
    doc = json.loads(plan_file.read_text(encoding="utf-8"))
    np.testing.assert_allclose(wire["points_mm"], doc["predicted_points_mm"], atol=1e-9)

"""Small rough edges of issue 9, item 5: each is a clean one-line error (exit 2) or the
documented behaviour, never a traceback."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tipplan_cli.main import main

REPO = Path(__file__).resolve().parents[2]


def _one_error_line(capsys) -> str:
    err = capsys.readouterr().err
    lines = [ln for ln in err.strip().splitlines() if ln]
    assert "Traceback" not in err and len(lines) == 1, err
    return lines[0]


@pytest.mark.parametrize("args", [
    ["calibrate", "--chord", "1e-300"],
    ["calibrate", "--chord", "18.7", "--segment-length", "1e300"],
    ["calibrate", "--trials", "1e-300", "2e-300"],
])
def test_calibrate_extremes_are_clean_errors(capsys, args):
    assert main(args) == 2
    line = _one_error_line(capsys)
    assert "chord" in line or "segment_length" in line


@pytest.mark.parametrize("args", [
    ["--target", "x.csv", "--seed", "-1"],
    ["firmware-sim", "--listen", "127.0.0.1:0", "--seed", "-1"],
])
def test_a_negative_seed_is_refused_by_the_parser(capsys, args):
    with pytest.raises(SystemExit) as info:
        main(args)
    assert info.value.code == 2
    assert "negative; give an integer >= 0" in capsys.readouterr().err


def test_random_bytes_as_stl_say_what_is_wrong(tmp_path, capsys):
    f = tmp_path / "noise.stl"
    f.write_bytes(np.random.default_rng(9).bytes(3000))
    assert main(["--vessel", str(f), "--out", str(tmp_path / "o")]) == 2
    line = _one_error_line(capsys)
    assert "not an STL file" in line and "charset" not in line


def test_a_folder_as_vessel_is_called_a_folder(tmp_path, capsys):
    assert main(["--vessel", str(tmp_path), "--out", str(tmp_path / "o")]) == 2
    line = _one_error_line(capsys)
    assert "is a folder" in line and "does not exist" not in line


def test_an_empty_path_is_refused(tmp_path, capsys):
    assert main(["--path", "", "--out", str(tmp_path / "o")]) == 2
    assert "--path is empty" in _one_error_line(capsys)
    assert not (tmp_path / "o").exists()


def test_library_progress_bars_stay_off_a_non_terminal(capsys):
    from anatomy._api import _progress as anatomy_progress
    from anatomy.centerlines._voronoi_backend import _progress as centerline_progress

    for bar in (anatomy_progress(True), centerline_progress(True, 4)):
        bar.update(1)
        bar.close()
    assert capsys.readouterr().err == ""  # pytest's stderr is not a terminal


@pytest.mark.skipif(os.name != "posix", reason="SIGTERM")
def test_the_simulator_keeps_its_record_on_sigterm(tmp_path):
    record = tmp_path / "run.json"
    proc = subprocess.Popen([sys.executable, "-m", "tipplan_cli.main", "firmware-sim",
                             "--listen", "127.0.0.1:0", "--record", str(record)],
                            cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    try:
        line = proc.stdout.readline()  # "virtual robot listening on ..."
        assert "listening" in line
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    assert record.exists() and '"tipplan.firmware-sim-record"' in record.read_text()


def test_send_shows_no_progress_bar_in_a_pipe(tmp_path, capsys, serve_robot):
    import plancore
    from plancore.plandoc import dumps_plan
    from robot import VirtualBenchHardware, VirtualFirmware, load_profile

    prof = load_profile()
    plan = tmp_path / "plan.json"
    plan.write_text(dumps_plan({
        "wire": plancore.Wire().to_dict(), "calibration": prof.calibration().to_dict(),
        "limits": prof.hardware_limits().to_dict(),
        "commands": plancore.paper_shape("C").to_dict()}))
    url = serve_robot(VirtualFirmware(VirtualBenchHardware(prof)))
    assert main(["send", str(plan), "--port", url, "--yes"]) == 0
    err = capsys.readouterr().err
    assert "shaping" not in err and "%|" not in err  # pytest's stderr is not a terminal

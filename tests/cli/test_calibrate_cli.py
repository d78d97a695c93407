"""`plan-tip calibrate` as a user runs it: text, JSON, and one-line errors."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from tipplan_cli.main import main


def test_calibrate_prints_theta_and_interval(capsys):
    rc = main(["calibrate", "--chord", "18.7", "--chord-std", "0.21", "--segments", "10",
               "--segment-length", "2"])
    out = capsys.readouterr().out
    assert rc == 0
    assert "7.263 deg" in out and "6.640" in out and "7.841" in out


def test_calibrate_json(capsys):
    assert main(["calibrate", "--chord", "18.7", "--chord-std", "0.21", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["theta_star_deg"] == pytest.approx(7.263, abs=1e-3)
    assert d["interval_deg"] == pytest.approx([6.64, 7.84], abs=5e-3)


def test_curve_from_csv(tmp_path, capsys):
    csv = tmp_path / "trials.csv"
    csv.write_text("beta_deg,chord_mm\n30,19.2\n30,19.3\n40,18.7\n40,18.8\n50,18.0\n")
    assert main(["calibrate", "--curve", str(csv), "--beta", "40", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    t = d["servo_curve"]["theta_deg"]
    assert t == sorted(t)


@pytest.mark.parametrize("argv", [
    ["calibrate", "--chord", "20", "--segments", "10", "--segment-length", "2"],
    ["calibrate", "--chord", "-1"],
    ["calibrate", "--chord", "nan"],
    ["calibrate", "--chord", "5", "--segments", "1"],
    ["calibrate", "--chord", "5", "--segment-length", "-2"],
])
def test_bad_input_exits_nonzero_with_one_line_no_traceback(argv):
    proc = subprocess.run([sys.executable, "-m", "tipplan_cli.main", *argv],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "error" in lines[0] and "Traceback" not in proc.stderr

"""``plan-tip [plan]``: outputs, exit codes, one-line errors."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from plancore import forward_points, loads_plan
from plancore.planner import PlanResult
from tipplan_cli.main import main

THETA = math.radians(7.263)


@pytest.fixture()
def tip_csv(tmp_path):
    rolls = np.array([0.0, 0.5, 0.5, 1.0, 1.0, 2.0])
    counts = np.array([1, 2, 0, 1, 3, 1])
    pts = forward_points(rolls, counts * THETA, np.full(6, 2.0))
    f = tmp_path / "tip.csv"
    f.write_text("x,y,z\n" + "\n".join(",".join(f"{v:.12f}" for v in p) for p in pts) + "\n",
                 encoding="utf-8")
    return f, counts


def test_default_command_writes_a_verified_plan(tip_csv, tmp_path, capsys):
    f, counts = tip_csv
    out = tmp_path / "out"
    # the target's rolls are off the profile's 0.0375 deg grid: plan on a continuous grid
    assert main(["--target", str(f), "--out", str(out), "--theta-deg", "7.263",
                 "--roll-step-deg", "0"]) == 0
    text = capsys.readouterr().out
    assert "RMS" in text and "global roll" in text and str(out / "plan.json") in text
    doc = loads_plan((out / "plan.json").read_text(encoding="utf-8"))
    assert tuple(doc["commands"]["counts"]) == tuple(int(c) for c in counts)
    assert doc["errors"]["rms_mm"] < 1e-6
    assert doc["target"]["path"] == str(f) and len(doc["target"]["file_sha256"]) == 64
    assert PlanResult.from_document(doc).to_document() == doc


def test_json_prints_the_same_document(tip_csv, tmp_path, capsys):
    f, _ = tip_csv
    out = tmp_path / "o"
    assert main(["plan", "--target", str(f), "--out", str(out), "--json", "--exact",
                 "--max-pinches", "3", "--roll-step-deg", "0.0375"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed == json.loads((out / "plan.json").read_text(encoding="utf-8"))
    assert printed["solver"]["exact"] is True and printed["limits"]["max_pinches"] == 3
    # default calibration: the paper's chord equation (18.7 mm over 10 x 2 mm)
    assert printed["calibration"]["theta_per_pinch_deg"] == pytest.approx(7.263, abs=1e-3)


def test_rigid_alignment_from_the_command_line(tip_csv, tmp_path, capsys):
    f, _ = tip_csv
    assert main(["--target", str(f), "--out", str(tmp_path), "--align", "rigid",
                 "--theta-deg", "7.263"]) == 0
    assert "rigid alignment" in capsys.readouterr().out


@pytest.mark.parametrize("args, needle", [
    (["--target", "{missing}"], "not found"),
    (["--target", "{bad}"], "line 3"),
    (["--target", "{long}", "--exact"], "exact mode"),
    (["--target", "{tip}", "--max-pinches", "0"], "max_pinches"),
    (["--target", "{tip}", "--theta-deg", "-3"], "theta_deg"),
    (["--target", "{tip}", "--roll-step-deg", "500"], "roll-step-deg"),
])
def test_user_errors_exit_2_with_one_line(tip_csv, tmp_path, capsys, args, needle):
    f, _ = tip_csv
    bad = tmp_path / "bad.csv"
    bad.write_text("0,0,0\n0,0,1\n0,zero,2\n", encoding="utf-8")
    long = tmp_path / "long.csv"
    long.write_text("0,0,0\n0,0,20\n", encoding="utf-8")
    paths = {"missing": tmp_path / "missing.csv", "bad": bad, "long": long, "tip": f}
    argv = [a.format(**{k: str(v) for k, v in paths.items()}) for a in args]
    out = tmp_path / "never"
    assert main([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert needle in err and err.count("\n") == 1 and "Traceback" not in err
    assert not out.exists()  # nothing half-written


def test_target_and_vessel_are_exclusive(tip_csv, tmp_path):
    f, _ = tip_csv
    with pytest.raises(SystemExit) as exc:
        main(["plan", "--target", str(f), "--vessel", str(f), "--out", str(tmp_path)])
    assert exc.value.code == 2


def test_joints_option_takes_rows_as_joints(tip_csv, tmp_path, capsys):
    f, counts = tip_csv
    out = tmp_path / "j"
    assert main(["--target", str(f), "--out", str(out), "--joints", "--json",
                 "--theta-deg", "7.263"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["target"]["joints"] is True and doc["commands"]["feeds_mm"] == [2.0] * 6
    assert tuple(doc["commands"]["counts"]) == tuple(int(c) for c in counts)

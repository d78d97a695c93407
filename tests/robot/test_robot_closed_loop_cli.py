"""``plan-tip send --closed-loop --camera sim`` against a ``plan-tip firmware-sim`` process:
on the virtual robot's default wire (no execution error) the closed loop is no worse
than the open loop."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

import plancore
from tipplan_cli.main import main


def _rms(a, b):
    return float(np.sqrt(np.mean(np.sum((np.asarray(a)[1:] - np.asarray(b)[1:]) ** 2, axis=1))))


@pytest.mark.parametrize("shape", ["C", "Hook"])
def test_closed_loop_on_an_exact_wire_is_no_worse_than_open_loop(build, tmp_path, shape):
    cmds = plancore.paper_shape(shape)
    cal = build.profile.calibration()
    # a target the plan does not reach exactly (the same shape at a 4 % larger bend per
    # pinch): the plan's own error is what the open loop gives on an exact wire
    target = plancore.predict_shape(cmds, plancore.Calibration(1.04 * cal.theta_per_pinch_rad))
    doc = build.doc(cmds, target_points_mm=target.tolist())
    planned = _rms(doc["predicted_points_mm"], target)
    plan = tmp_path / "plan.json"
    plan.write_text(json.dumps(doc), encoding="utf-8")
    record = tmp_path / "record.json"
    proc = subprocess.Popen(
        [sys.executable, "-m", "tipplan_cli.main", "firmware-sim", "--listen", "127.0.0.1:0",
         "--once", "--record", str(record), "--seed", "3"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()
        assert line.startswith("virtual robot listening on socket://"), line
        url = line.split()[4]
        assert main(["send", str(plan), "--port", url, "--closed-loop", "--camera", "sim",
                     "--yes"]) == 0
        proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0
    (wire,) = json.loads(record.read_text(encoding="utf-8"))["wires"].values()
    closed = _rms(wire["points_mm"], target)
    assert planned > 0.05, planned
    # the camera's 0.05 mm noise must not make the tip worse than the plan (0.005 mm:
    # a tenth of the camera noise); a closed loop that re-planned for the noise ended
    # 0.03-0.06 mm worse here
    assert closed <= planned + 0.005, (closed, planned)
    assert not math.isnan(closed)

"""``plan-tip``: every plan carries its executed result; robust by default against a
vessel, the best fit by default for a point target, ``--robust`` and ``--nominal``."""

from __future__ import annotations

import json

import numpy as np
import pytest

import robot
from plancore.planner import plan_tip
from tipplan_cli.main import main


@pytest.fixture(scope="module")
def target_csv(tmp_path_factory):
    """A 3D bend no plan fits exactly (the search keeps runners-up)."""
    s = np.linspace(0.0, 12.0, 60)
    pts = np.column_stack([0.02 * s ** 2, 0.004 * s ** 3 / 3, s])
    path = tmp_path_factory.mktemp("target") / "bend.csv"
    path.write_text("x,y,z\n" + "\n".join(",".join(f"{v:.6f}" for v in p) for p in pts) + "\n")
    return path


def _plan(tmp_path, name, target_csv, *extra):
    out = tmp_path / name
    assert main(["--target", str(target_csv), "--segment-length", "2", "--out", str(out),
                 "--no-report", *extra]) == 0
    return json.loads((out / "plan.json").read_text(encoding="utf-8"))


def test_plan_json_carries_the_executed_result(tmp_path, target_csv, capsys):
    doc = _plan(tmp_path, "robust", target_csv, "--robust")
    text = capsys.readouterr().out
    ex = doc["executed"]
    assert ex["samples"] == 200 and ex["choice"]["mode"] == "robust"
    assert ex["seed"] == 0 and ex["planned_rms_mm"] == pytest.approx(doc["errors"]["rms_mm"])
    noise = robot.load_profile().execution_noise()
    assert ex["noise"]["roll_sigma_deg"] == pytest.approx(np.degrees(noise.roll_sigma_rad))
    # under the Table I noise the wire ends far from the model's fit
    assert ex["rms_mean_mm"] > 5 * doc["errors"]["rms_mm"]
    assert ex["rms_p95_mm"] >= ex["rms_median_mm"]
    assert len(ex["choice"]["candidates"]) >= 2
    assert "executed open loop" in text and "--closed-loop" in text
    # the same command again: the same numbers (seeded)
    again = _plan(tmp_path, "again", target_csv, "--robust")["executed"]
    for key in ("rms_mean_mm", "rms_p95_mm", "tip_error_mean_mm", "max_error_mean_mm"):
        assert again[key] == ex[key]
    other = _plan(tmp_path, "seed1", target_csv, "--robust", "--seed", "1")["executed"]
    assert other["rms_mean_mm"] != ex["rms_mean_mm"]


def test_nominal_gives_the_planners_best_fit(tmp_path, target_csv):
    doc = _plan(tmp_path, "nominal", target_csv, "--nominal", "--samples", "50")
    ex = doc["executed"]
    assert ex["choice"]["mode"] == "nominal" and ex["samples"] == 50
    assert "nominal_plan" not in ex
    # the planner called directly with the same seed gives the same commands
    prof = robot.load_profile()
    pts = np.loadtxt(target_csv, delimiter=",", skiprows=1)
    from plancore import Wire

    wire = Wire(tip_length_mm=prof.tip_length_mm, diameter_mm=prof.wire_diameter_mm,
                segment_length_mm=2.0, n_segments=10, name=str(prof.wire_setting("name")))
    direct = plan_tip(pts, calibration=prof.calibration(), limits=prof.hardware_limits(),
                      wire=wire, segment_length_mm=2.0, rng=np.random.default_rng(0),
                      free_feeds=True)
    assert tuple(doc["commands"]["counts"]) == direct.counts
    np.testing.assert_allclose(doc["commands"]["rolls_rad"], direct.rolls_rad, atol=1e-12)


def test_a_point_target_keeps_the_best_fit_by_default(tmp_path, target_csv):
    # no wall to keep off: the default is the planner's best fit, still with its executed
    # result; --robust chooses among the runners-up by the executed RMS
    doc = _plan(tmp_path, "default", target_csv, "--samples", "50")
    nominal = _plan(tmp_path, "nominal2", target_csv, "--nominal", "--samples", "50")
    assert doc["executed"]["choice"]["mode"] == "nominal"
    assert doc["commands"] == nominal["commands"]


def test_nominal_and_robust_exclude_each_other(tmp_path, target_csv, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--target", str(target_csv), "--out", str(tmp_path / "x"), "--nominal",
              "--robust"])
    assert exc.value.code == 2
    assert "not allowed with argument" in capsys.readouterr().err


@pytest.mark.parametrize("value", ["0", "-3", "1000001"])
def test_bad_samples_exit_2_with_one_line(tmp_path, target_csv, capsys, value):
    code = main(["--target", str(target_csv), "--out", str(tmp_path / "x"), "--samples", value])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "--samples" in err[0]
    assert not (tmp_path / "x" / "plan.json").exists()

"""The main job end to end on the bundled phantom: files and the numbers in them."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest
from matplotlib import image as mpimg

import robot
from plancore import forward_points, loads_plan
from tipplan_cli.main import main

EXPECTED_FILES = ("plan.json", "sequence.csv", "target.csv", "centerlines.csv",
                  "report_vessel_path.png", "report_target_vs_plan.png",
                  "report_segment_errors.png")


@pytest.fixture(scope="module")
def phantom_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("phantom")
    assert main(["--out", str(out)]) == 0  # no arguments: ica_pcom on the phantom
    return out


def test_all_files_are_written(phantom_run):
    for name in EXPECTED_FILES:
        assert (phantom_run / name).stat().st_size > 0, name


def test_plan_numbers_are_consistent_with_the_model(phantom_run):
    doc = loads_plan((phantom_run / "plan.json").read_text(encoding="utf-8"))
    cmd, cal, lim = doc["commands"], doc["calibration"], doc["limits"]
    counts = np.array(cmd["counts"])
    assert counts.min() >= 0 and counts.max() <= lim["max_pinches"]
    # rolls on the profile's grid
    steps = np.array(cmd["rolls_rad"]) / lim["roll_step_rad"]
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-6)
    # the predicted shape is the forward model of the commands (recomputed here)
    pred = forward_points(cmd["rolls_rad"], counts * cal["theta_per_pinch_rad"],
                          cmd["feeds_mm"])
    np.testing.assert_allclose(pred, doc["predicted_points_mm"], atol=1e-9)
    # the stored errors are the point distances at the joints (base left out)
    e = np.linalg.norm(pred[1:] - np.array(doc["target_points_mm"])[1:], axis=1)
    np.testing.assert_allclose(e, doc["errors"]["per_point_mm"], atol=1e-9)
    assert doc["errors"]["rms_mm"] == pytest.approx(math.sqrt(np.mean(e**2)), abs=1e-12)
    # the feeds cover the 20 mm window: n = 10 segments of about 2 mm
    assert len(counts) == 10 and sum(cmd["feeds_mm"]) == pytest.approx(20.0, abs=0.1)
    # a follower of the ICA into the PComm within a few tenths of a millimetre
    assert doc["errors"]["rms_mm"] < 0.4
    assert doc["relaxed_rms_mm"] <= doc["errors"]["rms_mm"] + 1e-9


def test_anatomy_target_and_fit_check_are_in_the_plan(phantom_run):
    doc = json.loads((phantom_run / "plan.json").read_text(encoding="utf-8"))
    anat = doc["anatomy"]
    target = np.array(anat["target"]["patient_points_mm"])
    tip = np.array(anat["planned_tip_patient_mm"])
    # the planned tip starts where the window starts, in patient coordinates
    np.testing.assert_allclose(tip[0], target[0], atol=1e-4)
    # and ends near the window's distal end (within the plan's worst error)
    assert np.linalg.norm(tip[-1] - target[-1]) < doc["errors"]["max_mm"] + 0.05
    fit = anat["fit_check"]
    assert fit["penetrates_wall"] is False and fit["min_clearance_mm"] > 0
    assert doc["profile"]["sha256"] == robot.load_profile().sha256


def test_sequence_csv_matches_the_plan(phantom_run):
    doc = json.loads((phantom_run / "plan.json").read_text(encoding="utf-8"))
    rows = list(csv.DictReader((phantom_run / "sequence.csv").read_text().splitlines()))
    assert len(rows) == 10
    for k, row in enumerate(rows):
        assert int(row["k"]) == k + 1
        assert int(row["pinches"]) == doc["commands"]["counts"][k]
        assert float(row["feed_mm"]) == pytest.approx(doc["commands"]["feeds_mm"][k], abs=1e-3)
        diff = (float(row["roll_deg"]) - doc["commands"]["rolls_deg"][k] + 180) % 360 - 180
        assert abs(diff) < 1e-3


def test_centerlines_csv_has_radii(phantom_run):
    rows = list(csv.DictReader((phantom_run / "centerlines.csv").read_text().splitlines()))
    radii = np.array([float(r["radius"]) for r in rows])
    # the phantom's radii range from the ACoA (0.6 mm) to the cavernous ICA (2.5 mm)
    assert radii.min() > 0.3 and radii.max() < 3.0


def test_report_figures_are_real_images(phantom_run):
    for name in EXPECTED_FILES:
        if name.endswith(".png"):
            img = mpimg.imread(phantom_run / name)
            assert img.shape[0] > 300 and img.shape[1] > 500
            assert img[..., :3].std() > 0.05  # not a blank canvas


def test_json_prints_the_plan_document(tmp_path, capsys):
    assert main(["--path", "ica_mca", "--out", str(tmp_path), "--json", "--no-report"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed == json.loads((tmp_path / "plan.json").read_text(encoding="utf-8"))
    assert printed["anatomy"]["target"]["kind"] == "anatomy"


@pytest.mark.parametrize("argv, needle", [
    (["--path", "ica_nowhere"], "nowhere"),
    (["--path", "ica"], "FROM_TO"),
])
def test_anatomy_user_errors_exit_2_with_one_line(tmp_path, capsys, argv, needle):
    out = tmp_path / "never"
    assert main([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "error" in err[0]
    assert not out.exists()


def test_plan_and_send_to_the_virtual_robot(tmp_path, serve_robot):
    hw = robot.VirtualBenchHardware(robot.load_profile())
    url = serve_robot(robot.VirtualFirmware(hw, rng=np.random.default_rng(1)))
    assert main(["--path", "ica_pcom", "--out", str(tmp_path), "--no-report",
                 "--send", url, "--yes"]) == 0
    doc = json.loads((tmp_path / "plan.json").read_text(encoding="utf-8"))
    # the virtual robot shaped exactly the planned wire, every pinch once
    np.testing.assert_allclose(hw.wire.shape(), doc["predicted_points_mm"], atol=1e-9)
    assert len(hw.pinches) == sum(doc["commands"]["counts"])


def test_a_tip_through_the_wall_exits_3_and_is_not_sent(tmp_path, capsys):
    # the ACA takes off at about 100 deg: 4 pinches of 7.26 deg per 2 equal mm cannot
    # follow it, and without the lumen in the NLP the tip cuts the corner
    old = ["--path", "ica_aca", "--out", str(tmp_path), "--no-report", "--uniform-feeds",
           "--no-lumen"]
    assert main(old) == 3
    err = capsys.readouterr().err
    assert "penetrates the vessel wall" in err
    doc = json.loads((tmp_path / "plan.json").read_text(encoding="utf-8"))
    assert doc["anatomy"]["fit_check"]["penetrates_wall"] is True
    # --send on it: the documented exit status of a penetrating plan (3), not sent
    assert main([*old, "--send", "socket://127.0.0.1:9", "--yes"]) == 3
    err = capsys.readouterr().err
    assert "nothing was sent" in err and "cannot open" not in err


def test_when_no_plan_fits_it_says_so_and_send_refuses(tmp_path, capsys):
    # a 3 mm margin on a vessel of radius ~2 mm: no plan can keep it
    out = tmp_path / "o"
    assert main(["--path", "ica_mca", "--out", str(out), "--no-report",
                 "--clearance-margin", "3", "--segments", "5"]) == 3
    err = capsys.readouterr().out + capsys.readouterr().err
    doc = json.loads((out / "plan.json").read_text(encoding="utf-8"))
    assert doc["lumen"]["feasible"] is False
    assert doc["lumen"]["violation_mm"] > 0.5
    assert "no plan within the profile's limits keeps the tip inside" in err
    assert main(["send", str(out / "plan.json"), "--dry-run"]) == 2
    assert "no plan stays inside the vessel" in capsys.readouterr().err


def test_aca_plans_inside_with_the_lumen_and_free_feeds(tmp_path, capsys):
    assert main(["--path", "ica_aca", "--out", str(tmp_path), "--no-report"]) == 0
    doc = json.loads((tmp_path / "plan.json").read_text(encoding="utf-8"))
    lum = doc["lumen"]
    assert lum["feasible"] and lum["min_clearance_mm"] >= lum["required_clearance_mm"] - 1e-3
    assert not doc["anatomy"]["fit_check"]["penetrates_wall"]
    # the whole wire, not the joints only, and the comparison without the lumen
    assert len(lum["clearance_along_wire"]["s_mm"]) > 300
    assert doc["unconstrained"]["rms_mm"] > 0
    assert doc["feeds"]["mode"] == "free"
    # on the stage grid, their sum the grid value nearest to the target's length
    assert abs(sum(doc["commands"]["feeds_mm"]) - doc["feeds"]["grid_total_mm"]) < 1e-9
    step = doc["limits"]["feed_step_mm"]
    assert abs(doc["feeds"]["grid_total_mm"] - doc["feeds"]["target_length_mm"]) <= step / 2


def test_a_mesh_read_in_the_wrong_units_is_refused(tmp_path, capsys):
    from anatomy.phantom import bundled_mesh_path

    assert main(["--vessel", str(bundled_mesh_path()), "--units", "m", "--path", "ica_pcom",
                 "--out", str(tmp_path / "o")]) == 2
    assert "--units mm" in capsys.readouterr().err


def test_what_if_limits_keep_the_feed_grid_and_stale_files_go(tmp_path, capsys):
    rolls = np.zeros(5)
    pts = forward_points(rolls, np.full(5, 6 * math.radians(7.263)), np.full(5, 2.0))
    f = tmp_path / "hook.csv"
    f.write_text("\n".join(",".join(f"{v:.9f}" for v in p) for p in pts) + "\n")
    out = tmp_path / "o"
    # an earlier run in the folder wrote a sequence; a user's file sits beside it
    assert main(["--target", str(f), "--out", str(out), "--no-report"]) == 0
    assert (out / "sequence.csv").exists()
    (out / "notes.txt").write_text("mine")
    capsys.readouterr()
    # 6 pinches: more than the profile's 4, so the plan is written but not compiled
    assert main(["--target", str(f), "--max-pinches", "6", "--out", str(out),
                 "--no-report"]) == 0
    text = capsys.readouterr().out
    assert "not compiled" in text
    doc = json.loads((out / "plan.json").read_text(encoding="utf-8"))
    assert doc["commands"]["counts"] == [6] * 5
    assert doc["limits"]["feed_step_mm"] == pytest.approx(1 / 320)
    assert not (out / "sequence.csv").exists()  # the earlier run's, stale: removed
    assert (out / "notes.txt").read_text() == "mine"  # not the tool's: kept


def test_a_target_in_metres_gets_a_units_hint(tmp_path, capsys):
    f = tmp_path / "m.csv"
    f.write_text("0,0,0\n0,0,0.01\n0,0.001,0.02\n")
    assert main(["--target", str(f), "--out", str(tmp_path / "o")]) == 2
    assert "metres" in capsys.readouterr().err


def test_a_13_mm_tip_plans_with_the_segments_it_implies(tmp_path, capsys):
    # issue 9 item 5: --tip-length below 20 mm used to fail (n stayed 10)
    out = tmp_path / "o"
    assert main(["--path", "ica_mca", "--tip-length", "13", "--out", str(out),
                 "--no-report"]) == 0
    doc = json.loads((out / "plan.json").read_text(encoding="utf-8"))
    assert doc["wire"]["n_segments"] == 7 and doc["wire"]["tip_length_mm"] == 13
    # the feeds add up to the target polyline's length (chords of the 13 mm window)
    assert 12.9 < sum(doc["commands"]["feeds_mm"]) <= 13.0
    assert main(["--path", "ica_mca", "--tip-length", "13", "--segments", "5",
                 "--segment-length", "2", "--out", str(out)]) == 2
    assert "give two of them" in capsys.readouterr().err

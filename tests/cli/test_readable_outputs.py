"""The main job's words and numbers a clinician reads (issue 21, sections 2 to 4): the side,
the turn of the shaft, where the narrowest point is, what --segments auto tried, what
--no-report skips, the stage times, light start-up, and feeds on the grid as asked."""

from __future__ import annotations

import contextlib
import io
import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from anatomy.paths import path_side, path_words
from plancore import arc_length, forward_points, loads_plan
from tipplan_cli.main import main
from tipplan_cli.pipeline import segment_choice_lines

REPO = Path(__file__).resolve().parents[2]


def _run(args: list[str]) -> tuple[int, str]:
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = main(args)
    return code, buf.getvalue()


@pytest.fixture(scope="module")
def phantom(tmp_path_factory):
    out = tmp_path_factory.mktemp("phantom")
    timings = out.parent / "timings.json"
    code, text = _run(["--out", str(out), "--timings", str(timings)])
    assert code == 0
    return out, text, json.loads(timings.read_text(encoding="utf-8"))


def _line(text: str, head: str) -> str:
    return next(line for line in text.splitlines() if line.startswith(head))


def test_summary_names_the_side_in_words(phantom):
    _, text, _ = phantom
    path = _line(text, "path ")
    assert "left ICA to left PComm" in path and "without -r is the left side" in path
    assert path_words("ica-r_pcom-r") == "right ICA to right PComm"
    assert path_side("ica-r_pcom-r") == "right" and path_side("ica_pcom") == "left"
    assert path_words("basilar_pca-r") == "basilar artery to right PCA"
    assert path_side("port0_port1") is None
    assert "does not say the side" in path_words("port0_port1")


def test_summary_says_which_way_to_turn_the_shaft(phantom):
    out, text, _ = phantom
    g = loads_plan((out / "plan.json").read_text(encoding="utf-8"))["global_roll_deg"]
    shaft = _line(text, "shaft ")
    assert f"turn the shaft {abs(g):.1f} deg" in shaft
    assert ("counterclockwise" in shaft) == (g < 0) and "clockwise" in shaft
    assert "seen from the operator's end looking along the wire towards the tip" in shaft


def test_send_ends_with_the_turn_of_the_shaft(phantom):
    out, _, _ = phantom
    g = loads_plan((out / "plan.json").read_text(encoding="utf-8"))["global_roll_deg"]
    code, text = _run(["send", str(out / "plan.json"), "--dry-run"])
    assert code == 0
    last = text.strip().splitlines()[-1]
    assert last.startswith("next: load the wire, then turn the shaft")
    assert f"{abs(g):.1f} deg" in last and ("counterclockwise" in last) == (g < 0)


def test_stage_times_are_written_and_summarised(phantom):
    _, text, timings = phantom
    stages = timings["stages"]
    for name in ("anatomy", "plan", "plan without lumen", "fit check", "files",
                 "report scene", "figure: vessel", "figure: target vs plan",
                 "figure: errors", "report.html + slicer/"):
        assert stages[name]["wall_s"] >= 0 and stages[name]["cpu_s"] >= 0, name
    serial = sum(r["wall_s"] for r in stages.values() if not r["parallel"])
    assert timings["total"]["wall_s"] == pytest.approx(serial)
    assert timings["total"]["cpu_s"] == pytest.approx(sum(r["cpu_s"] for r in stages.values()))
    assert _line(text, "time ").startswith("time     ")


def test_no_report_says_what_it_skips_and_does_it(tmp_path):
    import argparse

    from tipplan_cli.commands import plan as plan_cmd

    p = argparse.ArgumentParser()
    plan_cmd.add_arguments(p)
    help_text = " ".join(next(a.help for a in p._actions if "--no-report" in a.option_strings)
                         .split())
    for word in ("PNG", "report.html", "slicer/", "plan.json"):
        assert word in help_text
    code, _ = _run(["--uniform-feeds", "--no-lumen", "--no-report", "--out", str(tmp_path)])
    assert code == 0
    assert not list(tmp_path.glob("*.png")) and not (tmp_path / "report.html").exists()
    assert not (tmp_path / "slicer").exists()
    for name in ("plan.json", "sequence.csv", "target.csv", "centerlines.csv"):
        assert (tmp_path / name).is_file()


def test_uniform_no_lumen_gives_the_narrowest_point_in_mm(tmp_path):
    code, text = _run(["--uniform-feeds", "--no-lumen", "--no-report", "--out", str(tmp_path)])
    assert code == 0
    fit = _line(text, "fit ")
    assert "sample" not in fit
    s = float(re.search(r"at (\d+\.\d+) mm along the tip \(segment (\d+)\)", fit).group(1))
    doc = loads_plan((tmp_path / "plan.json").read_text(encoding="utf-8"))
    clear = np.asarray(doc["anatomy"]["fit_check"]["clearance_mesh_mm"])
    # independently: the wire sampled every 0.05 mm along its straight segments, the
    # sample of least clearance, its arc length from the base
    pts = np.asarray(doc["predicted_points_mm"])
    samples = [pts[:1]]
    for a, b in zip(pts[:-1], pts[1:], strict=True):
        k = max(1, math.ceil(float(np.linalg.norm(b - a)) / 0.05))
        samples.append(a + (np.arange(1, k + 1)[:, None] / k) * (b - a))
    wire = np.vstack(samples)
    assert wire.shape[0] == clear.size
    expected = float(np.sum(np.linalg.norm(np.diff(wire[:int(np.argmin(clear)) + 1], axis=0),
                                           axis=1)))
    assert s == pytest.approx(expected, abs=0.006)  # printed to 0.01 mm
    seg = int(re.search(r"\(segment (\d+)\)", fit).group(1))
    joints = np.concatenate([[0.0], np.cumsum(np.asarray(doc["commands"]["feeds_mm"])[::-1])])
    assert joints[len(joints) - 1 - seg] - 1e-9 <= expected <= joints[len(joints) - seg] + 1e-9


def test_segments_auto_says_what_it_tried_and_why():
    rows = [{"n": 6, "rms_mm": 0.30, "feasible": True, "plan_time_s": 1, "chosen": False},
            {"n": 8, "rms_mm": 0.1004, "feasible": True, "plan_time_s": 1, "chosen": True},
            {"n": 10, "rms_mm": 0.085, "feasible": True, "plan_time_s": 1, "chosen": False},
            {"n": 12, "rms_mm": 0.05, "feasible": False, "plan_time_s": 1, "chosen": False}]
    tried, why = segment_choice_lines({"candidates": rows})
    for n in (6, 8, 10, 12):
        assert f"{n} (RMS" in tried
    assert "12 (RMS 0.050 mm, leaves the vessel)" in tried
    # by hand: best inside the vessel 0.085 mm; 0.085 * 1.05 + 0.01 = 0.09925 mm
    assert "chose n = 8" in why and "0.085 mm" in why and "0.099 mm" in why
    assert segment_choice_lines(None) == []


def test_help_starts_without_the_heavy_libraries():
    code = ("import sys, contextlib, io\n"
            "from tipplan_cli.main import main\n"
            "out = io.StringIO()\n"
            "with contextlib.redirect_stdout(out), contextlib.suppress(SystemExit):\n"
            "    main(['--help'])\n"
            "assert 'plan-tip send' in out.getvalue()\n"
            "heavy = ['scipy.stats', 'scipy.optimize', 'matplotlib', 'plotly', 'vtk',\n"
            "         'vtkmodules', 'numba', 'trimesh', 'cvxpy', 'anatomy', 'dask',\n"
            "         'plancore.paper_validation', 'plancore.closed_loop', 'robot._closed_loop',\n"
            "         'tipplan_cli.benchsuite', 'tqdm']\n"
            "print('loaded:', ' '.join(m for m in heavy if m in sys.modules))\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=REPO, env={"PYTHONPATH": str(REPO), "PATH": "/usr/bin:/bin"},
                          check=True)
    assert proc.stdout.strip() == "loaded:"


def test_target_feeds_are_the_grid_steps_asked_for(shared_dir, tmp_path):
    """p00 is 19.99999985 mm long: 10 feeds of 2 mm (640 stage steps each), and the plan's
    RMS is its RMS against the whole target, re-evaluated here."""
    target = shared_dir / "data" / "planner_reference" / "p00.csv"
    code, _ = _run(["--target", str(target), "--uniform-feeds", "--segments", "10",
                    "--segment-length", "2", "--no-report", "--out", str(tmp_path)])
    assert code == 0
    doc = loads_plan((tmp_path / "plan.json").read_text(encoding="utf-8"))
    cmd = doc["commands"]
    steps = np.asarray(cmd["feeds_mm"]) * 320
    np.testing.assert_array_equal(np.round(steps), 640)
    np.testing.assert_allclose(steps, 640, atol=1e-9)
    pts = np.loadtxt(target, delimiter=",", skiprows=1)
    s = arc_length(pts)
    full = np.column_stack([np.interp(np.linspace(0, s[-1], 11), s, pts[:, k])
                            for k in range(3)])
    pred = forward_points(cmd["rolls_rad"], np.asarray(cmd["counts"]) *
                          doc["calibration"]["theta_per_pinch_rad"], cmd["feeds_mm"])
    # the plan frame is the target turned by the global roll: compare after undoing it
    g = doc["global_roll_rad"]
    rz = np.array([[math.cos(g), -math.sin(g), 0], [math.sin(g), math.cos(g), 0], [0, 0, 1]])
    rms = float(np.sqrt(np.mean(np.sum((pred[1:] @ rz.T - full[1:]) ** 2, axis=1))))
    assert doc["errors"]["rms_mm"] == pytest.approx(rms, abs=1e-6)

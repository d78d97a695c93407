"""``plan-tip bench`` and its library functions, on small cases."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import robot
from tipplan_cli import benchsuite
from tipplan_cli.main import main


def test_round_trip_and_open_loop_parts(tmp_path, capsys):
    out = tmp_path / "bench"
    assert main(["bench", "--parts", "round-trip", "open-loop", "--shapes", "C", "S", "Helix",
                 "--seeds", "1", "--wires", "60", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "Table I" in text and "0.04-0.52" in text  # the paper's C row is printed beside
    doc = json.loads((out / "bench.json").read_text(encoding="utf-8"))
    rows = {r["shape"]: r for r in doc["round_trip"]}
    assert set(rows) == {"C", "S", "Helix"}
    for r in rows.values():
        assert r["same_counts"] and r["rms_mm"] < 1e-9
    fit = doc["open_loop"]["fit"]
    assert fit["residual_rms_mm"] > 0
    for name in ("predicted_vs_realized_centerlines.png", "segment_wise_errors.png"):
        assert (out / name).stat().st_size > 10_000


def test_anatomy_rows_place_the_plan_in_the_vessel():
    profile = robot.load_profile()
    tasks = benchsuite.anatomy_tasks(profile.calibration(), profile.hardware_limits(),
                                     phantom_paths=("ica_mca",))
    (row,) = benchsuite.anatomy_targets(tasks)
    assert row["status"] == "ok" and row["rms_mm"] < 0.3
    # the ICA-to-MCA tip follows a lumen of radius >= 1.5 mm: it must clear the wall
    assert not row["penetrates"] and row["min_clearance_mm"] > 0.3


def test_bad_options_exit_2(capsys):
    assert main(["bench", "--shapes", "Zigzag"]) == 2
    assert "Zigzag" in capsys.readouterr().err


@pytest.mark.parametrize("flag", ["--jobs", "--seeds", "--wires"])
def test_counts_must_be_positive(flag, capsys):
    assert main(["bench", flag, "0"]) == 2


def test_closed_loop_bench_prints_both_tables_and_writes_json(tmp_path, capsys):
    out = tmp_path / "cl"
    assert main(["bench", "--closed-loop", "--shapes", "C", "--wires", "3", "--no-anatomy",
                 "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "model: fitted (Table I)" in text and "model: bias-backlash" in text
    assert "re-plan time: median" in text
    doc = json.loads((out / "closed_loop.json").read_text(encoding="utf-8"))
    assert doc["options"]["trim_theta_deg"] > 0  # the shipped profile's trim level
    for name, entry in doc["models"].items():
        (row,) = entry["targets"]
        assert row["label"] == "C" and row["n_wires"] == 3
        # paired wires: the loop shapes the C tip closer than open loop under either model
        assert row["closed_plane"]["mean_mm"] < row["open_plane"]["mean_mm"], name
        assert 0 <= row["converged_half"] <= 1 and 0 <= row["converged_half_oracle"] <= 1
    for path in doc["figures"].values():
        assert Path(path).parent == out and Path(path).stat().st_size > 10_000


@pytest.mark.parametrize("argv", [["--sim-trim-level", "-1"], ["--sim-trim-level", "nan"],
                                  ["--sim-trim-scatter", "1e300"],
                                  ["--sim-trim-scatter", "x"]])
def test_simulated_trim_options_out_of_range_exit_2(argv, capsys):
    with pytest.raises(SystemExit) as info:  # argparse refuses the value
        main(["bench", "--closed-loop", *argv])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert "--sim-trim" in err and ("outside 0 to 10" in err or "not a number" in err)


def test_closed_loop_bench_simulates_trims_of_their_own(tmp_path, capsys):
    out = tmp_path / "cl"
    assert main(["bench", "--closed-loop", "--shapes", "Angled", "--wires", "2",
                 "--no-anatomy", "--sim-trim-level", "0.5", "--sim-trim-scatter", "1",
                 "--out", str(out)]) == 0
    doc = json.loads((out / "closed_loop.json").read_text(encoding="utf-8"))
    assert doc["sim_trim"] == {"level_factor": 0.5, "scatter_share": 1.0}
    for entry in doc["models"].values():
        assert entry["model"]["trim_level_factor"] == 0.5
        assert entry["model"]["trim_scatter_share"] == 1.0

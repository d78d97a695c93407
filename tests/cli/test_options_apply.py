"""Options that do not apply in the mode chosen are refused, not silently ignored; values
that cannot be meant are refused or bounded, saying so (issue 22)."""

from __future__ import annotations

import pytest

from plancore import InvalidValueError
from tipplan_cli.commands._common import machine_cpus, worker_count
from tipplan_cli.main import main

TIP = "0,0,0\n0,0,2\n0,0.1,4\n0,0.3,6\n0,0.6,8\n0,1.0,10\n"


def _one_error_line(capsys) -> str:
    """The one error (or warning) line on stderr; argparse's usage lines aside."""
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if "error:" in ln or "warning:" in ln]
    assert "Traceback" not in err and len(lines) == 1, err
    return lines[0]


def _exit(args: list[str]) -> int:
    try:
        return main(args)
    except SystemExit as exc:  # argparse
        return exc.code


@pytest.mark.parametrize("option", [
    ["--tip-length", "1e6"], ["--window-end", "nan"], ["--window-end", "5"],
    ["--landmarks", "lm.json"], ["--label", "1"], ["--coords", "ras"],
    ["--centerlines", "cl.csv"], ["--backend", "voronoi"], ["--clearance-margin", "0.1"],
    ["--no-lumen"], ["--segments", "auto"], ["--path", "ica_pcom"], ["--units", "mm"],
])
def test_vessel_options_with_a_point_target_are_refused(tmp_path, capsys, option):
    tip = tmp_path / "tip.csv"
    tip.write_text(TIP)
    out = tmp_path / "out"
    assert main(["--target", str(tip), *option, "--out", str(out)]) == 2
    line = _one_error_line(capsys)
    assert f"{option[0]}{' auto' if option[1:] == ['auto'] else ''} is for --vessel paths" \
        in line
    assert not (out / "plan.json").exists()


def test_the_point_target_itself_still_plans(tmp_path, capsys):
    tip = tmp_path / "tip.csv"
    tip.write_text(TIP)
    assert main(["--target", str(tip), "--segment-length", "2", "--out",
                 str(tmp_path / "out"), "--no-report"]) == 0
    assert (tmp_path / "out" / "plan.json").exists()


def test_several_vessel_options_are_named_together(tmp_path, capsys):
    tip = tmp_path / "tip.csv"
    tip.write_text(TIP)
    assert main(["--target", str(tip), "--tip-length", "30", "--coords", "lps"]) == 2
    assert "--coords, --tip-length are for --vessel paths" in _one_error_line(capsys)


@pytest.mark.parametrize(("args", "says"), [
    (["bench", "--closed-loop", "--camera-sigma", "1e300"],
     "1e300 mm is outside the plausible range 0.0001 to 1 mm"),
    (["bench", "--closed-loop", "--camera-sigma", "inf"], "outside the plausible range"),
    (["bench", "--closed-loop", "--camera-sigma", "0"], "outside the plausible range"),
    (["send", "plan.json", "--closed-loop", "--camera-sigma", "50"],
     "50 mm is outside the plausible range"),
    (["firmware-sim", "--listen", "127.0.0.1:0", "--camera-sigma", "-1"],
     "outside the plausible range"),
    (["calibrate", "--chord", "18.7", "--chord-std", "1e300"],
     "chord_std_mm = 1e+300 is invalid; allowed: a finite number in [0, 20.0]"),
    (["calibrate", "--trials", "18.7", "1e300"], r"chords_mm[1] = 1e+300 is invalid"),
    (["calibrate", "--trials", "18.7", "18.8", "--chord-std", "0.2"],
     "--chord-std is for --chord"),
    (["calibrate", "--chord", "18.7", "--beta", "40"], "--beta is for --curve"),
    (["bench", "--wires", "1000000000"], "--wires 1000000000 is invalid; give 1 to 100,000"),
    (["bench", "--seeds", "1000"], "--seeds 1000 is invalid; give 1 to 100"),
])
def test_absurd_values_are_refused_with_their_range(capsys, args, says):
    assert _exit(args) == 2
    line = _one_error_line(capsys)
    assert says in line


def test_bench_meshes_and_out_are_checked_before_work(tmp_path, capsys):
    assert main(["bench", "--meshes", str(tmp_path / "missing"), "--out",
                 str(tmp_path / "b")]) == 2
    assert f"--meshes {tmp_path / 'missing'}: not a folder" in _one_error_line(capsys)
    (tmp_path / "empty").mkdir()
    assert main(["bench", "--meshes", str(tmp_path / "empty"), "--out",
                 str(tmp_path / "b")]) == 2
    assert "none of the benchmark's meshes" in _one_error_line(capsys)
    assert main(["bench", "--parts", "round-trip", "--meshes", str(tmp_path / "empty")]) == 2
    assert "--meshes is for the anatomy part" in _one_error_line(capsys)
    afile = tmp_path / "afile"
    afile.write_text("keep me")
    assert main(["bench", "--parts", "round-trip", "--out", str(afile)]) == 2
    assert f"--out {afile} is a file, not a folder" in _one_error_line(capsys)
    assert afile.read_text() == "keep me"
    assert not (tmp_path / "b").exists()


def test_process_counts_are_clamped_to_the_machine(capsys):
    cpus = machine_cpus()
    assert worker_count(1, "--jobs", "bench") == 1
    assert capsys.readouterr().err == ""
    assert worker_count(1_000_000, "--jobs", "bench") == cpus
    line = _one_error_line(capsys)
    assert line == (f"plan-tip bench: warning: --jobs 1000000 is more than the {cpus} "
                    f"CPU(s) of this machine; using {cpus}")
    with pytest.raises(InvalidValueError, match="--workers 0 is invalid"):
        worker_count(0, "--workers", "cohort")


def test_bench_jobs_1000000_runs_on_the_machine(tmp_path, capsys):
    out = tmp_path / "bench"
    assert main(["bench", "--parts", "round-trip", "--shapes", "C", "--jobs", "1000000",
                 "--out", str(out), "--json"]) == 0
    err = capsys.readouterr().err
    assert f"--jobs 1000000 is more than the {machine_cpus()} CPU(s)" in err
    assert (out / "bench.json").exists()


def test_servo_settings_outside_a_turn_are_refused(tmp_path, capsys):
    curve = tmp_path / "curve.csv"
    curve.write_text("beta_deg,chord_mm\n1e308,18.7\n40,18.8\n")
    assert main(["calibrate", "--curve", str(curve), "--beta", "40"]) == 2
    assert "beta_deg = 1e+308 is invalid; allowed: servo settings in [0, 360]" in \
        _one_error_line(capsys)


def test_a_broken_bench_mesh_is_a_row_that_says_why(tmp_path):
    import robot
    from tipplan_cli import benchsuite

    name = sorted(benchsuite.REAL_MESH_UNITS)[0]
    (tmp_path / name).write_bytes(b"solid x\nfacet normal 0 0 1\nouter loop\nvertex 1 2")
    prof = robot.load_profile()
    tasks = benchsuite.anatomy_tasks(prof.calibration(), prof.hardware_limits(),
                                     phantom_paths=(), meshes_dir=tmp_path)
    (row,) = benchsuite.anatomy_targets(tasks)
    assert row["status"] == "refused" and name in row["reason"]
    assert "no triangles" in row["reason"]

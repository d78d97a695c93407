"""plan-tip cohort end to end on a tiny cohort: the local cluster's table, resume after a
kill, the same table from scheduler and worker processes on 127.0.0.1, the report."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

pytest.importorskip("manifold3d")
pytest.importorskip("distributed")

PATHS = "ica_pcom,ica_mca"
ARGS = ["cohort", "--patients", "1", "--seed", "5", "--paths", PATHS, "--no-report"]
# columns that legitimately differ between runs of the same case
VOLATILE = ("time_", "host")


def _cli(*args: str, **kw) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "tipplan_cli.main", *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


def _run(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "tipplan_cli.main", *args],
                          capture_output=True, text=True, timeout=timeout)


def _stable(df: pd.DataFrame) -> pd.DataFrame:
    keep = [c for c in df.columns if not c.startswith(VOLATILE)]
    return df[keep].sort_values("case_id").reset_index(drop=True)


@pytest.fixture(scope="module")
def local_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("local")
    r = _run(*ARGS, "--out", str(out), "--workers", "1")
    assert r.returncode == 0, r.stderr
    return out


def test_local_table(local_run):
    df = pd.read_parquet(local_run / "results.parquet")
    assert sorted(df["case_id"]) == ["p0000:ica_mca", "p0000:ica_pcom"]
    assert (df["status"] == "ok").all(), df["error"].tolist()
    csv = pd.read_csv(local_run / "results.csv")
    np.testing.assert_allclose(csv["planned_rms_mm"], df["planned_rms_mm"], rtol=1e-12)
    for _, row in df.iterrows():
        # the best standard tip is the lowest RMS over every family's best
        fam = [row[c] for c in df.columns if c.startswith("std_") and c.endswith("_rms_mm")
               and c not in ("std_best_rms_mm", "std_safe_rms_mm")]
        assert row["std_best_rms_mm"] == pytest.approx(min(fam), abs=1e-12)
        assert row["rms_gain_mm"] == pytest.approx(row["std_best_rms_mm"]
                                                   - row["planned_rms_mm"], abs=1e-12)
        assert row["planned_penetrates"] == (row["planned_min_clearance_mm"] < 0)
    patients = pd.read_parquet(local_run / "patients.parquet")
    assert list(patients["patient_id"]) == ["p0000"]
    assert patients["mesh_open_ends"].iloc[0] == 13


def test_resume_after_kill_recomputes_no_finished_case(local_run, tmp_path):
    out = tmp_path / "killed"
    proc = _cli(*ARGS, "--out", str(out), "--workers", "1", start_new_session=True)
    journal = out / "cases.jsonl"
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and proc.poll() is None:
        if journal.exists() and journal.read_text().count("\n") >= 1:
            break
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)  # the CLI, its cluster and its workers
    proc.wait(30)
    before = [json.loads(line) for line in journal.read_text().splitlines() if line.strip()]
    assert 1 <= len(before) < 2, "the kill did not land halfway"
    r = _run(*ARGS, "--out", str(out), "--workers", "1")
    assert r.returncode == 0, r.stderr
    info = json.loads((out / "last_run.json").read_text())
    assert info["cases_before"] == len(before)
    assert info["cases_run"] == 2 - len(before)
    df = pd.read_parquet(out / "results.parquet")
    done = df.set_index("case_id").loc[before[0]["case_id"]]
    # the finished case's row is the one written before the kill (its timing too)
    assert done["time_total_s"] == before[0]["time_total_s"]
    ref = pd.read_parquet(local_run / "results.parquet")
    pd.testing.assert_frame_equal(_stable(df), _stable(ref), check_exact=False, rtol=1e-9)


def _wait_for(path: Path, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while not path.exists():
        if time.monotonic() > deadline:
            raise TimeoutError(f"{path} did not appear")
        time.sleep(0.1)


def test_scheduler_and_worker_processes_give_the_local_table(local_run, tmp_path):
    dask = Path(sys.executable).with_name("dask")
    sched_file = tmp_path / "scheduler.json"
    procs = []
    try:
        procs.append(subprocess.Popen(
            [str(dask), "scheduler", "--host", "127.0.0.1", "--port", "0",
             "--no-dashboard", "--scheduler-file", str(sched_file)],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True))
        _wait_for(sched_file, 60)
        address = json.loads(sched_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        procs.append(subprocess.Popen(
            [str(dask), "worker", address, "--nthreads", "1", "--nworkers", "1",
             "--no-dashboard", "--host", "127.0.0.1"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True))
        out = tmp_path / "distributed"
        r = _run(*ARGS, "--out", str(out), "--scheduler", address)
        assert r.returncode == 0, r.stderr
        info = json.loads((out / "last_run.json").read_text())
        assert info["scheduler"] == address and info["workers"] >= 1
    finally:
        for p in reversed(procs):
            os.killpg(p.pid, signal.SIGTERM)
            try:
                p.wait(20)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
    df = pd.read_parquet(out / "results.parquet")
    ref = pd.read_parquet(local_run / "results.parquet")
    pd.testing.assert_frame_equal(_stable(df), _stable(ref), check_exact=False, rtol=1e-9)


def test_report_numbers_from_the_table(local_run):
    import cohort

    files = cohort.write_report(local_run)
    text = files["report"].read_text()
    df = pd.read_parquet(local_run / "results.parquet")
    wins = 100 * (df["planned_rms_mm"] < df["std_best_rms_mm"]).mean()
    assert f"in {wins:.1f} % of them" in text
    for path_type in ("pcom", "mca"):
        assert f"| {path_type} | 1 |" in text
    for name in ("by_path_type", "by_siphon", "wins"):
        assert files[name].stat().st_size > 10_000


def _main(args: list[str], capsys) -> tuple[int, str]:
    from tipplan_cli.main import main

    code = main(args)
    return code, capsys.readouterr().err


def test_another_study_in_the_same_folder_is_refused(local_run, capsys):
    code, err = _main(["cohort", "--patients", "1", "--seed", "6", "--paths", PATHS,
                       "--out", str(local_run), "--no-report"], capsys)
    assert code == 2
    assert err.count("\n") == 1 and "holds another study (seed" in err


@pytest.mark.parametrize("args, message", [
    (["--patients", "0"], "--patients 0 is invalid"),
    (["--patients", "2", "--meshes", "."], "exclude each other"),
    (["--patients", "2", "--paths", "icapcom"], "is invalid"),
    (["--patients", "2", "--scheduler", "localhost:8786"], "tcp://HOST:PORT"),
    (["--meshes", "no/such/dir"], "not a folder"),
])
def test_bad_options_one_line(tmp_path, capsys, args, message):
    code, err = _main(["cohort", *args, "--out", str(tmp_path / "x")], capsys)
    assert code == 2
    assert err.count("\n") == 1 and message in err
    assert not (tmp_path / "x" / "results.parquet").exists()


def test_failed_case_recorded_with_its_error(tmp_path):
    import robot
    from anatomy.phantom import bundled_landmarks_path, bundled_mesh_path
    from cohort import MESHES, Case, StudySettings, run_case
    from plancore import Wire

    prof = robot.load_profile(None)
    settings = StudySettings(1, prof.calibration(), prof.hardware_limits(), Wire())
    case = Case("cow:ica_nowhere", MESHES, "cow", -1, "ica_nowhere",
                mesh=str(bundled_mesh_path()), landmarks=str(bundled_landmarks_path()))
    row = run_case(case, settings)
    assert row["status"] == "failed"
    assert "nowhere" in row["error"]


def test_mesh_folder_cases(tmp_path):
    from anatomy import load_vessel
    from anatomy.phantom import bundled_landmarks_path, bundled_mesh_path
    from cohort import mesh_cases
    from plancore import TipplanError

    (tmp_path / "cow.stl").symlink_to(bundled_mesh_path())
    (tmp_path / "cow.mrk.json").symlink_to(bundled_landmarks_path())
    (tmp_path / "bare.stl").symlink_to(bundled_mesh_path())  # no landmarks: port paths
    (tmp_path / "cow.vtp").symlink_to(bundled_mesh_path())  # same name: the .stl is used
    cases = mesh_cases(tmp_path, None)
    assert {c.patient_id for c in cases} == {"cow", "bare"}
    assert len({c.case_id for c in cases}) == len(cases)  # cow.vtp adds no duplicates
    assert "cow:ica_pcom" in {c.case_id for c in cases}
    assert all(c.path.startswith("ica_") for c in cases if c.patient_id == "cow")
    # without landmarks: from port 0 (the widest, the inlet) to every other port, widest
    # first
    ports = load_vessel(bundled_mesh_path()).ports
    bare = [c.path for c in cases if c.patient_id == "bare"]
    assert len(bare) == len(ports) - 1
    radii = [next(p.radius for p in ports if f"port{p.index}" == c.split("_")[1])
             for c in bare]
    assert radii == sorted(radii, reverse=True)
    assert all(c.landmarks is None for c in cases if c.patient_id == "bare")
    assert [c.path for c in mesh_cases(tmp_path, None, max_paths=2)
            if c.patient_id == "bare"] == bare[:2]
    assert [c.path for c in mesh_cases(tmp_path, ("ica_mca",))
            if c.patient_id == "cow"] == ["ica_mca"]
    (tmp_path / "empty").mkdir()
    with pytest.raises(TipplanError, match="no usable vessel mesh"):
        mesh_cases(tmp_path / "empty", None)


def test_rows_carry_the_planned_tips_executed_result(local_run):
    df = pd.read_parquet(local_run / "results.parquet")
    for _, row in df.iterrows():
        assert row["executed_samples"] == 200
        p, p5 = row["executed_contact_probability"], row["executed_min_clearance_p5_mm"]
        assert 0.0 <= p <= 1.0
        if p >= 0.06:  # more than 5 % of the wires touch: the 5th percentile is below 0
            assert p5 < 0
        if p <= 0.04:
            assert p5 >= 0
        # open loop under the Table I noise the wire ends far from the model's fit
        assert row["executed_rms_mean_mm"] > 5 * row["planned_rms_mm"]
        assert row["executed_rms_p95_mm"] >= row["executed_rms_mean_mm"]


def test_mesh_units_auto(tmp_path):
    import trimesh

    from cohort._study import mesh_units

    box = trimesh.creation.box((0.02, 0.01, 0.01))  # 2 cm in metres
    box.export(tmp_path / "m.stl")
    trimesh.creation.box((20.0, 10.0, 10.0)).export(tmp_path / "mm.stl")
    assert mesh_units(tmp_path / "m.stl", "auto") == "m"
    assert mesh_units(tmp_path / "mm.stl", "auto") == "mm"
    assert mesh_units(tmp_path / "m.stl", "cm") == "cm"

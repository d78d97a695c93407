"""plan-tip cohort refuses bad input before any work, in one line; a broken mesh fails its
row with one line naming the file; a scheduler that never answers is bounded.

None of these starts a Dask cluster: each is refused before, or runs one task function
directly.
"""

from __future__ import annotations

import socket
import threading

import pytest

pytest.importorskip("distributed")

from tipplan_cli.main import main  # noqa: E402


def _refused(args: list[str], capsys) -> str:
    """Run plan-tip; it must exit 2 with exactly one stderr line and no traceback."""
    try:
        code = main(args)
    except SystemExit as exc:  # argparse's refusals
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2, err
    assert "Traceback" not in err
    (line,) = [ln for ln in err.splitlines() if "error:" in ln]
    return line


@pytest.mark.parametrize("args, message", [
    (["--patients", "1", "--seed", "-1"], "-1 is negative; give an integer >= 0"),
    (["--patients", "1", "--scheduler", "tcp://127.0.0.1"], "'tcp://127.0.0.1' has no port"),
    (["--patients", "1", "--scheduler", "tcp://127.0.0.1:abc"],
     "port 'abc' is not a number in 1..65535"),
    (["--patients", "1", "--scheduler", "tcp://127.0.0.1:70000"],
     "port '70000' is not a number in 1..65535"),
    (["--patients", "1", "--paths", "foo_bar"],
     "unknown landmark 'foo' in --paths foo_bar; the virtual population has: a1, a1-r, aca,"),
    (["--patients", "1", "--paths", "ica_port13"], "ports: port0..port12"),
    (["--patients", "1000000000"], "--patients 1000000000 is invalid; give 1 to 100,000"),
    (["--patients", "1", "--units", "m"], "--units is for --meshes files"),
    (["--patients", "1", "--connect-timeout", "5"], "--connect-timeout is for --scheduler"),
    (["--patients", "1", "--scheduler", "tcp://127.0.0.1:8786", "--connect-timeout", "nan"],
     "--connect-timeout nan is invalid"),
    (["--patients", "1", "--scheduler", "tcp://[::1]"], "'tcp://[::1]' has no port"),
    (["--patients", "1", "--scheduler", "tls://127.0.0.1:1", "--connect-timeout", "1"],
     "tls://127.0.0.1:1: cannot connect"),
    (["--patients", "1", "--paths", "ica_pcom,ica_mca,ica_pcom"],
     "--paths names ica_pcom more than once"),
])
def test_refused_before_any_work(tmp_path, capsys, args, message):
    out = tmp_path / "study"
    line = _refused(["cohort", *args, "--out", str(out)], capsys)
    assert message in line
    assert not out.exists()  # nothing was started or written


def test_out_naming_an_existing_file(tmp_path, capsys):
    keep = tmp_path / "notes.txt"
    keep.write_text("mine")
    line = _refused(["cohort", "--patients", "1", "--out", str(keep)], capsys)
    assert f"--out {keep} is a file, not a folder" in line
    assert keep.read_text() == "mine"


def test_a_listener_that_never_speaks_is_bounded(tmp_path, capsys):
    # 127.0.0.1 only: a socket that accepts every connection and never sends a byte
    server = socket.create_server(("127.0.0.1", 0))
    held: list[socket.socket] = []
    stop = threading.Event()

    def accept() -> None:
        server.settimeout(0.1)
        while not stop.is_set():
            try:
                held.append(server.accept()[0])
            except TimeoutError:
                continue

    thread = threading.Thread(target=accept, daemon=True)
    thread.start()
    try:
        port = server.getsockname()[1]
        out = tmp_path / "study"
        line = _refused(["cohort", "--patients", "1", "--out", str(out), "--scheduler",
                         f"tcp://127.0.0.1:{port}", "--connect-timeout", "0.5"], capsys)
        assert f"tcp://127.0.0.1:{port}: no Dask handshake within 0.5 s" in line
        assert held, "the client never connected: the bound was not tested"
        assert not out.exists()
    finally:
        stop.set()
        thread.join(5)
        for conn in held:
            conn.close()
        server.close()


def test_a_broken_mesh_fails_its_row_in_one_line_naming_the_file(tmp_path):
    import robot
    from cohort import MESHES, Case, StudySettings, run_case
    from cohort._cases import build_mesh_patient
    from plancore import Wire

    mesh = tmp_path / "broken.stl"
    mesh.write_bytes(b"solid broken\nfacet normal 0 0 1\n  outer loop\n    vertex 1 2")
    marks = tmp_path / "broken.landmarks.json"
    marks.write_text('{"ica": [0, 0, 0], "mca": [1, 1, 1]}')
    case = Case("broken:ica_mca", MESHES, "broken", -1, "ica_mca", mesh=str(mesh),
                landmarks=str(marks))
    bundle = build_mesh_patient(case)  # a task: it must not raise
    prof = robot.load_profile(None)
    settings = StudySettings(1, prof.calibration(), prof.hardware_limits(), Wire())
    row = run_case(case, settings, bundle)
    assert row["status"] == "failed"
    for error in (bundle.error, row["error"]):
        assert "\n" not in error and "Traceback" not in error
        assert error == f"mesh file {mesh}: no triangles found (empty or truncated file?)"


def test_a_failed_population_patient_fails_its_cases():
    import robot
    from cohort import POPULATION, Case, StudySettings, run_case
    from cohort._cases import PatientBundle
    from plancore import Wire

    prof = robot.load_profile(None)
    settings = StudySettings(1, prof.calibration(), prof.hardware_limits(), Wire())
    bundle = PatientBundle({"patient_id": "p0003"}, b"", "", "", error="patient 3: no mesh")
    row = run_case(Case("p0003:ica_pcom", POPULATION, "p0003", 3, "ica_pcom"), settings,
                   bundle)
    assert (row["status"], row["error"]) == ("failed", "patient 3: no mesh")


def test_scheduler_addresses():
    from cohort import SchedulerError, check_scheduler_address

    for good in ("tcp://127.0.0.1:8786", "tls://sched.lab:8786", "tcp://[::1]:8786",
                 "inproc://10.0.0.1/123/1"):
        assert check_scheduler_address(good) == good
    for bad in ("127.0.0.1:8786", "tcp://:8786", "tcp://host:0", "tcp://host:", "http://h:1"):
        with pytest.raises(SchedulerError):
            check_scheduler_address(bad)


def test_a_journal_with_foreign_lines_is_read_around_them(tmp_path):
    from cohort import finished_case_ids, read_jsonl

    (tmp_path / "cases.jsonl").write_text(
        '[1, 2]\n"text"\n{"no": "id"}\n{"case_id": 7}\n'
        '{"case_id": "p0000:ica_pcom", "status": "ok"}\n{"case_id": "p0000:ica_mca", '
        '"status": "failed"}\n{"case_id": "torn', encoding="utf-8")
    assert finished_case_ids(tmp_path) == {"p0000:ica_pcom", "p0000:ica_mca"}
    assert finished_case_ids(tmp_path, retry_failed=True) == {"p0000:ica_pcom"}
    assert len(read_jsonl(tmp_path / "cases.jsonl")) == 4  # the JSON objects

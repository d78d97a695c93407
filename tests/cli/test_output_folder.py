"""The output folder never loses a user's file, and a complete run is told from a partial
one (tipplan_cli.outfolder, used by write_outputs, and export --out)."""

from __future__ import annotations

import hashlib
import json
import math
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from plancore.kinematics import forward_points
from tipplan_cli.main import main
from tipplan_cli.outfolder import MANIFEST, folder_status, read_manifest

REPO = Path(__file__).resolve().parents[2]


def _tip_csv(path: Path, n_points: int | None = None) -> Path:
    """A 5-segment point target (plans in well under a second)."""
    pts = forward_points(np.array([0.0, 0.5, 1.0, 0.0, 0.3]),
                         np.full(5, 2 * math.radians(7.263)), np.full(5, 2.0))
    if n_points is not None:  # a dense measured polyline along the same curve
        s = np.linspace(0, 1, n_points)
        t = np.linspace(0, 1, len(pts))
        pts = np.column_stack([np.interp(s, t, pts[:, k]) for k in range(3)])
    path.write_text("x,y,z\n" + "\n".join(",".join(f"{v:.9f}" for v in p) for p in pts) + "\n")
    return path


def _sha(p: Path) -> str:
    return hashlib.sha256(p.read_bytes()).hexdigest()


def test_a_run_never_overwrites_its_own_input(tmp_path, capsys):
    d = tmp_path / "D"
    d.mkdir()
    target = _tip_csv(d / "target.csv", n_points=10_000)
    before = _sha(target)
    assert main(["--target", str(target), "--out", str(d), "--no-report"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--target" in err[0] and "its own input" in err[0]
    assert _sha(target) == before and sorted(os.listdir(d)) == ["target.csv"]


def test_the_tools_own_target_file_is_read_back_in_the_default_folder(tmp_path, capsys,
                                                                      monkeypatch):
    monkeypatch.chdir(tmp_path)
    _tip_csv(tmp_path / "tip.csv")
    assert main(["--target", "tip.csv", "--no-report"]) == 0
    own = tmp_path / "plan-tip-out" / "target.csv"
    assert own.read_text().startswith("x_mm,y_mm,z_mm")
    # re-planning from the tool's own file (x_mm header) into the same folder works: the
    # file is the tool's, listed in the manifest, so replacing it loses nothing
    assert main(["--target", "plan-tip-out/target.csv", "--no-report"]) == 0
    assert folder_status(tmp_path / "plan-tip-out") == "complete"
    capsys.readouterr()


def test_stale_removal_only_touches_what_the_tool_wrote(tmp_path, capsys):
    d = tmp_path / "D"
    d.mkdir()
    (d / "centerlines.csv").write_text("my own centerlines\n")  # a user's file
    tip = _tip_csv(tmp_path / "tip.csv")
    assert main(["--target", str(tip), "--out", str(d), "--no-report"]) == 0
    assert (d / "centerlines.csv").read_text() == "my own centerlines\n"
    manifest = read_manifest(d)
    assert manifest["complete"] is True and "centerlines.csv" not in manifest["files"]
    assert set(manifest["files"]) == {"plan.json", "sequence.csv", "target.csv"}
    for name, digest in manifest["files"].items():
        assert _sha(d / name) == digest
    capsys.readouterr()


def test_a_user_file_at_an_output_name_is_refused_before_work(tmp_path, capsys):
    d = tmp_path / "D"
    d.mkdir()
    (d / "plan.json").write_text("{}")  # not written by plan-tip
    tip = _tip_csv(tmp_path / "tip.csv")
    assert main(["--target", str(tip), "--out", str(d), "--no-report"]) == 2
    err = capsys.readouterr().err
    assert "was not written by plan-tip" in err
    assert (d / "plan.json").read_text() == "{}" and sorted(os.listdir(d)) == ["plan.json"]


def test_an_edited_output_is_the_users_and_is_kept(tmp_path, capsys):
    d = tmp_path / "D"
    tip = _tip_csv(tmp_path / "tip.csv")
    assert main(["--target", str(tip), "--out", str(d), "--no-report"]) == 0
    (d / "sequence.csv").write_text("edited by hand\n")
    # a what-if run writes no sequence: the edited file is not removed as stale
    assert main(["--target", str(tip), "--out", str(d), "--no-report", "--max-pinches",
                 "9"]) in (0, 2)
    assert (d / "sequence.csv").read_text() == "edited by hand\n"
    capsys.readouterr()


@pytest.mark.parametrize("kind", ["file", "root", "under-a-file"])
def test_bad_out_is_a_clean_error_before_work(tmp_path, capsys, kind):
    f = tmp_path / "afile"
    f.write_text("x")
    out = {"file": f, "root": Path("/"), "under-a-file": f / "sub"}[kind]
    tip = _tip_csv(tmp_path / "tip.csv")
    assert main(["--target", str(tip), "--out", str(out), "--no-report"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--out" in err[0] and "Traceback" not in err[0]
    assert f.read_text() == "x"


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0,
                    reason="root may write into a read-only folder")
def test_a_read_only_out_is_a_clean_error(tmp_path, capsys):
    d = tmp_path / "ro"
    d.mkdir()
    d.chmod(0o500)
    try:
        assert main(["--target", str(_tip_csv(tmp_path / "t.csv")), "--out", str(d)]) == 2
        assert "not writable" in capsys.readouterr().err
    finally:
        d.chmod(0o700)


def _plan_file(tmp_path, capsys) -> Path:
    d = tmp_path / "P"
    assert main(["--target", str(_tip_csv(tmp_path / "tip.csv")), "--out", str(d),
                 "--no-report"]) == 0
    capsys.readouterr()
    return d / "plan.json"


def test_export_never_replaces_the_plan_or_writes_into_a_folder(tmp_path, capsys):
    plan = _plan_file(tmp_path, capsys)
    before = _sha(plan)
    for out in (plan, plan.parent, Path("/")):
        assert main(["export", str(plan), "--format", "csv", "--out", str(out)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "--out" in err[0]
    assert _sha(plan) == before
    (tmp_path / "afile").write_text("x")
    assert main(["export", str(plan), "--format", "csv", "--out",
                 str(tmp_path / "afile" / "x.csv")]) == 2  # its folder would be a file
    assert "is a file" in capsys.readouterr().err
    assert main(["export", str(plan), "--format", "csv", "--out",
                 str(tmp_path / "new" / "x.csv")]) == 0  # a missing folder is created
    capsys.readouterr()


def test_export_cleans_the_temp_files_of_a_killed_export(tmp_path, capsys):
    plan = _plan_file(tmp_path, capsys)
    out = tmp_path / "e" / "plan.lra.csv"
    out.parent.mkdir()
    stale = out.parent / ".plan.lra.csv.k3j2h1g0.tmp"
    stale.write_bytes(b"\0" * 1000)
    other = out.parent / "keep.tmp"
    other.write_text("not ours")
    assert main(["export", str(plan), "--format", "lra", "--out", str(out)]) == 0
    assert out.exists() and not stale.exists() and other.exists()
    capsys.readouterr()


_KILLER = """
import os, signal, sys
import plancore.fileio as fio
import tipplan_cli.pipeline as pipe
real = fio.write_atomic
count = [0]
def dying(path, data):
    count[0] += 1
    if count[0] == int(sys.argv[1]):
        import tempfile
        fd, tmp = tempfile.mkstemp(prefix=f".{os.path.basename(path)}.", suffix=".tmp",
                                   dir=os.path.dirname(path))
        os.write(fd, b"half"); os.close(fd)
        os.kill(os.getpid(), signal.SIGKILL)  # kill -9 in the middle of a write
    return real(path, data)
fio.write_atomic = dying
pipe.write_atomic = dying
import tipplan_cli.outfolder as of
of.write_atomic = dying
from tipplan_cli.main import main
sys.exit(main(sys.argv[2:]))
"""


def test_kill_9_leaves_a_folder_marked_partial_and_the_next_run_cleans_up(tmp_path):
    d = tmp_path / "D"
    tip = _tip_csv(tmp_path / "tip.csv")
    args = ["--target", str(tip), "--out", str(d), "--no-report"]
    assert main(args) == 0
    assert folder_status(d) == "complete"
    # writes: manifest, (manifest, plan.json), (manifest, sequence), (manifest: die here)
    proc = subprocess.run([sys.executable, "-c", _KILLER, "6", *args, "--format", "lra"],
                          cwd=REPO, capture_output=True, timeout=120)
    assert proc.returncode == -signal.SIGKILL
    assert folder_status(d) == "partial"  # a reader can tell
    assert json.loads((d / MANIFEST).read_text())["complete"] is False
    temps = [p for p in d.iterdir() if p.name.endswith(".tmp")]
    assert temps, "the kill left a temporary file"
    assert (d / "sequence.lra.csv").exists()  # the killed run's half of a new set
    assert main(args) == 0
    assert folder_status(d) == "complete"
    assert not [p for p in d.iterdir() if p.name.endswith(".tmp")]
    # the killed run had started sequence.lra.csv; this run writes sequence.csv only
    assert not (d / "sequence.lra.csv").exists()

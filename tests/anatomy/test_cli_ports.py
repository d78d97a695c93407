"""``plan-tip ports``: listing, path checks, and one-line errors with exit status 2."""

from __future__ import annotations

import json

import pytest

from tipplan_cli.main import main


def _err_lines(capsys):
    # progress bars draw with carriage returns; the error is the line naming the command
    err = capsys.readouterr().err
    return [ln.split("\r")[-1] for ln in err.splitlines() if "error:" in ln]


def test_lists_the_phantom_ports(capsys):
    assert main(["ports", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert len(out["ports"]) == 13
    assert {"ica", "pcom", "mca", "aca", "pca", "basilar", "ica-r", "pcom-r"} <= set(
        out["landmarks"]["points_mm"])


def test_path_check_writes_centerlines(tmp_path, capsys):
    assert main(["ports", "--path", "ica_pcom", "--centerlines-out", str(tmp_path),
                 "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["window"]["length_mm"] == pytest.approx(20.0)
    assert (tmp_path / "centerlines.csv").read_text().startswith("line_id,x,y,z,radius\n")


def test_metres_mesh(shared_data, capsys):
    meshes, _ = shared_data
    mesh = str(meshes / "carotid_bifurcation_metres.stl")
    assert main(["ports", "--vessel", mesh]) == 2
    (line,) = _err_lines(capsys)
    assert "--units m" in line
    assert main(["ports", "--vessel", mesh, "--units", "m"]) == 0


def test_broken_file(tmp_path, capsys):
    bad = tmp_path / "broken.stl"
    bad.write_bytes(b"solid broken\nfacet normal 0 0 1\n  outer loop\n    vertex 1 2")
    assert main(["ports", "--vessel", str(bad)]) == 2
    (line,) = _err_lines(capsys)
    assert "broken.stl" in line


def test_unknown_landmark(capsys):
    assert main(["ports", "--path", "ica_nowhere"]) == 2
    (line,) = _err_lines(capsys)
    assert "unknown landmark 'nowhere'" in line


def test_no_path(tmp_path, capsys, make_tube):
    import trimesh

    big = make_tube(1.5, 30.0, n_around=32, n_along=60)
    small = make_tube(1.0, 10.0, n_around=24, n_along=20, offset=(20.0, 0.0, 0.0))
    mesh = tmp_path / "two.stl"
    trimesh.util.concatenate([big, small]).export(str(mesh))
    (tmp_path / "two.landmarks.json").write_text('{"a": [0, 0, 2], "b": [20, 0, 5]}')
    assert main(["ports", "--vessel", str(mesh), "--coords", "ras", "--path", "a_b"]) == 2
    (line,) = _err_lines(capsys)
    assert "no path a_b" in line

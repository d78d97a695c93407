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


# -- issue 22: ports flags what planning refuses, in planning's words ------------------

def _phantom_points() -> dict:
    from anatomy.phantom import bundled_landmarks_path

    doc = json.loads(bundled_landmarks_path().read_text())
    (node,) = doc["markups"]
    assert node["coordinateSystem"] == "RAS" and node.get("coordinateUnits", "mm") == "mm"
    return doc, {cp["label"]: cp["position"] for cp in node["controlPoints"]}


def _hostile(tmp_path, kind: str):
    doc, pts = _phantom_points()
    if kind == "x and y swapped":
        path = tmp_path / "swapped.landmarks.json"
        path.write_text(json.dumps({k: [v[1], v[0], v[2]] for k, v in pts.items()}))
    elif kind == "markups without a coordinate system":
        del doc["markups"][0]["coordinateSystem"]  # RAS values read as LPS: mirrored
        path = tmp_path / "nosystem.mrk.json"
        path.write_text(json.dumps(doc))
    elif kind == "a point far outside":
        path = tmp_path / "far.landmarks.json"
        path.write_text(json.dumps({"ica": pts["ica"], "pcom": [100.0, 100.0, 100.0]}))
    return path


@pytest.mark.parametrize("kind", ["x and y swapped", "markups without a coordinate system",
                                  "a point far outside"])
def test_ports_flags_the_landmarks_planning_refuses(tmp_path, capsys, kind):
    marks = _hostile(tmp_path, kind)
    assert main(["--path", "ica_pcom", "--landmarks", str(marks), "--out",
                 str(tmp_path / "out"), "--no-report"]) == 2
    (plan_line,) = _err_lines(capsys)
    assert "outside the vessel" in plan_line
    assert not (tmp_path / "out" / "plan.json").exists()
    assert main(["ports", "--landmarks", str(marks)]) == 2
    captured = capsys.readouterr()
    assert "Traceback" not in captured.err
    (ports_line,) = [ln for ln in captured.err.splitlines() if "error:" in ln]
    # the same check, the same words: planning's reason for its first refused end
    reason = plan_line.split(": ", 3)[-1]  # "plan-tip plan: error: no path ica_pcom: ..."
    assert reason in captured.out and reason in ports_line
    assert "would be refused by planning" in ports_line
    if kind == "markups without a coordinate system":
        assert "states no coordinateSystem, so LPS was assumed" in reason


def test_ports_flags_names_a_path_cannot_use(tmp_path, capsys):
    from anatomy import PathNameError, parse_path_name

    _, pts = _phantom_points()
    marks = tmp_path / "names.landmarks.json"
    marks.write_text(json.dumps({"ica": pts["ica"], "pcom": pts["pcom"],
                                 "ica left": pts["ica"], "pcom_1": pts["pcom"]}))
    assert main(["ports", "--landmarks", str(marks), "--json"]) == 2
    captured = capsys.readouterr()
    problems = json.loads(captured.out)["landmark_problems"]
    assert set(problems) == {"ica left", "pcom_1"}
    assert "2 landmark(s)" in captured.err and "a --path cannot name it" in captured.err
    for name in problems:  # planning refuses any path naming them
        with pytest.raises(PathNameError, match="is invalid: write FROM_TO"):
            parse_path_name(f"{name}_pcom")


def test_landmarks_in_metres_are_refused_alike(tmp_path, capsys):
    doc, _ = _phantom_points()
    for cp in doc["markups"][0]["controlPoints"]:
        cp["position"] = [x / 1000.0 for x in cp["position"]]  # metres, stated as mm
    marks = tmp_path / "metres.mrk.json"
    marks.write_text(json.dumps(doc))
    lines = []
    for args in (["ports"], ["--path", "ica_pcom", "--out", str(tmp_path / "o")]):
        assert main([*args, "--landmarks", str(marks)]) == 2
        (line,) = _err_lines(capsys)
        lines.append(line.split("error: ", 1)[1])
    assert lines[0] == lines[1] and "span only 0.0584 mm" in lines[0]
    assert "are they in metres?" in lines[0]


def test_the_phantom_landmarks_pass(capsys):
    assert main(["ports", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["landmark_problems"] == {}


@pytest.mark.parametrize("option", [["--tip-length", "1e6"], ["--window-end", "nan"],
                                    ["--centerlines-out", "somewhere"]])
def test_path_options_without_a_path(capsys, option):
    assert main(["ports", *option]) == 2
    (line,) = _err_lines(capsys)
    assert f"{option[0]}: only with --path" in line

"""Landmarks (Slicer markups with LPS/RAS, plain JSON, beside the mesh) and named paths."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh
from hypothesis import given
from hypothesis import strategies as st

from anatomy import (
    LandmarkError,
    NoPathError,
    PathNameError,
    target_from_vessel,
)
from anatomy.paths import landmarks_beside, load_landmarks, parse_path_name

NAME = st.text(alphabet="abcdefghijklmnopqrstuvwxyz0123456789-", min_size=1, max_size=12)


@given(NAME, NAME)
def test_path_names_round_trip(a, b):
    if a == b:
        with pytest.raises(PathNameError):
            parse_path_name(f"{a}_{b}")
    else:
        assert parse_path_name(f"{a}_{b}") == (a, b)


@pytest.mark.parametrize("bad", ["ica", "ica_pcom_mca", "_pcom", "ica_", "ica pcom", "ic a_b"])
def test_bad_path_names(bad):
    with pytest.raises(PathNameError, match="FROM_TO"):
        parse_path_name(bad)


def _mrk(points: dict, system: str) -> dict:
    return {"markups": [{"type": "Fiducial", "coordinateSystem": system,
                         "controlPoints": [{"label": k, "position": list(v)}
                                           for k, v in points.items()]}]}


def test_markups_lps_are_converted_to_the_mesh_axes(tmp_path):
    f = tmp_path / "x.mrk.json"
    f.write_text(json.dumps(_mrk({"ica": [1.0, 2.0, 3.0]}, "LPS")))
    ras = load_landmarks(f, mesh_system="RAS")
    np.testing.assert_array_equal(ras.points["ica"], [-1.0, -2.0, 3.0])
    lps = load_landmarks(f, mesh_system="LPS")
    np.testing.assert_array_equal(lps.points["ica"], [1.0, 2.0, 3.0])


def test_plain_json_is_in_mesh_axes_and_units(tmp_path):
    f = tmp_path / "x.landmarks.json"
    f.write_text(json.dumps({"ICA": [0.001, 0.002, 0.003]}))
    lm = load_landmarks(f, mesh_system="LPS", units="m")
    np.testing.assert_allclose(lm.points["ica"], [1.0, 2.0, 3.0])


def test_landmarks_found_beside_the_mesh(tmp_path):
    mesh = tmp_path / "cow.stl"
    mesh.write_bytes(b"")
    assert landmarks_beside(mesh) is None
    (tmp_path / "cow.landmarks.json").write_text("{}")
    assert landmarks_beside(mesh) == tmp_path / "cow.landmarks.json"
    (tmp_path / "cow.mrk.json").write_text("{}")
    assert landmarks_beside(mesh) == tmp_path / "cow.mrk.json"


@pytest.mark.parametrize("text", ["{", "[1, 2]", '{"a": [1, 2]}', '{"a": "x"}'])
def test_broken_landmark_files(tmp_path, text):
    f = tmp_path / "l.json"
    f.write_text(text)
    with pytest.raises(LandmarkError) as err:
        load_landmarks(f)
    assert "\n" not in str(err.value)


def test_unknown_landmark_lists_the_known_ones():
    with pytest.raises(LandmarkError, match="unknown landmark 'pcomm'") as err:
        target_from_vessel(path="ica_pcomm", progress=False)
    assert "pcom" in str(err.value) and "port0" in str(err.value)
    assert "\n" not in str(err.value)


def test_phantom_landmarks_in_lps_give_the_same_path(tmp_path, phantom_target):
    from anatomy.phantom import bundled_landmarks_path, bundled_mesh_path

    doc = json.loads(bundled_landmarks_path().read_text())
    node = doc["markups"][0]
    node["coordinateSystem"] = "LPS"
    for cp in node["controlPoints"]:
        x, y, z = cp["position"]
        cp["position"] = [-x, -y, z]
    f = tmp_path / "lps.mrk.json"
    f.write_text(json.dumps(doc))
    t = target_from_vessel(bundled_mesh_path(), "ica_pcom", landmarks=f, progress=False)
    np.testing.assert_allclose(t.patient_points, phantom_target.patient_points, atol=1e-9)


def test_ports_work_without_a_landmarks_file(tmp_path, make_tube):
    mesh = tmp_path / "tube.stl"
    make_tube(1.5, 30.0, n_around=32, n_along=60).export(str(mesh))
    t = target_from_vessel(mesh, "port0_port1", tip_length_mm=10.0, progress=False)
    # no bifurcation: the window ends at the path's end and spans 10 mm
    assert t.window.s_end == pytest.approx(t.path.path.length)
    assert t.window.length == pytest.approx(10.0)
    with pytest.raises(LandmarkError, match="port0: centre"):
        target_from_vessel(mesh, "a_b", progress=False)


def test_no_path_to_a_landmark_on_a_dropped_piece(tmp_path, make_tube):
    big = make_tube(1.5, 30.0, n_around=32, n_along=60)
    small = make_tube(1.0, 10.0, n_around=24, n_along=20, offset=(20.0, 0.0, 0.0))
    mesh = tmp_path / "two.stl"
    trimesh.util.concatenate([big, small]).export(str(mesh))
    (tmp_path / "two.landmarks.json").write_text(json.dumps(
        {"a": [0.0, 0.0, 2.0], "b": [20.0, 0.0, 5.0]}))
    with pytest.raises(NoPathError, match="no path a_b: 'b'") as err:
        target_from_vessel(mesh, "a_b", progress=False)
    assert "disconnected pieces" in str(err.value)
    assert "\n" not in str(err.value)


def test_no_path_between_separate_pieces(make_tube):
    from anatomy.centerlines import extract_centerlines
    from anatomy.mesh import surface_from_arrays
    from anatomy.paths import Landmarks, resolve_named_path

    big = make_tube(1.5, 30.0, n_around=32, n_along=60)
    small = make_tube(1.0, 10.0, n_around=24, n_along=20, offset=(20.0, 0.0, 0.0))
    both = trimesh.util.concatenate([big, small])
    vessel = surface_from_arrays(both.vertices, both.faces, keep="all")
    net = extract_centerlines(vessel)
    lm = Landmarks({"a": np.array([0.0, 0.0, 10.0]), "b": np.array([20.0, 0.0, 5.0])})
    with pytest.raises(NoPathError, match="separate pieces"):
        resolve_named_path(net, "a_b", lm, vessel.ports)

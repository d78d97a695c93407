"""Mesh reading, checks, units, axes and ports, on synthetic tubes with closed-form answers."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from anatomy import MeshFileError, UnitsError
from anatomy.mesh import convert_points, find_ports, load_vessel, surface_from_arrays


@pytest.mark.parametrize("suffix", [".stl", ".obj", ".ply"])
def test_formats_and_ports_of_a_tube(tmp_path, suffix, make_tube):
    r, length = 1.5, 20.0
    path = tmp_path / f"tube{suffix}"
    make_tube(r, length).export(str(path))
    v = load_vessel(path)
    assert len(v.ports) == 2
    ends = sorted(v.ports, key=lambda p: p.centre[2])
    # the loop's vertices lie on the circle: mean distance = r, centre on the axis
    # (STL and PLY store float32: tolerances of a few 1e-7 relative)
    np.testing.assert_allclose(ends[0].centre, [0, 0, 0], atol=1e-5)
    np.testing.assert_allclose(ends[1].centre, [0, 0, length], atol=1e-5)
    for p in ends:
        assert p.radius == pytest.approx(r, rel=1e-6)
    # outward normals point away from the tube
    np.testing.assert_allclose(ends[0].normal, [0, 0, -1], atol=1e-6)
    np.testing.assert_allclose(ends[1].normal, [0, 0, 1], atol=1e-6)


def test_inverted_normals_are_flipped(make_tube):
    m = make_tube()
    v = surface_from_arrays(m.vertices, m.faces[:, ::-1])
    assert v.report.normals_flipped
    vc, fc, _ = v.capped()
    vol = trimesh.Trimesh(vc, fc, process=False).volume
    # capped open tube = cylinder of the polygon's area
    n = 48
    area = 0.5 * n * 1.5**2 * np.sin(2 * np.pi / n)
    assert vol == pytest.approx(area * 20.0, rel=1e-9)


def test_largest_component_kept_and_reported(make_tube):
    big = make_tube(1.5, 20.0)
    small = make_tube(0.5, 5.0, n_around=16, n_along=10, offset=(10.0, 0.0, 0.0))
    both = trimesh.util.concatenate([big, small])
    v = surface_from_arrays(both.vertices, both.faces)
    assert v.report.components == 2
    assert v.report.dropped_faces == len(small.faces)
    assert len(v.faces) == len(big.faces)
    assert any("disconnected" in n for n in v.report.notes)
    kept_all = surface_from_arrays(both.vertices, both.faces, keep="all")
    assert len(kept_all.ports) == 4


def test_degenerate_and_duplicate_faces_removed(make_tube):
    m = make_tube()
    f = np.vstack([m.faces, m.faces[:5], [[0, 0, 1], [2, 3, 3]]])
    v = surface_from_arrays(m.vertices, f)
    assert v.report.duplicate_faces == 5
    assert v.report.degenerate_faces == 2
    assert len(v.faces) == len(m.faces)


def test_non_manifold_edges_counted(make_tube):
    m = make_tube()
    # a fin: a third face on an existing interior edge
    a, b = m.faces[100][:2]
    verts = np.vstack([m.vertices, [[5.0, 5.0, 5.0]]])
    f = np.vstack([m.faces, [[a, b, len(m.vertices)]]])
    v = surface_from_arrays(verts, f)
    assert v.report.non_manifold_edges == 1


def test_metres_mesh_is_caught_and_units_m_accepted(tmp_path, make_tube):
    path = tmp_path / "small.stl"
    tube = make_tube(0.0015, 0.02)
    tube.export(str(path))
    with pytest.raises(UnitsError, match="--units m"):
        load_vessel(path)
    v = load_vessel(path, units="m")
    assert np.ptp(v.vertices, axis=0).max() == pytest.approx(20.0, rel=1e-6)
    assert v.ports[0].radius == pytest.approx(1.5, rel=1e-6)


def test_shared_metres_mesh_is_caught(shared_data):
    meshes, _ = shared_data
    with pytest.raises(UnitsError, match="--units m"):
        load_vessel(meshes / "carotid_bifurcation_metres.stl")


@pytest.mark.parametrize("content", [b"", b"solid x\nfacet normal 0 0 1\nouter loop\n",
                                     b"\x00" * 40, b"not a mesh at all"])
def test_broken_files_give_mesh_errors(tmp_path, content):
    path = tmp_path / "broken.stl"
    path.write_bytes(content)
    with pytest.raises(MeshFileError) as err:
        load_vessel(path)
    assert "\n" not in str(err.value)


def test_missing_and_unknown_format(tmp_path):
    with pytest.raises(MeshFileError, match="does not exist"):
        load_vessel(tmp_path / "nope.stl")
    p = tmp_path / "mesh.xyz"
    p.write_text("1 2 3\n")
    with pytest.raises(MeshFileError, match="unknown format"):
        load_vessel(p)


def test_space_header_and_coords_option(tmp_path, make_tube):
    m = make_tube()
    path = tmp_path / "slicer.stl"
    data = m.export(file_type="stl")
    path.write_bytes(b"3D Slicer output. SPACE=RAS".ljust(80, b" ") + data[80:])
    assert load_vessel(path).coordinate_system == "RAS"
    assert load_vessel(path, coords="lps").coordinate_system == "LPS"
    plain = tmp_path / "plain.stl"
    m.export(str(plain))
    assert load_vessel(plain).coordinate_system == "LPS"  # what 3D Slicer assumes


def test_lps_ras_conversion_is_an_involution():
    p = np.array([[1.0, -2.0, 3.0]])
    q = convert_points(p, "RAS", "LPS")
    np.testing.assert_array_equal(q, [[-1.0, 2.0, 3.0]])
    np.testing.assert_array_equal(convert_points(q, "lps", "ras"), p)


def test_find_ports_on_capped_mesh_is_empty():
    closed = trimesh.creation.cylinder(radius=1.0, height=5.0, sections=24)
    assert find_ports(np.asarray(closed.vertices), np.asarray(closed.faces)) == []

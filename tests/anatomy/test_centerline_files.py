"""Centerline files (CSV, VTP) and the network built from overlapping lines."""

from __future__ import annotations

import numpy as np
import pytest

from anatomy import CenterlineError
from anatomy.centerlines import (
    network_from_polylines,
    read_centerlines,
    read_lines_vtp,
    vtk_available,
    write_centerlines_csv,
    write_centerlines_vtp,
)


def _y_lines():
    """Two lines from a common inlet: shared along x in [0, 10], then apart at 45 deg."""
    s = np.linspace(0.0, 10.0, 101)
    trunk = np.stack([s, 0 * s, 0 * s], axis=1)
    t = np.linspace(0.0, 8.0, 81)[1:]
    up = np.stack([10 + t / np.sqrt(2), t / np.sqrt(2), 0 * t], axis=1)
    down = np.stack([10 + t / np.sqrt(2), -t / np.sqrt(2), 0 * t], axis=1)
    a = np.vstack([trunk, up])
    b = np.vstack([trunk, down])
    return [(a, np.full(len(a), 1.0)), (b, np.full(len(b), 1.0))]


def test_overlapping_lines_make_a_bifurcation():
    net = network_from_polylines(_y_lines())
    assert len(net.branches) == 3
    (j,) = net.junction_ids()
    # the lines part at (10, 0, 0): the junction lies within the sharing tolerance of it
    # (a quarter radius of separation is reached 0.25 / sin(45 deg) ... past the split)
    assert np.linalg.norm(net.nodes[j].position - [10.0, 0.0, 0.0]) <= 0.1 + 1e-9
    lengths = sorted(b.length for b in net.branches)
    assert sum(lengths) == pytest.approx(10.0 + 8.0 + 8.0, abs=0.2)


def test_a_line_that_leaves_and_rejoins_closes_a_ring():
    s = np.linspace(0, 20, 201)
    straight = np.stack([s, 0 * s, 0 * s], axis=1)
    bump = straight.copy()
    mid = (s > 5) & (s < 15)
    bump[mid, 1] = 4.0 * np.sin(np.pi * (s[mid] - 5) / 10)
    net = network_from_polylines([(straight, np.ones(201)), (bump, np.ones(201))])
    assert net.n_rings() == 1


def test_csv_round_trip(tmp_path, phantom_network):
    p = write_centerlines_csv(tmp_path / "centerlines.csv", phantom_network)
    header = p.read_text().splitlines()[0]
    assert header == "line_id,x,y,z,radius"
    back = read_centerlines(p)
    assert sum(b.length for b in back.branches) == pytest.approx(
        sum(b.length for b in phantom_network.branches), rel=1e-3)
    assert back.n_rings() == phantom_network.n_rings()


def test_csv_errors(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("a,b\n1,2\n")
    with pytest.raises(CenterlineError, match="x,y,z,radius"):
        read_centerlines(bad)
    bad.write_text("x,y,z,radius\n1,2,3,oops\n")
    with pytest.raises(CenterlineError, match="numbers"):
        read_centerlines(bad)


@pytest.mark.skipif(not vtk_available(), reason="the optional vtk package is not installed")
def test_vtp_round_trip(tmp_path, phantom_network):
    p = write_centerlines_vtp(tmp_path / "c.vtp", phantom_network)
    lines = read_lines_vtp(p)
    assert len(lines) == len(phantom_network.branches)
    for (pts, rad), b in zip(lines, phantom_network.branches, strict=True):
        np.testing.assert_allclose(pts, b.points, atol=1e-9)
        np.testing.assert_allclose(rad, b.radii, atol=1e-9)


@pytest.mark.skipif(not vtk_available(), reason="the optional vtk package is not installed")
def test_vmtk_reference_vtp_reads_as_a_tree(shared_data):
    _, ref = shared_data
    net = read_centerlines(ref / "cerebral_ica_tree_centerlines.vtp")
    ends = [n for n in net.nodes if net.degree(n.id) == 1]
    assert len(ends) == 9  # the inlet and eight outlets
    assert net.n_rings() == 0


@pytest.mark.skipif(not vtk_available(), reason="the optional vtk package is not installed")
def test_broken_vtp_files(tmp_path):
    from anatomy import MeshFileError
    from anatomy.mesh import load_vessel

    bad = tmp_path / "broken.vtp"
    bad.write_text("<VTKFile type='PolyData'><PolyData><Piece")
    with pytest.raises(CenterlineError, match="no polylines"):
        read_centerlines(bad)
    with pytest.raises(MeshFileError, match="broken.vtp"):
        load_vessel(bad)


def test_vtp_mesh_matches_its_stl_copy(shared_data):
    if not vtk_available():
        pytest.skip("the optional vtk package is not installed")
    from anatomy.mesh import load_vessel

    meshes, _ = shared_data
    a = load_vessel(meshes / "aneurisk_c0015_artery.vtp")
    b = load_vessel(meshes / "aneurisk_c0015_artery.stl")
    assert len(a.ports) == len(b.ports) == 3
    for p, q in zip(a.ports, b.ports, strict=True):
        np.testing.assert_allclose(p.centre, q.centre, atol=0.02)

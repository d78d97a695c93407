"""Fit check: clearance of placed points to the wall of a tube of known radius."""

from __future__ import annotations

import numpy as np
import pytest

from anatomy import fit_check
from anatomy.centerlines import extract_centerlines
from anatomy.mesh import surface_from_arrays
from anatomy.target import clearances


@pytest.fixture(scope="module")
def tube():
    import trimesh

    r, n = 2.0, 96
    theta = 2 * np.pi * np.arange(n) / n
    z = np.linspace(0.0, 30.0, 181)
    verts = np.array([[r * np.cos(t), r * np.sin(t), zz] for zz in z for t in theta])
    faces = []
    for i in range(len(z) - 1):
        for j in range(n):
            a, b = i * n + j, i * n + (j + 1) % n
            faces += [[a, b, b + n], [a, b + n, a + n]]
    m = trimesh.Trimesh(verts, np.array(faces), process=False)
    v = surface_from_arrays(m.vertices, m.faces)
    return v, extract_centerlines(v), r * np.cos(np.pi / n)


def test_clearance_inside_and_outside(tube):
    vessel, net, r_in = tube
    wire = 0.4
    x = np.array([0.0, 0.5, 1.0, 1.5, 2.5, 3.0])
    pts = np.stack([x, 0 * x, np.full_like(x, 15.0)], axis=1)
    fc = clearances(pts, wire, net, vessel)
    # the wall is at r_in (facet) to r (vertex) from the axis; the point (x, 0) faces a
    # vertex: distance r - x inside, x - r outside (negative clearance), minus wire radius
    expected = np.where(x < 2.0, 2.0 - x, -(x - 2.0)) - wire / 2
    np.testing.assert_allclose(fc.clearance_mesh_mm, expected, atol=2.0 - r_in + 1e-6)
    assert fc.penetrates
    assert fc.worst_point == 5
    np.testing.assert_allclose(fc.clearance_centerline_mm[:4], r_in - x[:4] - wire / 2,
                               atol=0.02)
    inside = clearances(pts[:3], wire, net, vessel)
    assert not inside.penetrates
    assert inside.min_clearance_mm == pytest.approx(1.0 - wire / 2, abs=0.01)


def test_fit_check_of_the_target_itself(phantom_target):
    fc = fit_check(phantom_target, phantom_target.base_frame_points, 0.36)
    assert not fc.penetrates
    # on the centerline the clearance is the local radius less the wire radius
    assert fc.min_clearance_mm == pytest.approx(
        float(phantom_target.path.path.radii.min()) - 0.18, abs=0.5)
    d = fc.to_dict()
    assert d["penetrates_wall"] is False and d["method"] == "mesh"
    shifted = fit_check(phantom_target, phantom_target.base_frame_points + [0, 0, 0], 0.36)
    assert shifted.min_clearance_mm == pytest.approx(fc.min_clearance_mm)
    off = fit_check(phantom_target, phantom_target.base_frame_points + [4.0, 0, 0], 0.36)
    assert off.penetrates

"""Centerlines of synthetic tubes with closed-form medial axes and radii."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from anatomy import CenterlineError
from anatomy.centerlines import extract_centerlines
from anatomy.mesh import surface_from_arrays


def test_straight_tube_axis_and_radius(make_tube):
    r, n = 1.5, 48
    m = make_tube(r, 20.0, n_around=n, n_along=80)
    net = extract_centerlines(surface_from_arrays(m.vertices, m.faces))
    assert len(net.branches) == 1
    b = net.branches[0]
    # the medial axis of a cylinder is its axis
    assert np.abs(b.points[:, :2]).max() < 0.02
    # inscribed radius of the polygonal tube: the facets' distance r cos(pi / n)
    mid = (b.points[:, 2] > 3.0) & (b.points[:, 2] < 17.0)
    assert b.radii[mid] == pytest.approx(r * np.cos(np.pi / n), rel=0.01)
    # starts about one radius inside each open end (VMTK's poles)
    assert b.points[:, 2].min() == pytest.approx(r, abs=0.4 * r)


def test_torus_section_follows_the_arc():
    R, r = 10.0, 1.0
    # a 180 degree bend of a tube: the medial axis is the core circle of radius R
    n_u, n_v = 240, 40
    u = np.linspace(0.0, np.pi, n_u + 1)
    v = 2 * np.pi * np.arange(n_v) / n_v
    verts = np.array([[(R + r * np.cos(b)) * np.cos(a), (R + r * np.cos(b)) * np.sin(a),
                       r * np.sin(b)] for a in u for b in v])
    faces = []
    for i in range(n_u):
        for j in range(n_v):
            p, q = i * n_v + j, i * n_v + (j + 1) % n_v
            faces += [[p, p + n_v, q + n_v], [p, q + n_v, q]]
    vessel = surface_from_arrays(verts, np.array(faces))
    net = extract_centerlines(vessel)
    pts = np.vstack([b.points for b in net.branches])
    rho = np.hypot(pts[:, 0], pts[:, 1])
    inner = np.arctan2(pts[:, 1], pts[:, 0])
    keep = (inner > 0.3) & (inner < np.pi - 0.3)
    assert np.abs(rho[keep] - R).max() < 0.05
    assert np.abs(pts[keep, 2]).max() < 0.05


def test_closed_mesh_without_seeds_is_an_error():
    closed = trimesh.creation.cylinder(radius=1.0, height=10.0, sections=32)
    vessel = surface_from_arrays(closed.vertices, closed.faces)
    with pytest.raises(CenterlineError, match="at least two ends"):
        extract_centerlines(vessel)


def test_capped_mesh_with_landmark_seeds(make_tube):
    m = make_tube(1.0, 20.0, n_around=32, n_along=60)
    vc, fc, _ = surface_from_arrays(m.vertices, m.faces).capped()
    vessel = surface_from_arrays(vc, fc)  # a closed (capped) tube: no ports
    assert vessel.ports == []
    net = extract_centerlines(vessel, seeds=[np.array([0, 0, 3.0]), np.array([0, 0, 17.0])])
    pts = np.vstack([b.points for b in net.branches])
    assert np.abs(pts[:, :2]).max() < 0.05
    assert pts[:, 2].min() == pytest.approx(3.0, abs=0.5)
    assert pts[:, 2].max() == pytest.approx(17.0, abs=0.5)

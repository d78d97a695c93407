"""The computed centerline of the bundled phantom against its exact (parametric) one.

Exclusions, as the issue allows: one radius from each port, and two radii (the largest
radius meeting there) around each junction, where the swept surface's medial axis
leaves the input curves.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from anatomy.centerlines import point_to_polyline
from anatomy.phantom import cow_layout, exact_centerlines


def _excluded(points, layout, ports):
    m = np.zeros(len(points), dtype=bool)
    for j in layout.junctions:
        m |= np.linalg.norm(points - j.position, axis=1) < 2.0 * j.radius
    for p in ports:
        m |= np.linalg.norm(points - p.centre, axis=1) < p.radius
    return m


@pytest.fixture(scope="module")
def truth():
    layout = cow_layout()
    ex = exact_centerlines(layout, spacing_mm=0.01)
    pts = np.vstack([p for p, _ in ex.values()])
    rad = np.concatenate([r for _, r in ex.values()])
    return layout, ex, pts, rad


def test_positions_and_radii_match_the_exact_centerline(phantom_network, phantom_vessel, truth):
    layout, _ex, pts, rad = truth
    q = np.vstack([b.points for b in phantom_network.branches])
    qr = np.concatenate([b.radii for b in phantom_network.branches])
    keep = ~_excluded(q, layout, phantom_vessel.ports)
    assert keep.sum() > 1000
    d, i = cKDTree(pts).query(q[keep])  # exact curve sampled every 0.01 mm
    assert d.mean() <= 0.1
    assert d.max() <= 0.3
    rel = np.abs(qr[keep] - rad[i]) / rad[i]
    assert rel.max() <= 0.05


def test_every_vessel_is_covered(phantom_network, phantom_vessel, truth):
    layout, ex, _pts, _rad = truth
    ours = [b.points for b in phantom_network.branches]
    for name, (p, _r) in ex.items():
        keep = ~_excluded(p, layout, phantom_vessel.ports)
        if keep.sum() == 0:  # the ACoA lies entirely inside the two junction zones
            continue
        d = np.min([point_to_polyline(p[keep][::10], b) for b in ours], axis=0)
        assert d.max() <= 0.3, name


def test_the_circle_is_one_ring(phantom_network):
    # the lumen is a ring (ICA-PComm-P1-P1-PComm-ICA-A1-ACoA-A1) with trees on it
    assert phantom_network.n_rings() == 1
    ends = [n for n in phantom_network.nodes if phantom_network.degree(n.id) == 1]
    assert len(ends) == 13
    assert sorted(n.port for n in ends) == list(range(13))

"""The tip window and the base frame on the phantom's ica_pcom path."""

from __future__ import annotations

import numpy as np
import pytest

from anatomy import TargetWindowError, target_from_vessel
from anatomy.centerlines import point_to_polyline
from anatomy.phantom import cow_layout
from anatomy.target import DEFAULT_INTO_BRANCH_MM, shaft_direction


def test_default_window_is_5_mm_past_the_pcom_origin(phantom_target):
    t = phantom_target
    bif = [s for s, _n, deg in t.path.path.junctions if deg >= 3]
    # the origin is where the PComm's centerline has left the ICA's by half its radius:
    # past the junction node, by less than the ICA's radius
    r_node = float(np.interp(bif[-1], t.path.path.s, t.path.path.radii))
    assert bif[-1] < t.window.bifurcation_s < bif[-1] + r_node
    assert t.window.s_end == pytest.approx(t.window.bifurcation_s + DEFAULT_INTO_BRANCH_MM)
    assert t.window.length == pytest.approx(20.0)
    # the last bifurcation is the PComm origin on the ICA (the exact one, within 2 radii)
    layout = cow_layout()
    pcom_origin = next(j for j in layout.junctions if j.name == "pcom-origin")
    s, pts = t.path.path.s, t.path.path.points
    at = np.array([np.interp(t.window.bifurcation_s, s, pts[:, k]) for k in range(3)])
    assert np.linalg.norm(at - pcom_origin.position) < 2 * pcom_origin.radius
    # the window's distal end lies on the PComm's exact centerline
    pcom = layout.vessel("pcom").curve
    dense = pcom.point(np.linspace(0, pcom.length, 500))
    assert point_to_polyline(t.patient_points[-1:], dense)[0] < 0.1


def test_base_frame_conventions(phantom_target):
    t = phantom_target
    T = t.transform
    R = T[:3, :3]
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
    np.testing.assert_allclose(t.base_frame_points[0], 0.0, atol=1e-12)
    back = t.base_frame_points @ R.T + T[:3, 3]
    np.testing.assert_allclose(back, t.patient_points, atol=1e-9)
    np.testing.assert_allclose(R[:, 2], t.shaft_direction, atol=1e-12)
    np.testing.assert_allclose(t.base_from_patient @ T, np.eye(4), atol=1e-12)
    # the tip's sideways displacement is along -y (positive bend at roll 0)
    tip = t.base_frame_points[-1]
    assert tip[0] == pytest.approx(0.0, abs=1e-9)
    assert tip[1] < 0


def test_shaft_is_the_vessel_tangent_proximal_to_the_window(phantom_target):
    # the rule: the chord of the path over the 3 mm proximal to the window; compare with
    # the same chord of the exact ICA curve
    layout = cow_layout()
    ica = layout.vessel("ica").curve
    s0 = ica.nearest_s(phantom_target.patient_points[0])
    chord = ica.point(s0) - ica.point(s0 - 3.0)
    exact = chord / np.linalg.norm(chord)
    angle = np.degrees(np.arccos(np.clip(exact @ phantom_target.shaft_direction, -1, 1)))
    assert angle < 1.0


def test_shaft_direction_of_a_straight_path():
    s = np.linspace(0, 10, 11)
    pts = np.stack([s, 2 * s, 0 * s], axis=1)
    d = shaft_direction(pts, s * np.sqrt(5), 5.0)
    np.testing.assert_allclose(d, np.array([1, 2, 0]) / np.sqrt(5), atol=1e-12)


def test_overrides_and_errors():
    t = target_from_vessel(path="ica_pcom", window_end_mm=40.0, tip_length_mm=12.0,
                           progress=False)
    assert (t.window.s_start, t.window.s_end) == pytest.approx((28.0, 40.0))
    seg = np.linalg.norm(np.diff(t.patient_points, axis=0), axis=1).sum()
    assert seg == pytest.approx(12.0, rel=2e-3)  # chords of the 0.5 mm resampling
    with pytest.raises(TargetWindowError, match="does not fit"):
        target_from_vessel(path="ica_pcom", window_end_mm=10.0, progress=False)
    with pytest.raises(TargetWindowError, match="off the path"):
        target_from_vessel(path="ica_pcom", window_end_mm=500.0, progress=False)


def test_plan_dict_is_json_ready(phantom_target):
    import json

    d = phantom_target.to_dict()
    text = json.dumps(d, allow_nan=False)
    assert '"frame": "base"' in text
    assert len(d["points_mm"]) == len(phantom_target.base_frame_points)
    assert d["window"]["length_mm"] == pytest.approx(20.0)

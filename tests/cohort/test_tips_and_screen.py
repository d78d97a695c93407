"""The study's tips (hand shapes, robot families with placement, their variability), the
screening fit, and the case lists (sides, real meshes without landmarks)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from anatomy.centerlines import NetworkPath
from cohort import mirrored, population_cases
from cohort._screen import WindowFit
from cohort._shapes import (
    HAND_SCATTER,
    bend_chain,
    j_tip,
    one_bend_tip,
    robot_tip,
    scatter_pieces,
    straight_tip,
    two_bend_tip,
)
from plancore import Calibration, Wire, predict_shape
from plancore.execution import ExecutionNoise
from plancore.metrics import arc_length
from plancore.shapes import paper_shape
from plancore.standard_tips import planar_bend_curve

CAL = Calibration(math.radians(7.0))


def _exact_arcs(pieces, step=0.5):
    """The arc length of every sample bend_chain makes (each piece in equal steps)."""
    s, out = 0.0, [0.0]
    for length, _k, _p in pieces:
        if length <= 0:
            continue
        n = max(int(math.ceil(length / step - 1e-9)), 1)
        out += [s + length * i / n for i in range(1, n + 1)]
        s += length
    return np.array(out)


@pytest.mark.parametrize("tip", [j_tip(1.7, 20.0), one_bend_tip(70.0, 4.0, 20.0),
                                 two_bend_tip(45.0, 3.0, -60.0, 4.0, 20.0),
                                 two_bend_tip(100.0, 2.5, 30.0, 1.0, 20.0)])
def test_planar_hand_shapes_match_the_closed_form_curve(tip):
    s = _exact_arcs(tip.pieces)
    # plancore's planar curve: (length, curvature) after the straight shaft; a negative
    # angle (plane pi) is a negative curvature
    pieces = [(p[0], p[1] * (-1.0 if abs(p[2] - math.pi) < 1e-12 else 1.0))
              for p in tip.pieces[1:]]
    ref = planar_bend_curve(20.0, pieces, s)
    np.testing.assert_allclose(tip.points, ref, atol=1e-9)


def test_second_bend_plane_leaves_the_plane_of_the_first():
    flat = bend_chain([(10.0, 0.0, 0.0), (math.pi / 2, 1.0, 0.0), (3.0, 0.0, 0.0),
                       (math.pi / 2, 1.0, 0.0)])
    out = bend_chain([(10.0, 0.0, 0.0), (math.pi / 2, 1.0, 0.0), (3.0, 0.0, 0.0),
                      (math.pi / 2, 1.0, math.pi / 2)])
    assert np.abs(flat[:, 0]).max() < 1e-12  # planar: x = 0 throughout
    # the second quarter turn about the first's tangent: its end leaves the plane by R
    assert abs(out[-1, 0]) == pytest.approx(1.0, abs=1e-9)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), a1=st.floats(20, 120), a2=st.floats(-120, 120),
       b=st.floats(0.5, 6), d=st.floats(0.5, 6))
def test_hand_scatter_keeps_the_length_and_is_seeded(seed, a1, a2, b, d):
    tip = two_bend_tip(a1, b, a2, d, 20.0)
    one = scatter_pieces(tip.pieces, np.random.default_rng(seed))
    two = scatter_pieces(tip.pieces, np.random.default_rng(seed))
    assert one == two
    assert sum(p[0] for p in one) == pytest.approx(20.0, abs=1e-9) or one[0][0] == 0.0
    pts = tip.realise(CAL, ExecutionNoise(), np.random.default_rng(seed))
    assert arc_length(pts)[-1] == pytest.approx(20.0, abs=0.05)


def test_hand_scatter_spread_is_the_stated_one():
    tip = one_bend_tip(60.0, 4.0, 20.0)
    rng = np.random.default_rng(3)
    draws = [scatter_pieces(tip.pieces, rng) for _ in range(4000)]
    angles = np.degrees([p[1][0] * p[1][1] for p in draws])
    distal = np.array([p[2][0] for p in draws])
    assert angles.mean() == pytest.approx(60.0, abs=4 * 10 / math.sqrt(4000))
    assert angles.std() == pytest.approx(HAND_SCATTER["angle_deg"], rel=0.05)
    assert distal.std() == pytest.approx(HAND_SCATTER["position_mm"], rel=0.05)


def test_robot_tip_is_the_paper_shape_over_the_distal_segments():
    wire = Wire()
    tip = robot_tip("Angled", 2, 6, wire, CAL)
    # distal 6 segments: the paper's Angled of n = 6 (3 bent), the proximal 4 straight
    assert tip.commands.counts == paper_shape("Angled", n=6, pinches=2).counts + (0,) * 4
    full = predict_shape(tip.commands, CAL)
    np.testing.assert_allclose(tip.points, full)
    # the straight proximal part: the first 4 segments (8 mm) on the shaft
    np.testing.assert_allclose(tip.points[:5, :2], 0.0, atol=1e-12)
    np.testing.assert_allclose(tip.points[:5, 2], np.arange(5) * 2.0, atol=1e-12)
    # without noise the executed wire is the predicted one
    ex = tip.realise(CAL, ExecutionNoise(), np.random.default_rng(0))
    np.testing.assert_allclose(ex, full, atol=1e-12)


def test_straight_tip_has_no_variability():
    tip = straight_tip(20.0)
    pts = tip.realise(CAL, ExecutionNoise(0.1, 0.1, 0.1, 0.1), np.random.default_rng(0))
    np.testing.assert_array_equal(pts, tip.points)
    assert tip.shaped_by == "none"


def _target(points: np.ndarray, s_start: float, z: np.ndarray) -> SimpleNamespace:
    """An anatomy target's stand-in: the path, the window's start, its base frame (shaft
    ``z``, the path's tangent there)."""
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))]
    path = NetworkPath(points, np.ones(len(s)), s, [(0, 0.0, float(s[-1]))], [], 0.0)
    x = np.cross([0.0, 1.0, 0.0], z) if abs(z[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2] = x, np.cross(z, x), z
    T[:3, 3] = [np.interp(s_start, s, points[:, i]) for i in range(3)]
    return SimpleNamespace(path=SimpleNamespace(path=path),
                           window=SimpleNamespace(s_start=s_start), transform=T)


def test_screening_fit_of_an_arc_on_a_circular_path_is_zero_at_every_depth():
    R = 12.0
    t = np.linspace(0.0, 4.0, 4001)  # 48 mm of a circle of radius 12 in the y-z plane
    circle = np.stack([np.zeros_like(t), R * (1 - np.cos(t)), R * np.sin(t)], axis=1)
    tangent = np.array([0.0, math.sin(10.0 / R), math.cos(10.0 / R)])
    fit = WindowFit(_target(circle, 10.0, tangent), 20.0)
    assert fit.depths.tolist() == [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    arc = bend_chain([(20.0, 1.0 / R, 0.0)], step_mm=0.1)
    f = fit(arc)
    assert f.rms_mm < 5e-3
    # a straight tip: its RMS is the circle's deviation from its tangent line over
    # 1..20 mm at the best torque, the same at every depth (constant curvature); by brute
    # force; the frames at depth > 0 are parallel-transported along the sampled path
    # (navigation.insertion_frame), whose tangent is that of a 0.012 mm sample: 0.02 mm
    a = np.arange(1, 21) * 1.0
    chord = np.stack([np.zeros_like(a), R * (1 - np.cos(a / R)), R * np.sin(a / R)], axis=1)
    straight = np.stack([np.zeros_like(a), np.zeros_like(a), a], axis=1)
    brute = math.sqrt(np.mean(np.sum((chord - straight) ** 2, axis=1)))
    assert fit(straight_tip(20.0).points).rms_mm == pytest.approx(brute, abs=0.02)


def test_screening_torque_is_the_roll_that_aligns_the_tip():
    line = np.stack([np.zeros(61), np.zeros(61), np.linspace(0.0, 60.0, 61)], axis=1)
    bent = np.vstack([line[:21], line[20] + np.stack(
        [np.zeros(30), -np.linspace(0.5, 15.0, 30), np.zeros(30)], axis=1)])
    fit = WindowFit(_target(bent, 5.0, np.array([0.0, 0.0, 1.0])), 20.0)
    tip = one_bend_tip(90.0, 4.0, 20.0)  # bends towards -y at roll 0
    f = fit(tip.points)
    # the path turns by 90 deg 15 mm past the window start towards the frame's y axis:
    # the tip fits best rotated so that its -y points where the path goes
    d = fit.local[int(np.argmin(np.abs(fit.depths - f.depth_mm)))][-1]
    c, s = math.cos(f.torque_rad), math.sin(f.torque_rad)
    turned = np.array([[c, -s], [s, c]]) @ np.array([0.0, -1.0])
    assert turned @ (d[:2] / np.linalg.norm(d[:2])) > 0.95


def test_sides_alternate_and_mirror():
    assert mirrored("ica_pcom") == "ica-r_pcom-r"
    assert mirrored("basilar_pca") == "basilar_pca-r"
    assert mirrored("ica-r_a1-r") == "ica-r_a1-r"
    cases = population_cases(3, ("ica_pcom", "ica_a1"), "alternate")
    assert [c.case_id for c in cases] == [
        "p0000:ica_pcom", "p0000:ica_a1", "p0001:ica-r_pcom-r", "p0001:ica-r_a1-r",
        "p0002:ica_pcom", "p0002:ica_a1"]
    assert [c.side for c in cases] == ["left", "left", "right", "right", "left", "left"]
    assert cases[3].path_type == "a1"
    both = population_cases(1, ("ica_mca",), "both")
    assert [c.path for c in both] == ["ica_mca", "ica-r_mca-r"]
    assert [c.path for c in population_cases(2, ("ica-r_mca-r",), "alternate")] == [
        "ica-r_mca-r", "ica-r_mca-r"]

"""The standard-tip catalogue and its placement: closed-form geometry, best torque."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from plancore import Calibration, HardwareLimits, Wire, paper_shape, predict_shape
from plancore.metrics import shape_errors
from plancore.standard_tips import (
    FAMILIES,
    best_torque,
    place_catalogue,
    place_tip,
    planar_bend_curve,
    rotate_about_shaft,
    standard_catalogue,
)

CAL = Calibration.from_degrees(7.263)
LIM = HardwareLimits(max_pinches=4)
WIRE = Wire()


def test_j_tip_end_point_is_the_half_circle_closed_form():
    L, R = 20.0, 2.0
    p = planar_bend_curve(L, [(math.pi * R, 1.0 / R)], np.array([0.0, L - math.pi * R, L]))
    np.testing.assert_allclose(p[0], [0, 0, 0], atol=1e-12)
    np.testing.assert_allclose(p[1], [0, 0, L - math.pi * R], atol=1e-12)
    # a half circle of radius R towards -y: the tip is 2R to the side, pointing back
    np.testing.assert_allclose(p[2], [0, -2 * R, L - math.pi * R], atol=1e-12)


def test_angle_bend_end_point_closed_form():
    L, rho, d = 20.0, 1.0, 5.0
    a = L - rho * math.pi / 2 - d
    p = planar_bend_curve(L, [(rho * math.pi / 2, 1 / rho), (d, 0.0)], np.array([L]))
    # shaft a, a quarter circle (rho to the side, rho up), then d straight along -y
    np.testing.assert_allclose(p[0], [0, -(rho + d), a + rho], atol=1e-12)


def test_catalogue_every_family_full_length_joints_a_segment_apart():
    cat = standard_catalogue(WIRE, CAL, LIM)
    assert {t.family for t in cat} == set(FAMILIES)
    for t in cat:
        assert t.points.shape == (WIRE.n_segments + 1, 3)
        np.testing.assert_allclose(t.points[0], 0.0, atol=1e-12)
        # joints one segment length apart along the curve; chords can only be shorter
        chords = np.linalg.norm(np.diff(t.points, axis=0), axis=1)
        assert np.all(chords <= WIRE.segment_length_mm + 1e-9), t.name
        # tightest: 2 mm of a 1 mm radius bend, chord 2 sin(1) = 1.68 mm
        assert np.all(chords > 0.8 * WIRE.segment_length_mm), t.name
        dense = np.linalg.norm(np.diff(t.dense, axis=0), axis=1).sum()
        assert abs(dense - WIRE.shaped_length_mm) < 0.05, t.name
    c2 = next(t for t in cat if t.name == "C 2 pinches")
    np.testing.assert_allclose(c2.points, predict_shape(paper_shape("C", pinches=2), CAL))


@given(angle=st.floats(-math.pi + 1e-3, math.pi - 1e-3))
def test_best_torque_recovers_a_rotation(angle):
    tip = next(t for t in standard_catalogue(WIRE, CAL, LIM) if t.name == "Hook 2 pinches")
    placed = place_tip(tip, rotate_about_shaft(tip.points, angle))
    assert abs(math.remainder(placed.torque_rad - angle, 2 * math.pi)) < 1e-9
    assert placed.rms_mm < 1e-9


def test_best_torque_is_the_brute_force_minimum():
    rng = np.random.default_rng(4)
    tip = next(t for t in standard_catalogue(WIRE, CAL, LIM) if t.name == "S 3 pinches")
    target = tip.points + rng.normal(scale=1.5, size=tip.points.shape)
    target[0] = 0.0
    g = best_torque(tip.points, target)
    grid = np.linspace(-math.pi, math.pi, 7201)
    brute = min(shape_errors(rotate_about_shaft(tip.points, a), target).rms for a in grid)
    best = shape_errors(rotate_about_shaft(tip.points, g), target).rms
    assert best <= brute + 1e-12
    assert best > brute - 1e-3  # the grid (0.05 deg) is close to the optimum


def test_place_catalogue_sorted_and_finds_the_matching_tip():
    cat = standard_catalogue(WIRE, CAL, LIM)
    truth = next(t for t in cat if t.name == "90deg L 3 mm")
    placed = place_catalogue(cat, rotate_about_shaft(truth.points, 1.0))
    rms = [p.rms_mm for p in placed]
    assert rms == sorted(rms)
    assert placed[0].tip.name == "90deg L 3 mm"
    assert placed[0].rms_mm < 1e-9

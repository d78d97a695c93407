"""Calibration: the paper's chord equation, its uncertainty, and the monotone servo curve."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from plancore import Calibration, InvalidValueError, paper_shape, predict_shape
from plancore.calibration import (
    calibrate_from_chord,
    calibrate_from_trials,
    fit_servo_curve,
    polygon_chord,
    solve_chord,
)


def test_paper_inputs_give_7_263_deg():
    assert abs(math.degrees(solve_chord(18.7, 10, 2.0)) - 7.263) < 1e-3


def test_chord_spread_maps_to_6_64_and_7_84_deg():
    r = calibrate_from_chord(18.7, 10, 2.0, chord_std_mm=0.21)
    assert abs(r.theta_deg - 7.263) < 1e-3
    assert abs(math.degrees(r.theta_low_rad) - 6.64) < 5e-3  # from C + sigma
    assert abs(math.degrees(r.theta_high_rad) - 7.84) < 5e-3  # from C - sigma


def test_model_c_shape_at_calibrated_theta_has_the_measured_chord():
    theta = solve_chord(18.7, 10, 2.0)
    pts = predict_shape(paper_shape("C", n=10), Calibration(theta))
    assert abs(np.linalg.norm(pts[-1] - pts[0]) - 18.7) < 1e-9


def test_papers_quoted_6_89_deg_is_the_root_for_18_83_mm():
    # the paper quotes 6.89 deg for 18.7 mm; its own equation gives that for 18.83 mm
    chord_at_689 = 2.0 * math.sin(10 * math.radians(6.89) / 2) / math.sin(math.radians(6.89) / 2)
    assert abs(chord_at_689 - 18.83) < 0.005
    assert abs(math.degrees(solve_chord(18.83, 10, 2.0)) - 6.89) < 0.01


@given(st.integers(2, 40), st.floats(0.2, 5.0), st.floats(0.01, 0.99))
def test_root_reproduces_the_chord_and_lies_in_the_domain(n, l, frac):
    chord = frac * n * l
    theta = solve_chord(chord, n, l)
    assert 0 < theta < 2 * math.pi / n
    direct = l * math.sin(n * theta / 2) / math.sin(theta / 2)
    assert abs(direct - chord) < 1e-9 * n * l


@pytest.mark.parametrize(
    ("chord", "n", "l", "field"),
    [
        (20.0, 10, 2.0, "chord_mm"),  # C_bar = n l
        (21.0, 10, 2.0, "chord_mm"),
        (0.0, 10, 2.0, "chord_mm"),
        (-1.0, 10, 2.0, "chord_mm"),
        (float("nan"), 10, 2.0, "chord_mm"),
        (1.5, 1, 2.0, "segments"),
        (18.0, 10, -2.0, "segment_length_mm"),
        (18.0, 10, float("nan"), "segment_length_mm"),
    ],
)
def test_outside_the_validity_domain_is_rejected_naming_the_field(chord, n, l, field):
    with pytest.raises(InvalidValueError, match=field):
        solve_chord(chord, n, l)


def test_trials_solve_at_the_mean_with_student_t_interval():
    chords = [18.5, 18.7, 18.9]  # mean 18.7, sample sd 0.2
    r = calibrate_from_trials(chords, 10, 2.0)
    assert abs(r.theta_deg - 7.263) < 1e-3
    t_975_df2 = 4.302653  # Student t quantile from tables
    half = t_975_df2 * 0.2 / math.sqrt(3)
    assert r.chord_ci_mm == pytest.approx((18.7 - half, 18.7 + half), abs=1e-5)
    # the interval ends are the roots at the CI ends (closed form checked both ways)
    assert float(polygon_chord(r.theta_low_rad, 10, 2.0)) == pytest.approx(18.7 + half, abs=1e-6)
    assert float(polygon_chord(r.theta_high_rad, 10, 2.0)) == pytest.approx(18.7 - half, abs=1e-6)
    cal = r.to_calibration()
    assert cal.method == "chord-trials" and cal.theta_std_rad > 0


def _pava(y: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Pool-adjacent-violators: the exact weighted isotonic regression (test reference)."""
    blocks = [[float(v), float(wt), 1] for v, wt in zip(y, w, strict=True)]
    i = 0
    while i < len(blocks) - 1:
        if blocks[i][0] > blocks[i + 1][0] + 1e-15:
            v1, w1, c1 = blocks[i]
            v2, w2, c2 = blocks.pop(i + 1)
            blocks[i] = [(v1 * w1 + v2 * w2) / (w1 + w2), w1 + w2, c1 + c2]
            i = max(i - 1, 0)
        else:
            i += 1
    return np.concatenate([[v] * c for v, _, c in blocks])


def test_monotone_fit_recovers_a_known_curve_from_noisy_trials():
    rng = np.random.default_rng(7)
    levels = np.linspace(20, 60, 9)
    truth = np.radians(2 + 8 / (1 + np.exp(-(levels - 40) / 6)))  # monotone sigmoid, rad
    beta = np.repeat(levels, 5)
    theta = np.repeat(truth, 5) + rng.normal(0, math.radians(0.4), beta.size)
    curve = fit_servo_curve(beta, theta)
    assert np.all(np.diff(curve.theta_rad) >= -1e-12)
    assert np.max(np.abs(curve.theta_rad - truth)) < math.radians(0.6)
    means = np.array([theta[beta == b].mean() for b in levels])
    np.testing.assert_allclose(curve.theta_rad, _pava(means, np.full(levels.size, 5)), atol=1e-6)
    np.testing.assert_allclose(curve.residuals_rad, theta - np.repeat(curve.theta_rad, 5),
                               atol=1e-12)


def test_monotone_fit_stays_monotone_where_plain_least_squares_does_not():
    beta = np.array([10, 10, 20, 20, 30, 30, 40, 40.0])
    theta = np.radians([4.0, 4.2, 6.0, 6.2, 5.0, 5.4, 8.0, 8.2])  # level means dip at 30
    curve = fit_servo_curve(beta, theta)
    assert np.any(np.diff(curve.unconstrained_theta_rad) < 0)  # plain LS is not monotone
    assert np.all(np.diff(curve.theta_rad) >= -1e-12)
    # the pooled level 20/30 value is the mean of their four trials
    assert math.degrees(curve.theta_rad[1]) == pytest.approx(5.65, abs=1e-4)
    assert math.degrees(curve.theta_rad[2]) == pytest.approx(5.65, abs=1e-4)
    cal = curve.calibration_at(25.0)
    assert cal.method == "servo-curve" and cal.beta_deg == 25.0
    assert cal.theta_per_pinch_deg == pytest.approx(5.65, abs=1e-4)


def test_servo_curve_outside_its_range_is_refused():
    curve = fit_servo_curve([10, 20], [0.1, 0.2])
    with pytest.raises(InvalidValueError, match="beta_deg"):
        curve.theta_at(25)

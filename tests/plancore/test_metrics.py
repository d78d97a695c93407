"""Error measures: per-point at equal arc length, base left out."""

from __future__ import annotations

import numpy as np
import pytest

from plancore import InvalidValueError, arc_length, resample_at_arc_length, shape_errors


def test_errors_leave_out_the_base_and_report_stats():
    pred = np.array([[0, 0, 0], [0, 0, 1], [0, 0, 2.0]])
    ref = np.array([[0, 0, 0], [0.3, 0, 1], [0, 0.4, 2.0]])
    e = shape_errors(pred, ref)
    np.testing.assert_allclose(e.per_point, [0.3, 0.4])
    assert (e.min, e.max, e.mean) == pytest.approx((0.3, 0.4, 0.35))
    assert e.rms == pytest.approx(np.sqrt((0.09 + 0.16) / 2))


def test_reference_is_resampled_at_equal_arc_length():
    pred = np.column_stack([np.zeros(5), np.zeros(5), np.arange(5.0)])
    dense = np.column_stack([np.zeros(41), np.zeros(41), np.linspace(0, 4, 41)])
    assert shape_errors(pred, dense).max < 1e-12


def test_planar_errors_ignore_the_normal_component():
    pred = np.array([[0, 0, 0], [0, 0, 1.0]])
    ref = np.array([[0, 0, 0], [0.5, 0.2, 1.0]])
    assert shape_errors(pred, ref, plane_normal=[1, 0, 0]).max == pytest.approx(0.2)


def test_arc_length_and_resample():
    pts = np.array([[0, 0, 0], [3, 4, 0], [3, 4, 2.0]])
    np.testing.assert_allclose(arc_length(pts), [0, 5, 7])
    np.testing.assert_allclose(resample_at_arc_length(pts, [2.5, 6]), [[1.5, 2, 0], [3, 4, 1]])
    with pytest.raises(InvalidValueError, match="shape"):
        shape_errors(np.zeros((3, 2)), np.zeros((3, 2)))

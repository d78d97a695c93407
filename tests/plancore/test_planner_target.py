"""Target preparation and target files: resampling, segment count, degenerate input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from plancore import HardwareLimits
from plancore.planner import TargetError, load_target_csv, prepare_target
from plancore.planner._target import rotation_to_z

LIM = HardwareLimits()


def _prep(points, l=2.0, tip=20.0, limits=LIM, **kw):
    return prepare_target(points, segment_length_mm=l, tip_length_mm=tip, limits=limits, **kw)


def test_straight_line_resampled_at_equal_arc_length():
    pts = np.array([[1.0, 2.0, 3.0], [1.0, 2.0, 10.0], [1.0, 2.0, 23.0]])
    prep = _prep(pts)
    assert prep.n == 10 and prep.feed_mm == pytest.approx(2.0, abs=1e-12)
    expected = np.column_stack([np.zeros(11), np.zeros(11), np.arange(11) * 2.0])
    np.testing.assert_allclose(prep.points_mm, expected, atol=1e-12)


def test_segment_count_tolerance_and_equal_feeds():
    # 20.0000000001 mm is 10 segments, 20.1 mm would need 11 (> the 20 mm tip)
    pts = np.array([[0, 0, 0], [0, 0, 20.0000000001]])
    assert _prep(pts).n == 10
    pts = np.array([[0, 0, 0], [0, 0, 19.0]])
    prep = _prep(pts)
    assert prep.n == 10 and prep.feed_mm == pytest.approx(1.9)
    pts = np.array([[0, 0, 0], [0, 0, 18.2]])
    prep = _prep(pts)
    assert prep.n == 10 and prep.feed_mm == pytest.approx(1.82)
    pts = np.array([[0, 0, 0], [0, 0, 17.99]])
    assert _prep(pts).n == 9
    # a noisy 20 mm measurement (+0.05 mm) is still 10 segments of 2 mm, the tail unused
    pts = np.array([[0, 0, 0], [0, 0, 20.05]])
    prep = _prep(pts)
    assert prep.n == 10 and prep.feed_mm == 2.0
    assert prep.provenance()["unused_tail_mm"] == pytest.approx(0.05)
    np.testing.assert_allclose(prep.points_mm[-1], [0, 0, 20.0])
    pts = np.array([[0, 0, 0], [0, 0, 19.5]])
    assert _prep(pts, tip=30.0).n == 10  # 19.5 / 2 = 9.75 -> 10


def test_base_alignment_translates_but_never_rotates():
    # an arc whose first chord is far from +z: the target keeps its orientation
    s = np.linspace(0, 10, 201)
    r = 5.0
    arc = np.column_stack([r * (1 - np.cos(s / r)), np.zeros_like(s), r * np.sin(s / r)])
    tilted = arc @ np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]]).T + [5.0, -1.0, 2.0]
    prep = _prep(tilted)
    np.testing.assert_allclose(prep.points_mm[0], 0, atol=1e-12)
    chord = prep.points_mm[-1] - prep.points_mm[0]
    expected = (arc[-1] - arc[0]) @ np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]]).T
    np.testing.assert_allclose(chord, expected, atol=1e-9)
    np.testing.assert_allclose(prep.rotation, np.eye(3))


def test_shaft_direction_rotates_shaft_onto_z():
    rng = np.random.default_rng(3)
    for _ in range(20):
        d = rng.normal(size=3)
        rot = rotation_to_z(d)
        np.testing.assert_allclose(rot @ (d / np.linalg.norm(d)), [0, 0, 1], atol=1e-12)
        np.testing.assert_allclose(rot @ rot.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(rot) == pytest.approx(1.0)
    np.testing.assert_allclose(rotation_to_z([0, 0, -2]) @ [0, 0, -1], [0, 0, 1])
    line = np.array([[0, 0, 0], [3.0, 4.0, 0]])
    prep = _prep(line, shaft_direction=[3.0, 4.0, 0])
    np.testing.assert_allclose(prep.points_mm[-1], [0, 0, 5.0], atol=1e-12)


@pytest.mark.parametrize("points, needle", [
    ([[0, 0, 0]], "at least 2"),
    ([[0, 0, 0], [0, 0, 0]], "fewer than 2 distinct"),
    ([[0, 0, 0], [0, 0, 1], [0, 0, 1], [0, 0, 2]], "repeat"),
    ([[0, 0, 0], [0, 0, math.nan]], "non-finite"),
    ([[0, 0, 0], [0, 0, 25.0]], "exceeds the shapeable tip"),
    ([[0, 0, 0], [0, 0, 20.2]], "exceeds the shapeable tip"),
    ([[0, 0], [0, 1]], "shape"),
    ("abc", "array"),
])
def test_degenerate_targets_are_refused_clearly(points, needle):
    with pytest.raises(TargetError, match=needle):
        _prep(points)


def test_feed_outside_the_hardware_range_is_refused():
    with pytest.raises(TargetError, match="feed range"):
        _prep([[0, 0, 0], [0, 0, 0.3]])


def test_load_csv_with_and_without_header(tmp_path):
    f = tmp_path / "a.csv"
    f.write_text("# a comment\nz, y ,x,label\n1,2,3,a\n\n4,5,6,b\n", encoding="utf-8")
    np.testing.assert_array_equal(load_target_csv(f), [[3, 2, 1], [6, 5, 4]])
    g = tmp_path / "b.csv"
    g.write_text("0,0,0\n0,0.5,1e1\n", encoding="utf-8")
    np.testing.assert_array_equal(load_target_csv(g), [[0, 0, 0], [0, 0.5, 10]])


@pytest.mark.parametrize("text, needle", [
    ("", "no data"),
    ("x,y,z\n", "1 point|0 point"),
    ("a,b,c\n1,2,3\n", "header"),
    ("0,0,0\n1,2\n", "line 2: expected 3"),
    ("0,0,0\n1,two,3\n", "line 2: x, y, z must be numbers"),
    ("0,0,0\n1,inf,3\n", "line 2: non-finite"),
])
def test_load_csv_errors_name_the_line(tmp_path, text, needle):
    f = tmp_path / "t.csv"
    f.write_text(text, encoding="utf-8")
    with pytest.raises(TargetError, match=needle):
        load_target_csv(f)


def test_load_csv_missing_file(tmp_path):
    with pytest.raises(TargetError, match="not found"):
        load_target_csv(tmp_path / "nope.csv")


def test_joints_mode_uses_the_points_as_given():
    rng = np.random.default_rng(0)
    base = np.column_stack([np.zeros(6), np.zeros(6), np.arange(6) * 2.0])
    noisy = base + np.vstack([np.zeros(3), rng.normal(0, 0.05, (5, 3))]) + [1.0, 1.0, 1.0]
    prep = _prep(noisy, joints=True)
    assert prep.n == 5 and prep.feed_mm == 2.0
    np.testing.assert_allclose(prep.points_mm, noisy - noisy[0], atol=1e-12)
    with pytest.raises(TargetError, match="within 50 %"):
        _prep(np.array([[0, 0, 0], [0, 0, 2.0], [0, 0, 5.5]]), joints=True)
    with pytest.raises(TargetError, match="exceed the shapeable tip"):
        _prep(np.column_stack([np.zeros(12), np.zeros(12), np.arange(12) * 2.0]), joints=True)


@st.composite
def _polylines(draw):
    m = draw(st.integers(2, 12))
    steps = draw(st.lists(st.tuples(*[st.floats(-3, 3)] * 3), min_size=m - 1,
                          max_size=m - 1))
    steps = [s if np.linalg.norm(s) > 0.05 else (0.0, 0.0, 1.0) for s in steps]
    start = draw(st.tuples(*[st.floats(-50, 50)] * 3))
    return np.cumsum(np.vstack([start, steps]), axis=0)


@settings(max_examples=60, deadline=None)
@given(_polylines(), st.floats(0.5, 3.0))
def test_resampled_joints_lie_on_the_target_at_equal_arc_length(points, l):
    length = float(np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1)))
    assume(length <= 19.0 and length / max(1, math.ceil(length / l - 0.05)) >= 0.5)
    prep = _prep(points, l=l, limits=HardwareLimits(feed_min_mm=0.01))
    assert prep.points_mm.shape == (prep.n + 1, 3)
    assert prep.n == max(1, math.ceil(length / l - 0.05))
    np.testing.assert_allclose(prep.points_mm[0], 0.0)
    # each joint is the input polyline's point at arc length j * feed (independent walk)
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    for j, p in enumerate(prep.points_mm):
        s = min(j * prep.feed_mm, cum[-1])
        i = min(int(np.searchsorted(cum, s, side="right")) - 1, len(seg) - 1)
        expected = points[i] + (s - cum[i]) / seg[i] * (points[i + 1] - points[i])
        np.testing.assert_allclose(p, expected - points[0], atol=1e-9)


# ---------------------------------------------------------- feeds on the stage grid --
GRID = 1 / 320  # mm per stage step (the shipped profile's)


def test_a_target_a_hair_short_is_fed_the_nearest_step_not_the_one_below():
    """19.99999985 mm in 10 segments: 2 mm feeds (640 steps), not 1.996875 (639); the
    joints it is scored against lie on the whole target, every 1.999999985 mm."""
    length = 19.99999985
    pts = np.column_stack([np.zeros(81), np.zeros(81), np.linspace(0, length, 81)])
    prep = _prep(pts, limits=HardwareLimits(feed_step_mm=GRID))
    assert prep.feed_mm == 2.0
    assert prep.target_feed_mm == pytest.approx(length / 10, abs=1e-15)
    np.testing.assert_allclose(prep.points_mm[:, 2], np.arange(11) * length / 10, atol=1e-12)
    assert prep.target_length_mm == pytest.approx(length, abs=1e-12)


@given(st.floats(2.0, 20.0), st.integers(1, 10))
def test_grid_feed_is_the_nearest_step_within_the_tip(length, n):
    tip = 20.0
    assume(length / n >= 0.5 and length / n <= 5.0)
    pts = np.column_stack([np.zeros(3), np.zeros(3), [0.0, length / 3, length]])
    lim = HardwareLimits(feed_step_mm=GRID)
    prep = _prep(pts, l=length / n, tip=tip, limits=lim)
    assume(prep.n == n)
    want = prep.target_feed_mm
    steps = prep.feed_mm / GRID
    assert abs(steps - round(steps)) < 1e-9  # on the grid
    assert prep.n * prep.feed_mm <= tip + 1e-6  # never past the shapeable tip
    # the nearest step, or the one below it where the nearest would pass the tip
    nearest = math.floor(want / GRID + 0.5) * GRID
    if n * nearest <= tip + 1e-6:
        assert abs(prep.feed_mm - want) <= GRID / 2 + 1e-12
    else:
        assert prep.feed_mm == pytest.approx(math.floor(want / GRID + 1e-9) * GRID)

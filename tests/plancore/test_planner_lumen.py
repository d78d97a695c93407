"""Free feeds, the lumen constraint and the segment layout of the planner.

Reference values are independent of the planner: forward-model shapes of known
commands (free feeds must recover non-uniform feeds that equal feeds cannot fit), and the
distance to a tube around a circular arc in closed form (distance to a circle:
sqrt((rho - R)^2 + h^2)), evaluated on dense samples of the planned wire.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from plancore import (
    SHAPE_NAMES,
    Calibration,
    CommandSequence,
    HardwareLimits,
    InvalidValueError,
    forward_points,
    paper_shape,
    predict_shape,
)
from plancore.planner import Lumen, plan_tip, resolve_segments
from plancore.planner._constrained import feeds_on_grid
from plancore.planner._lumen import MODEL_BUFFER_MM, LumenModel, sample_matrix

THETA = math.radians(7.263)
CAL = Calibration(THETA)
GRID = 1 / 320
LIMITS = HardwareLimits(max_pinches=4, feed_step_mm=GRID)
WIRE_R, MARGIN = 0.32, 0.05


def _arc(radius: float, length: float = 20.0, k: int = 161) -> np.ndarray:
    """Planar arc from the origin along +z, bending towards -y (base frame)."""
    s = np.linspace(0.0, length, k)
    return np.column_stack([np.zeros_like(s), -(radius - radius * np.cos(s / radius)),
                            radius * np.sin(s / radius)])


def _arc_tube_clearance(points: np.ndarray, radius_arc: float, radius_tube: float
                        ) -> np.ndarray:
    """Closed-form clearance to a tube of radius ``radius_tube`` around the arc of
    :func:`_arc`: the arc lies on the circle of centre (0, -R, 0) in the y-z plane."""
    c = np.array([0.0, -radius_arc, 0.0])
    d = points - c
    h = d[:, 0]  # off the plane of the circle
    rho = np.hypot(d[:, 1], d[:, 2])
    return radius_tube - np.sqrt((rho - radius_arc) ** 2 + h**2) - WIRE_R


def _dense(points: np.ndarray, per_segment: int = 200) -> np.ndarray:
    t = np.linspace(0.0, 1.0, per_segment)[:, None]
    return np.vstack([a + t * (b - a) for a, b in zip(points[:-1], points[1:], strict=True)])


# ------------------------------------------------------------------------ free feeds --
@pytest.mark.parametrize("shape", SHAPE_NAMES)
def test_paper_shapes_round_trip_with_free_feeds(shape):
    commands = paper_shape(shape)
    plan = plan_tip(predict_shape(commands, CAL), calibration=CAL, limits=LIMITS,
                    free_feeds=True)
    assert plan.counts == commands.counts
    assert plan.rms_mm < 1e-9
    assert np.allclose(plan.feeds_mm, 2.0, atol=1e-12)


def test_free_feeds_recover_non_uniform_feeds():
    """A shape made with unequal feeds: equal feeds cannot fit it, free feeds can."""
    rng = np.random.default_rng(7)
    feeds = np.array([3.0, 1.0, 2.5, 1.5, 0.75, 3.25, 2.0, 1.25, 2.75, 2.0])  # sum 20
    counts = np.array([2, 4, 0, 3, 4, 1, 2, 4, 1, 3])
    rolls = rng.uniform(-math.pi, math.pi, 10)
    target = forward_points(rolls, counts * THETA, feeds)
    uniform = plan_tip(target, calibration=CAL, limits=LIMITS)
    free = plan_tip(target, calibration=CAL, limits=LIMITS, free_feeds=True)
    # the NLP sees the target as a cubic spline of arc length, which rounds this
    # polygon's corners by ~0.01 mm: free feeds get within that, equal feeds cannot
    assert uniform.rms_mm > 0.05
    assert free.rms_mm < 0.02
    assert free.rms_mm < uniform.rms_mm / 5
    assert np.max(np.abs(np.asarray(free.feeds_mm) - feeds)) < 0.3
    # on the stage grid, the sum kept, the loss reported
    q = np.asarray(free.feeds_mm) / GRID
    np.testing.assert_allclose(q, np.round(q), atol=1e-6)
    assert math.isclose(sum(free.feeds_mm), uniform.n * uniform.feeds_mm[0], abs_tol=1e-9)
    assert "grid_rounding_loss_rms_mm" in free.feeds_report
    doc = free.to_document()
    assert doc["feeds"]["mode"] == "free"


@given(st.lists(st.floats(0.5, 5.0), min_size=2, max_size=12), st.integers(0, 10**6))
def test_feeds_on_grid_keep_the_sum(feeds, seed):
    f = np.asarray(feeds)
    # make the sum itself a grid value, as the planner's is
    f = f * (math.floor(f.sum() / GRID) * GRID / f.sum())
    if np.any(f < 0.5) or np.any(f > 5.0):
        return
    g = feeds_on_grid(f, GRID, 0.5, 5.0)
    assert math.isclose(g.sum(), f.sum(), abs_tol=1e-9)
    assert np.all(np.abs(g - f) < GRID + 1e-9)
    np.testing.assert_allclose(g / GRID, np.round(g / GRID), atol=1e-6)
    assert np.all((g >= 0.5 - 1e-9) & (g <= 5.0 + 1e-9))


# ------------------------------------------------------------------- lumen model ----
def test_sample_matrix_points_lie_on_the_segments():
    a, where = sample_matrix(3, 4)
    pts = np.array([[0, 0, 0], [0, 0, 2.0], [0, 1, 3.0], [1, 1, 4.0]])
    x = a @ pts
    for (i, f), p in zip(where, x, strict=True):
        i = int(i)
        np.testing.assert_allclose(p, pts[i] + f * (pts[i + 1] - pts[i]))
    # the joints after the base are samples (fraction 1); the base is not
    assert np.sum(where[:, 1] == 1.0) == 3


def test_model_matches_a_straight_tube_in_closed_form():
    line = np.column_stack([np.zeros(5), np.zeros(5), np.linspace(-2, 22, 5)])
    lumen = Lumen(line, np.full(5, 1.2), WIRE_R, MARGIN)
    model = LumenModel(lumen, 4)
    rng = np.random.default_rng(3)
    pts = np.vstack([[0, 0, 0], rng.normal(0, 0.4, (4, 3)) + [[0, 0, 5.0 * k] for k in
                                                              range(1, 5)]])
    model.refresh(pts)
    x = model.samples(pts)
    expected = 1.2 - np.hypot(x[:, 0], x[:, 1]) - WIRE_R - MARGIN
    # the model's bound sits MODEL_BUFFER_MM inside the margin
    np.testing.assert_allclose(model.clearance(pts[None])[0], expected - MODEL_BUFFER_MM,
                               atol=1e-6)
    np.testing.assert_allclose(lumen.wall_clearance(x), expected + MARGIN, atol=1e-9)


# ---------------------------------------------------------------- the constraint ----
@pytest.mark.parametrize(("free_feeds", "squeeze"), [(False, 0.01), (True, 0.005)])
def test_tight_tube_is_kept_along_the_whole_wire(free_feeds, squeeze):
    """The unconstrained plan leaves a narrow tube; the constrained one keeps the margin
    everywhere on the wire, checked in closed form on dense samples."""
    radius_arc = 9.0
    target = _arc(radius_arc)
    free = plan_tip(target, calibration=CAL, limits=LIMITS, free_feeds=free_feeds)
    dev = -_arc_tube_clearance(_dense(free.alignment.to_input_frame(
        free.predicted_points_mm)), radius_arc, 0.0) - WIRE_R  # distance to the arc
    # a tube whose clearance the unconstrained plan violates by ``squeeze`` mm
    tube = WIRE_R + MARGIN + dev.max() - squeeze
    lumen = Lumen(target, np.full(len(target), tube), WIRE_R, MARGIN)
    plan = plan_tip(target, calibration=CAL, limits=LIMITS, free_feeds=free_feeds,
                    lumen=lumen)
    pts = _dense(plan.alignment.to_input_frame(plan.predicted_points_mm))
    clearance = _arc_tube_clearance(pts, radius_arc, tube)
    assert clearance.min() >= MARGIN - 2e-3
    assert plan.feasible and plan.lumen["feasible"]
    # the reported clearance agrees with the closed form
    assert abs(plan.lumen["min_clearance_mm"] - clearance.min()) < 0.01
    # the constraint costs some RMS, not much
    assert plan.rms_mm <= free.rms_mm + 0.1
    # the narrowest point is named and lies on the wire
    narrow = np.array(plan.lumen["narrowest"]["point_plan_mm"])
    planned = _dense(plan.predicted_points_mm)
    assert np.min(np.linalg.norm(planned - narrow, axis=1)) < 0.01


def test_no_plan_fits_is_reported():
    """A tube narrower than the wire: no plan fits; the result says so with the
    smallest violation reached."""
    target = _arc(9.0)
    tube = WIRE_R + MARGIN - 0.1  # bound -0.1 mm on the centerline itself
    lumen = Lumen(target, np.full(len(target), tube), WIRE_R, MARGIN)
    plan = plan_tip(target, calibration=CAL, limits=LIMITS, free_feeds=True, lumen=lumen)
    assert not plan.feasible
    assert plan.lumen["violation_mm"] >= 0.1 - 1e-6
    assert plan.lumen["min_clearance_mm"] <= MARGIN - 0.1 + 1e-6
    assert plan.to_document()["lumen"]["feasible"] is False


def test_lumen_refused_with_rigid_alignment():
    target = _arc(9.0)
    lumen = Lumen(target, np.full(len(target), 1.0), WIRE_R, MARGIN)
    with pytest.raises(InvalidValueError, match="align='base'"):
        plan_tip(target, calibration=CAL, limits=LIMITS, align="rigid", lumen=lumen)


# --------------------------------------------------------------- segment layout -----
def test_two_of_three_give_the_third():
    lim = HardwareLimits()
    assert resolve_segments(tip_length_mm=13, segments=5).segment_length_mm == 13 / 5
    lay = resolve_segments(segments=6, segment_length_mm=1.5)
    assert (lay.tip_length_mm, lay.n_segments) == (9.0, 6)
    lay = resolve_segments(tip_length_mm=13, segment_length_mm=2.0)
    assert lay.n_segments == 7  # ceil(13 / 2 - 0.05)
    lay = resolve_segments(tip_length_mm=13)  # nominal 2 mm segments
    assert lay.n_segments == 7 and math.isclose(lay.segment_length_mm, 13 / 7)
    assert resolve_segments().n_segments == 10
    assert resolve_segments(tip_length_mm=12, segments=6, segment_length_mm=2).n_segments == 6
    with pytest.raises(InvalidValueError, match="disagree"):
        resolve_segments(tip_length_mm=12, segments=5, segment_length_mm=2)
    with pytest.raises(InvalidValueError, match="feed range"):
        resolve_segments(tip_length_mm=20, segments=50, limits=lim)
    auto = resolve_segments(tip_length_mm=20, segments="auto", limits=lim)
    assert auto.auto and auto.candidates == tuple(range(6, 13))
    with pytest.raises(InvalidValueError, match="auto"):
        resolve_segments(segments="many")


def test_short_tip_plans():
    """A 13 mm tip in 7 segments (issue 9, item 5): plans, feeds sum to the tip."""
    commands = CommandSequence((0.0,) * 7, (1,) * 7, (13 / 7,) * 7)
    target = forward_points(np.zeros(7), np.ones(7) * THETA, np.full(7, 13 / 7))
    lay = resolve_segments(tip_length_mm=13, limits=LIMITS)
    from plancore import Wire

    wire = Wire(tip_length_mm=13, segment_length_mm=lay.segment_length_mm,
                n_segments=lay.n_segments)
    plan = plan_tip(target, calibration=CAL, limits=LIMITS, wire=wire,
                    segment_length_mm=lay.segment_length_mm, free_feeds=True)
    assert plan.n == 7 and plan.counts == commands.counts
    assert plan.rms_mm < 5e-3


def test_choose_segments_prefers_the_smallest_n_within_tolerance():
    from types import SimpleNamespace

    from plancore.planner import choose_segments

    rms = {6: 0.30, 7: 0.104, 8: 0.10, 9: 0.095, 10: 0.09}
    feasible = {6: True, 7: False, 8: True, 9: True, 10: True}

    def plan_for(n):
        return SimpleNamespace(rms_mm=rms[n], feasible=feasible[n], wall_time_s=0.0, n=n)

    chosen, rows = choose_segments(plan_for, tuple(rms))
    # best feasible 0.09; 7 is within 5 % + 0.01 mm but leaves the vessel; 8 is the pick
    assert chosen.n == 8
    assert [r["chosen"] for r in rows] == [False, False, True, False, False]
    # with nothing feasible, the best fit decides
    feasible = dict.fromkeys(rms, False)
    chosen, _ = choose_segments(plan_for, tuple(rms))
    assert chosen.n == 7


@pytest.mark.parametrize("free_feeds", [False, True])
def test_feeds_cover_a_target_a_hair_short_and_it_is_scored_whole(free_feeds):
    """A 19.99999985 mm target (the planner reference set's length): the feeds sum to the
    nearest grid value, 20 mm (6400 steps, not 6390 or 6399), and the plan is scored
    against the target as given, its last joint against the target's end."""
    rng = np.random.default_rng(3)
    feeds = np.full(10, 2.0) * (19.99999985 / 20.0)
    target = forward_points(rng.uniform(-math.pi, math.pi, 10),
                            rng.integers(0, 4, 10) * THETA, feeds)
    plan = plan_tip(target, calibration=CAL, limits=LIMITS, free_feeds=free_feeds)
    steps = np.asarray(plan.feeds_mm) / GRID
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-6)
    assert round(float(steps.sum())) == 6400
    scored = plan.alignment.to_input_frame(plan.target_points_mm)
    np.testing.assert_allclose(scored[-1], target[-1], atol=1e-9)
    # the reported errors are the distances to those points (recomputed here)
    pred = plan.alignment.to_input_frame(plan.predicted_points_mm)
    np.testing.assert_allclose(plan.errors.per_point,
                               np.linalg.norm(pred[1:] - scored[1:], axis=1), atol=1e-9)

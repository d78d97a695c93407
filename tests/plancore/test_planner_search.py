"""The count search (issue 11): chain Jacobians, local moves, efforts, reference targets.

Reference plans are read from ``../shared/data/planner_reference`` (never copied) and
every plan is scored here with the numpy forward model and a closed-form best rotation
about +z, not with the planner's own report.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from plancore import Calibration, HardwareLimits, InvalidValueError, forward_points
from plancore.planner import EFFORT_MODES, Lumen, PlannerOptions, plan_tip
from plancore.planner._chain import chain, chain_jacobian
from plancore.planner._kernels import kernels_for
from plancore.planner._rounding import Problem
from plancore.planner._search import (
    count_moves,
    move_search,
    relaxed_completion,
    relaxed_completion_numpy,
)
from plancore.planner._target import prepare_target

# targets the first planner missed by 16-62 % (p05, p21, p23) and a planar one (p03)
REFERENCE_TARGETS = ("p03", "p05", "p21", "p23")


def _best_rotation_rms(pred: np.ndarray, target: np.ndarray) -> float:
    """RMS over the joints (base left out) after the best rotation of ``pred`` about z.

    The optimal angle of a planar Procrustes fit in x-y: atan2(sum cross, sum dot).
    """
    a, b = pred[1:], target[1:]
    g = math.atan2(float(np.sum(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])),
                   float(np.sum(a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1])))
    c, s = math.cos(g), math.sin(g)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return float(np.sqrt(np.mean(np.sum((a @ rot.T - b) ** 2, axis=1))))


@pytest.fixture(scope="module")
def reference(shared_dir):
    folder = shared_dir / "data" / "planner_reference"
    if not (folder / "reference.json").is_file():
        pytest.skip(f"{folder} has no reference.json")
    return folder, json.loads((folder / "reference.json").read_text())


@pytest.mark.parametrize("name", REFERENCE_TARGETS)
def test_default_effort_within_3_percent_of_the_best_known_plan(reference, name):
    folder, ref = reference
    theta = math.radians(ref["theta_per_pinch_deg"])
    limits = HardwareLimits(max_pinches=ref["max_pinches"])
    points = np.loadtxt(folder / f"{name}.csv", delimiter=",", skiprows=1)
    plan = plan_tip(points, calibration=Calibration(theta), limits=limits,
                    segment_length_mm=ref["segment_length_mm"])
    assert plan.n == ref["segments"]
    # the target on the joints, independently: arc-length resampling by hand
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    at = np.arange(plan.n + 1) * plan.feeds_mm[0]
    joints = np.column_stack([np.interp(at, s, points[:, i]) for i in range(3)])
    pred = forward_points(np.array(plan.commands.rolls_rad),
                          np.array(plan.counts, dtype=float) * theta,
                          np.array(plan.feeds_mm))
    got = _best_rotation_rms(pred, joints)
    best = ref["targets"][name]["rms_mm"]
    assert got <= 1.03 * best, (name, got, best)
    # the stored plan, scored the same way, reproduces its stored RMS (same yardstick)
    stored = ref["targets"][name]
    pred_ref = forward_points(np.array(stored["rolls_rad"]),
                              np.array(stored["counts"], dtype=float) * theta,
                              np.array(plan.feeds_mm))
    assert _best_rotation_rms(pred_ref, joints) == pytest.approx(best, abs=2e-6)


@given(seed=st.integers(0, 2**31 - 1), n=st.integers(1, 7))
def test_chain_jacobians_match_finite_differences(seed, n):
    rng = np.random.default_rng(seed)
    theta = math.radians(7.26)
    phi = rng.uniform(-math.pi, math.pi, (2, n))
    m = rng.uniform(0.0, 4.0, (2, n))
    feeds = rng.uniform(1.0, 3.0, n)  # per-segment feeds, not uniform
    pts, jp, jm = chain_jacobian(phi, m, theta, feeds)
    # points agree with the reference forward model of plancore.kinematics
    for i in range(2):
        np.testing.assert_allclose(pts[i], forward_points(phi[i], m[i] * theta, feeds),
                                   atol=1e-12)
    h = 1e-6
    for c in range(n):
        d = np.zeros((2, n))
        d[:, c] = h
        fd_phi = (chain(phi + d, m, theta, feeds)[0] - chain(phi - d, m, theta, feeds)[0])
        fd_m = (chain(phi, m + d, theta, feeds)[0] - chain(phi, m - d, theta, feeds)[0])
        np.testing.assert_allclose(jp[..., c], fd_phi / (2 * h), atol=1e-7)
        np.testing.assert_allclose(jm[..., c], fd_m / (2 * h), atol=1e-7)


def test_count_moves_are_singles_and_pairs_within_reach():
    moves = count_moves(5, reach=2)
    nonzero = np.count_nonzero(moves, axis=1)
    assert set(np.unique(np.abs(moves))) == {0, 1}
    assert np.sum(nonzero == 1) == 10  # +-1 on each of 5 segments
    # pairs at distance 1 (4 of them) and 2 (3), four sign patterns each
    assert np.sum(nonzero == 2) == 4 * (4 + 3)
    span = [np.ptp(np.flatnonzero(v)) for v in moves if np.count_nonzero(v) == 2]
    assert max(span) == 2
    assert len({v.tobytes() for v in moves}) == len(moves)


def test_move_search_finds_a_planted_plan_from_a_pinch_away():
    """A target made by the model: starting one adjacent pinch move away, the search
    must reach zero cost, and never report a cost it does not have."""
    n, theta = 6, math.radians(7.263)
    rng = np.random.default_rng(3)
    counts = np.array([2, 1, 3, 1, 2, 1])
    rolls = rng.uniform(-math.pi, math.pi, n)
    feeds = np.array([2.0, 1.8, 2.2, 2.0, 1.9, 2.1])
    target = forward_points(rolls, counts * theta, feeds)
    problem = Problem(kernels_for(n), target, feeds, theta, 4)
    start = counts + np.array([0, 0, 1, -1, 0, 0])
    c0 = float(problem.cost(rolls, start)[0])
    got, r, cost, rounds = move_search(problem, start, rolls, c0, rng,
                                       moves=count_moves(n, reach=1), iterations=25,
                                       jitter=0.0, max_rounds=5)
    np.testing.assert_array_equal(got, counts)
    assert cost < 1e-12
    assert float(problem.cost(r, got)[0]) == pytest.approx(cost, abs=1e-15)
    assert rounds >= 1


def test_relaxed_completion_never_raises_the_cost_and_keeps_fixed_counts():
    n, theta = 8, math.radians(7.263)
    rng = np.random.default_rng(5)
    feeds = np.full(n, 2.0)
    target = forward_points(rng.uniform(-3, 3, n), rng.uniform(0, 3, n) * theta, feeds)
    problem = Problem(kernels_for(n), target, feeds, theta, 4)
    phi = rng.uniform(-3, 3, (6, n))
    m = rng.uniform(0, 4, (6, n))
    free = (rng.uniform(size=(6, n)) < 0.5).astype(float)
    before = problem.cost(phi, m)
    phi2, m2, cost = relaxed_completion(problem, phi, m, free, iterations=6)
    np.testing.assert_array_equal(m2[free == 0], m[free == 0])
    assert np.all(cost <= before + 1e-15)
    # the cost includes the soft bound only where a free magnitude exceeds M
    inside = np.all(np.abs(m2) <= 4, axis=1)
    np.testing.assert_allclose(cost[inside], problem.cost(phi2, m2)[inside], rtol=1e-12)


def test_compiled_completion_matches_the_numpy_reference():
    """Near a planted plan (a converging start), with per-segment feeds, some
    magnitudes fixed and some starting beyond M (the soft bound active)."""
    n, theta = 10, math.radians(7.263)
    rng = np.random.default_rng(8)
    feeds = rng.uniform(1.8, 2.2, n)
    phi0, m0 = rng.uniform(-3, 3, n), rng.integers(0, 5, n).astype(float)
    problem = Problem(kernels_for(n), forward_points(phi0, m0 * theta, feeds), feeds,
                      theta, 4)
    phi = phi0 + rng.normal(0, 0.3, (10, n))
    m = m0 + rng.normal(0, 0.5, (10, n))
    free = (rng.uniform(size=(10, n)) < 0.5).astype(float)
    a = relaxed_completion(problem, phi, m, free, iterations=8)
    b = relaxed_completion_numpy(problem, phi, m, free, iterations=8)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_allclose(x, y, rtol=1e-6, atol=1e-9)


def test_effort_is_validated_and_recorded():
    with pytest.raises(InvalidValueError, match="options.effort"):
        PlannerOptions(effort="fast")
    assert set(EFFORT_MODES) == {"legacy", "default", "thorough"}
    target = np.column_stack([np.zeros(9), np.sin(np.linspace(0, 1, 9)),
                              np.linspace(0, 8, 9)])
    plan = plan_tip(target, calibration=Calibration.from_degrees(7.263),
                    limits=HardwareLimits(max_pinches=4), effort="thorough")
    assert plan.planner["effort"] == "thorough"
    # never worse than naive rounding followed by a roll polish
    assert plan.rms_mm <= plan.rounding["naive_polished_rms_mm"] + 1e-12


def test_thorough_is_never_worse_than_default_on_held_out_targets():
    """Smooth 3D curves not in the reference set (seeded helices with varying pitch)."""
    cal, limits = Calibration.from_degrees(7.263), HardwareLimits(max_pinches=4)
    rng = np.random.default_rng(11)
    for _ in range(2):
        s = np.linspace(0.0, 1.0, 200)
        kappa = rng.uniform(0.05, 0.18) + 0.04 * np.sin(2 * math.pi * s * rng.uniform(1, 2))
        tau = rng.uniform(-0.1, 0.1) * np.ones_like(s)
        ds = 16.0 / (s.size - 1)
        # integrate a Frenet frame with small steps
        t, nrm = np.array([0.0, 0.0, 1.0]), np.array([0.0, -1.0, 0.0])
        pts = [np.zeros(3)]
        for k, w in zip(kappa[:-1], tau[:-1], strict=True):
            b = np.cross(t, nrm)
            t = t + ds * k * nrm
            t /= np.linalg.norm(t)
            nrm = nrm + ds * (-k * t + w * b)
            nrm -= (nrm @ t) * t
            nrm /= np.linalg.norm(nrm)
            pts.append(pts[-1] + ds * t)
        pts = np.array(pts)
        default = plan_tip(pts, calibration=cal, limits=limits)
        thorough = plan_tip(pts, calibration=cal, limits=limits, effort="thorough")
        legacy = plan_tip(pts, calibration=cal, limits=limits, effort="legacy")
        assert thorough.rms_mm <= default.rms_mm * 1.005 + 1e-9
        assert default.rms_mm <= legacy.rms_mm * 1.03 + 1e-9


def test_prepare_target_of_the_reference_gives_two_mm_feeds(reference):
    folder, ref = reference
    pts = np.loadtxt(folder / "p00.csv", delimiter=",", skiprows=1)
    prep = prepare_target(pts, segment_length_mm=2.0, tip_length_mm=20.0,
                          limits=HardwareLimits(max_pinches=4))
    assert prep.n == 10
    assert prep.feed_mm == pytest.approx(2.0, abs=1e-6)


def _tube_clearance(points: np.ndarray, line: np.ndarray, radius: float,
                    wire_radius: float, per_segment: int = 25) -> float:
    """Smallest clearance of the wire's straight segments in a tube of constant radius
    around a dense polyline, by brute force (distance to every centerline vertex)."""
    t = np.linspace(0.0, 1.0, per_segment)[:, None, None]
    samples = (points[:-1][None] * (1 - t) + points[1:][None] * t).reshape(-1, 3)
    d = np.min(np.linalg.norm(samples[:, None, :] - line[None, :, :], axis=2), axis=1)
    return float(np.min(radius - d - wire_radius))


def test_the_search_keeps_the_lumen_at_least_as_well_as_legacy(reference):
    """A narrow tube around a curve the counts cannot follow exactly, where a plan that
    keeps the clearance exists: the new search's plan keeps it (checked by brute force
    against the tube), at least as well as the first planner's (never clearance for
    RMS). Where no plan fits, which plan wins is the lumen stage's ranking (issue 10)."""
    folder, ref = reference
    theta = math.radians(ref["theta_per_pinch_deg"])
    limits = HardwareLimits(max_pinches=ref["max_pinches"])
    # the first 12 mm of p05 (n = 6, a held-out target; kept short for the test's time)
    points = np.loadtxt(folder / "p05.csv", delimiter=",", skiprows=1)[:49]
    # a dense centerline (linear interpolation every 0.05 mm) continuing past both ends
    s = np.linspace(0.0, 1.0, 400)[:, None]
    dense = np.concatenate([points[:-1] + (points[1:] - points[:-1]) * u for u in s[:, 0]])
    ahead = points[-1] + (points[-1] - points[-2]) / 0.25 * np.linspace(0.05, 2.0, 40)[:, None]
    behind = np.column_stack([np.zeros(40), np.zeros(40), -np.linspace(0.05, 2.0, 40)])
    line = np.concatenate([behind[::-1], dense, ahead])
    radius, wire_radius = 0.45, 0.32
    lumen = Lumen(line, np.full(line.shape[0], radius), wire_radius)
    got = {}
    for effort in ("legacy", "default"):
        plan = plan_tip(points, calibration=Calibration(theta), limits=limits,
                        lumen=lumen, effort=effort)
        wire = plan.alignment.to_input_frame(plan.predicted_points_mm)
        got[effort] = (_tube_clearance(wire, line, radius, wire_radius), plan.rms_mm)
    assert got["default"][0] >= -2e-3, got
    assert got["default"][0] >= min(0.0, got["legacy"][0]) - 2e-3, got

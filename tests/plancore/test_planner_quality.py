"""Plan quality against independently computed baselines and against brute force.

Baselines are rebuilt here with other tools: the relaxed optimum with
``scipy.optimize.least_squares`` on the numpy forward model, then naive rounding
(baseline (b)); the tube-bending LRA conversion (baseline (a)).
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy.optimize import least_squares

from plancore import Calibration, HardwareLimits, forward_points, forward_points_bend_vectors
from plancore.planner import Planner, lra_commands, lra_conversion

THETA = math.radians(7.263)
CAL = Calibration(THETA)
M = 4


def _curve(kappa, tau, length, ds=0.02):
    """Constant-curvature/torsion pieces integrated from tangent +z (Frenet, small steps)."""
    t, nrm = np.array([0.0, 0.0, 1.0]), np.array([0.0, -1.0, 0.0])
    p, pts = np.zeros(3), [np.zeros(3)]
    steps = round(length / ds)
    for i in range(steps):
        s = i * ds / length
        k, w = kappa(s), tau(s)
        b = np.cross(t, nrm)
        t2 = t + ds * k * nrm
        nrm = nrm + ds * (-k * t + w * b)
        p = p + ds * 0.5 * (t + t2 / np.linalg.norm(t2))
        t = t2 / np.linalg.norm(t2)
        nrm = nrm - (nrm @ t) * t
        nrm /= np.linalg.norm(nrm)
        pts.append(p)
    return np.array(pts)


TARGETS_20 = {
    "arc R6": lambda: _curve(lambda s: 1 / 6, lambda s: 0.0, 20),
    "arc R14": lambda: _curve(lambda s: 1 / 14, lambda s: 0.0, 20),
    "J 90": lambda: _curve(lambda s: 0.0 if s < 0.4 else (math.pi / 2) / 12, lambda s: 0.0, 20),
    "S": lambda: _curve(lambda s: 0.1 if s < 0.5 else -0.1, lambda s: 0.0, 20),
    "3D": lambda: _curve(lambda s: 0.1 + 0.05 * math.sin(5 * s), lambda s: 0.1, 20),
}


def _rms(pred, target):
    return float(np.sqrt(np.mean(np.sum((pred[1:] - target[1:]) ** 2, axis=1))))


def _baseline_b(target, feeds):
    """Relax with scipy from the LRA start, then round each count to the nearest."""
    n = feeds.size
    rolls, bends = lra_conversion(target)
    u0 = np.column_stack([np.cos(rolls), np.sin(rolls)]) * np.minimum(bends / THETA, M)[:, None]

    def res(x):
        return (forward_points_bend_vectors(x.reshape(n, 2), THETA, feeds) - target)[1:].ravel()

    u = least_squares(res, u0.ravel(), bounds=(-M, M)).x.reshape(n, 2)
    counts = np.clip(np.rint(np.hypot(u[:, 0], u[:, 1])), 0, M)
    return _rms(forward_points(np.arctan2(u[:, 1], u[:, 0]), counts * THETA, feeds), target)


@pytest.fixture(scope="module")
def planner():
    return Planner(CAL, HardwareLimits(max_pinches=M))


@pytest.mark.parametrize("name", sorted(TARGETS_20))
def test_never_worse_than_the_baselines(planner, name):
    plan = planner.plan(TARGETS_20[name]())
    target, feeds = plan.target_points_mm, np.array(plan.feeds_mm)
    b = _baseline_b(target, feeds)
    rolls, counts = lra_commands(target, THETA, M)
    a = _rms(forward_points(rolls, counts * THETA, feeds), target)
    assert plan.rms_mm <= b + 1e-9
    assert plan.rms_mm <= 0.5 * a
    assert plan.rms_mm <= plan.rounding["naive_polished_rms_mm"] + 1e-12
    assert plan.relaxed_rms_mm <= plan.rms_mm


TARGETS_8 = {
    "arc R5": lambda: _curve(lambda s: 1 / 5, lambda s: 0.0, 8),
    "arc R11": lambda: _curve(lambda s: 1 / 11, lambda s: 0.0, 8),
    "J": lambda: _curve(lambda s: 0.0 if s < 0.3 else 0.25, lambda s: 0.0, 8),
    "3D": lambda: _curve(lambda s: 0.15 + 0.1 * math.cos(4 * s), lambda s: 0.3, 8),
}


@pytest.mark.parametrize("name", sorted(TARGETS_8))
def test_within_one_percent_of_the_exact_mode(planner, name):
    plan = planner.plan(TARGETS_8[name](), exact=True)
    heur = plan.rounding["heuristic_objective_rms_mm"]
    exact = plan.rounding["exact_objective_rms_mm"]
    assert plan.solver.exact_vectors == (M + 1) ** 4
    assert heur <= max(1.01 * exact, exact + 0.002)
    assert plan.rms_mm <= min(heur, exact) + 1e-12


def test_exact_mode_matches_brute_force():
    """n = 3, M = 2: every count vector, rolls from a grid of starts with scipy."""
    target = _curve(lambda s: 0.3, lambda s: 0.2, 6)
    planner = Planner(CAL, HardwareLimits(max_pinches=2))
    plan = planner.plan(target, exact=True)
    w, feeds = plan.target_points_mm, np.array(plan.feeds_mm)
    best = math.inf
    starts = list(itertools.product((0.4, -2.6), repeat=3))
    for counts in itertools.product(range(3), repeat=3):
        c = np.array(counts, dtype=float)
        for s in starts:
            def res(phi, c=c):
                return (forward_points(phi, c * THETA, feeds) - w)[1:].ravel()
            r = least_squares(res, np.array(s), xtol=1e-12, ftol=1e-12)
            best = min(best, _rms(forward_points(r.x, c * THETA, feeds), w))
    assert plan.rms_mm == pytest.approx(best, abs=1e-7)


def test_polished_rolls_beat_planar_rolls_on_the_issue_j_tip(planner):
    """Issue 3's measurement: J tip, straight 8 mm then radius 8 mm (n = 10, l = 2):
    the same counts give 0.050 mm RMS with planar rolls and 0.019 mm polished."""
    s = np.linspace(0.0, 20.0, 2001)
    a = np.clip(s - 8.0, 0.0, None) / 8.0
    j_tip = np.column_stack([np.zeros_like(s), -8.0 * (1 - np.cos(a)),
                             np.minimum(s, 8.0) + 8.0 * np.sin(a)])
    plan = planner.plan(j_tip)
    target, feeds = plan.target_points_mm, np.array(plan.feeds_mm)
    counts = np.array(plan.counts)
    # best planar plan with these counts: one common roll, scanned finely
    planar = min(_rms(forward_points(np.full(10, g), counts * THETA, feeds), target)
                 for g in np.linspace(-math.pi, math.pi, 3601))
    assert planar == pytest.approx(0.050, abs=0.001)
    assert plan.rms_mm == pytest.approx(0.019, abs=0.001)
    assert plan.rms_mm < 0.5 * planar

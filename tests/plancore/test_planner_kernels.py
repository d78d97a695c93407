"""Batched kernels, the roll Jacobian identity, the LRA conversion, the roll polish."""

from __future__ import annotations

import math

import numpy as np
import pytest

from plancore import forward_points
from plancore.planner import lra_commands, lra_conversion
from plancore.planner._kernels import kernels_for
from plancore.planner._polish import polish_rolls


def _random_commands(rng, n, m_max=3):
    return rng.uniform(-math.pi, math.pi, n), rng.integers(0, m_max + 1, n)


def test_batched_points_match_the_forward_model():
    rng = np.random.default_rng(0)
    n, theta = 7, 0.13
    feeds = rng.uniform(1.0, 3.0, n)
    phi = rng.uniform(-3, 3, (37, n))  # not a bucket size: exercises the padding
    m = rng.uniform(0, 4, (37, n))
    pts = kernels_for(n).points(phi, m, theta, feeds)
    for i in range(37):
        np.testing.assert_allclose(pts[i], forward_points(phi[i], m[i] * theta, feeds),
                                   atol=1e-12)


def test_roll_jacobian_matches_central_differences():
    rng = np.random.default_rng(1)
    n, theta, h = 6, 0.2, 1e-6
    feeds = rng.uniform(1.0, 3.0, n)
    phi, m = rng.uniform(-3, 3, n), rng.uniform(0, 4, n)
    kern = kernels_for(n)
    jac = kern.roll_jacobian(kern.points(phi[None], m[None], theta, feeds), feeds)[0]
    for k in range(n):
        e = np.zeros(n)
        e[k] = h
        fd = (forward_points(phi + e, m * theta, feeds)
              - forward_points(phi - e, m * theta, feeds)) / (2 * h)
        np.testing.assert_allclose(jac[:, :, k], fd, atol=1e-7)


def test_lra_conversion_inverts_the_forward_model():
    rng = np.random.default_rng(2)
    for _ in range(50):
        n = int(rng.integers(1, 12))
        phi, m = _random_commands(rng, n)
        feeds = np.full(n, 2.0)
        target = forward_points(phi, m * 0.12, feeds)
        rolls, bends = lra_conversion(target)
        np.testing.assert_allclose(bends, m * 0.12, atol=1e-9)
        np.testing.assert_allclose(forward_points(rolls, bends, feeds), target, atol=1e-9)


def test_lra_commands_round_to_the_nearest_pinch():
    # a planar arc of 1.4 pinches per joint rounds to 1 everywhere
    n, theta = 5, 0.1
    target = forward_points(np.zeros(n), np.full(n, 1.4 * theta), np.full(n, 2.0))
    rolls, counts = lra_commands(target, theta, 4)
    np.testing.assert_array_equal(counts, 1)
    np.testing.assert_allclose(rolls, 0.0, atol=1e-12)
    _, counts2 = lra_commands(target, theta, 4, rederive=True)
    assert counts2.min() >= 1


def test_polish_recovers_rolls_of_a_reachable_shape():
    rng = np.random.default_rng(4)
    n, theta = 10, math.radians(7.263)
    feeds = np.full(n, 2.0)
    phi, m = _random_commands(rng, n)
    m[0] = 2  # the tip segment bent, so every roll matters
    target = forward_points(phi, m * theta, feeds)
    start = phi + rng.normal(0, 0.1, n)
    out = polish_rolls(kernels_for(n), m[None].astype(float), start[None], theta, feeds,
                       target, max_iter=60, rtol=1e-14)
    assert math.sqrt(out.cost[0]) < 1e-9
    bent = m > 0
    err = np.angle(np.exp(1j * (out.x[0] - phi)))[bent]
    np.testing.assert_allclose(err, 0, atol=1e-6)


@pytest.mark.parametrize("n", [1, 2, 3])
def test_tiny_chains(n):
    pts = kernels_for(n).points(np.zeros((1, n)), np.ones((1, n)), 0.3, np.ones(n))[0]
    np.testing.assert_allclose(pts, forward_points(np.zeros(n), np.full(n, 0.3), np.ones(n)),
                               atol=1e-12)

"""Forward model: closed forms, invariances, handedness and backend agreement."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from plancore import (
    bend_matrix,
    commands_to_bend_vectors,
    forward_points,
    forward_points_bend_vectors,
    simulate_shaping,
)


def _rx(t: float) -> np.ndarray:
    return np.array([[1, 0, 0], [0, math.cos(t), -math.sin(t)], [0, math.sin(t), math.cos(t)]])


def _rz(t: float) -> np.ndarray:
    return np.array([[math.cos(t), -math.sin(t), 0], [math.sin(t), math.cos(t), 0], [0, 0, 1]])


@st.composite
def n_and_theta(draw):
    n = draw(st.integers(2, 30))
    theta = draw(st.floats(1e-4, 2 * math.pi / n - 1e-4))
    return n, theta


@given(n_and_theta(), st.floats(0.5, 5.0))
def test_planar_chord_matches_paper_closed_form(n_theta, l):
    n, theta = n_theta
    pts = forward_points(np.zeros(n), np.full(n, theta), np.full(n, l))
    expected = l * math.sin(n * theta / 2) / math.sin(theta / 2)
    assert abs(np.linalg.norm(pts[-1] - pts[0]) - expected) < 1e-9 * n * l


def test_straight_wire_tip_on_z():
    pts = forward_points(np.zeros(10), np.zeros(10), np.full(10, 2.0))
    assert pts.shape == (11, 3)
    np.testing.assert_allclose(pts[0], 0.0, atol=0)
    np.testing.assert_allclose(pts[-1], [0, 0, 20.0], atol=1e-12)
    np.testing.assert_allclose(pts[:, 2], np.arange(11) * 2.0, atol=1e-12)


@given(st.integers(1, 10), st.floats(0.01, 3.0), st.floats(-math.pi, math.pi))
def test_one_bent_segment_turns_by_the_angle_put_in(k, theta, phi):
    n = 10
    th = np.zeros(n)
    ph = np.zeros(n)
    th[k - 1], ph[k - 1] = theta, phi
    pts = forward_points(ph, th, np.full(n, 2.0))
    seg = np.diff(pts, axis=0)  # row j is segment n - j
    j = n - k  # row of segment k
    before = np.array([0, 0, 1.0]) if j == 0 else seg[j - 1] / 2.0
    after = seg[j] / 2.0
    angle = math.acos(np.clip(before @ after, -1, 1))
    assert abs(angle - theta) < 1e-9
    # the bend axis is (cos phi, sin phi, 0): the turn is perpendicular to it
    axis = np.cross(before, after)
    axis /= np.linalg.norm(axis)
    np.testing.assert_allclose(axis, [math.cos(phi), math.sin(phi), 0], atol=1e-9)


def test_positive_bend_at_zero_roll_turns_tip_towards_minus_y():
    pts = forward_points([0.0], [0.3], [2.0])
    np.testing.assert_allclose(pts[-1], [0, -2 * math.sin(0.3), 2 * math.cos(0.3)], atol=1e-12)


def test_bend_matrix_is_rz_rx_rz():
    rng = np.random.default_rng(1)
    for _ in range(20):
        phi, theta = rng.uniform(-4, 4), rng.uniform(-3, 3)
        np.testing.assert_allclose(bend_matrix(phi, theta), _rz(phi) @ _rx(theta) @ _rz(-phi),
                                   atol=1e-14)


@given(st.lists(st.floats(-math.pi, math.pi), min_size=3, max_size=12),
       st.floats(-math.pi, math.pi), st.integers(0, 2**32 - 1))
def test_rotating_all_rolls_rotates_shape_about_z(phis, gamma, seed):
    rng = np.random.default_rng(seed)
    n = len(phis)
    theta, feeds = rng.uniform(0, 0.6, n), rng.uniform(0.5, 3, n)
    base = forward_points(np.array(phis), theta, feeds)
    turned = forward_points(np.array(phis) + gamma, theta, feeds)
    np.testing.assert_allclose(turned, base @ _rz(gamma).T, atol=1e-10)


def _triple_products(points: np.ndarray) -> np.ndarray:
    s = np.diff(points, axis=0)
    return np.einsum("ij,ij->i", np.cross(s[:-2], s[1:-1]), s[2:])


def test_helix_plus_45_is_left_handed_and_minus_45_its_mirror():
    n, theta = 10, math.radians(7.263)
    step = math.radians(45)
    k = np.arange(n)  # index 0 = segment 1 (tip)
    plus = forward_points(k * step, np.full(n, theta), np.full(n, 2.0))
    minus = forward_points(-k * step, np.full(n, theta), np.full(n, 2.0))
    tp_plus, tp_minus = _triple_products(plus), _triple_products(minus)
    # discrete torsion has the sign of (s_i x s_i+1) . s_i+2; negative = left-handed
    assert np.all(tp_plus < 0)
    assert np.all(tp_minus > 0)
    np.testing.assert_allclose(minus, plus * np.array([-1, 1, 1]), atol=1e-12)


@given(st.integers(1, 12), st.integers(0, 2**32 - 1))
def test_step_by_step_process_equals_chain_formula(n, seed):
    rng = np.random.default_rng(seed)
    phi, theta, feeds = rng.uniform(-4, 4, n), rng.uniform(0, 1.0, n), rng.uniform(0.5, 3, n)
    np.testing.assert_allclose(simulate_shaping(phi, theta, feeds),
                               forward_points(phi, theta, feeds), atol=1e-12)


def test_variable_segment_lengths():
    rng = np.random.default_rng(2)
    feeds = rng.uniform(0.5, 4.0, 8)
    pts = forward_points(rng.uniform(-3, 3, 8), rng.uniform(0, 0.8, 8), feeds)
    seg_len = np.linalg.norm(np.diff(pts, axis=0), axis=1)  # row j = segment n - j
    np.testing.assert_allclose(seg_len[::-1], feeds, atol=1e-12)
    straight = forward_points(np.zeros(8), np.zeros(8), feeds)
    np.testing.assert_allclose(straight[-1], [0, 0, feeds.sum()], atol=1e-12)


def test_numpy_and_casadi_agree_on_seeded_random_inputs():
    rng = np.random.default_rng(12345)
    n = 10
    phi_s, th_s, fd_s = ca.SX.sym("phi", n), ca.SX.sym("theta", n), ca.SX.sym("feed", n)
    f_sx = ca.Function("f", [phi_s, th_s, fd_s], [forward_points(phi_s, th_s, fd_s)])
    phi_m, th_m, fd_m = ca.MX.sym("phi", n), ca.MX.sym("theta", n), ca.MX.sym("feed", n)
    f_mx = ca.Function("f", [phi_m, th_m, fd_m], [forward_points(phi_m, th_m, fd_m)])
    u_s = ca.SX.sym("u", n, 2)
    g_sx = ca.Function("g", [u_s, th_s[0], fd_s], [forward_points_bend_vectors(u_s, th_s[0], fd_s)])
    for _ in range(50):
        phi, theta, feeds = rng.uniform(-6, 6, n), rng.uniform(0, 1.2, n), rng.uniform(0.5, 3, n)
        ref = forward_points(phi, theta, feeds)
        assert np.max(np.abs(np.array(f_sx(phi, theta, feeds)) - ref)) < 1e-12
        assert np.max(np.abs(np.array(f_mx(phi, theta, feeds)) - ref)) < 1e-12
        counts = rng.integers(0, 4, n).astype(float)
        t0 = rng.uniform(0.05, 0.3)
        ref_u = forward_points(phi, counts * t0, feeds)
        u = commands_to_bend_vectors(phi, counts)
        assert np.max(np.abs(np.array(g_sx(u, t0, feeds)) - ref_u)) < 1e-12
        assert np.max(np.abs(forward_points_bend_vectors(u, t0, feeds) - ref_u)) < 1e-12


def test_bend_vector_form_is_smooth_at_zero_bend():
    n = 6
    u = ca.SX.sym("u", n, 2)
    pts = forward_points_bend_vectors(u, 0.13, np.full(n, 2.0))
    jac = ca.Function("j", [u], [ca.jacobian(ca.vec(pts), ca.vec(u))])
    hess = ca.Function("h", [u], [ca.hessian(ca.sumsqr(pts), ca.vec(u))[0]])
    for at in (np.zeros((n, 2)), np.full((n, 2), 1e-6)):
        j = np.array(jac(at))
        assert np.all(np.isfinite(j)) and np.all(np.isfinite(np.array(hess(at))))
    # finite differences through the small-angle branch match the analytic Jacobian
    j0 = np.array(jac(np.zeros((n, 2))))
    h = 1e-6
    f = ca.Function("f", [u], [ca.vec(pts)])
    for col in range(2 * n):
        du = np.zeros(2 * n)
        du[col] = h
        fd = (np.array(f(du.reshape(2, n).T)) - np.array(f(-du.reshape(2, n).T))).ravel() / (2 * h)
        np.testing.assert_allclose(fd, j0[:, col], atol=1e-7)

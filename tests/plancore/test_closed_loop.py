"""Closed loop: the Bayesian wire estimate against closed forms, the shape fit, the
re-planner and the controller on exact and noisy simulated wires."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy import stats

from plancore import Calibration, CommandSequence, HardwareLimits, paper_shape, predict_shape
from plancore.closed_loop import (
    ClosedLoopController,
    ClosedLoopOptions,
    ExecutionModel,
    Measurement,
    SimWire,
    SpreadPrior,
    WireDraws,
    best_trim,
    execute_open_loop,
    fit_bent_part,
    pinch_batch,
    pinch_once,
    replan_remaining,
    run_closed_loop,
    simulate_measurement,
    theta_posterior,
    trim_rolls,
)
from plancore.process import WireProcessState

DEG = math.pi / 180


# ------------------------------------------------------------------ posterior ----
def _textbook_posterior(y, var, c, mu0, s0):
    """Conjugate normal update for independent y_i ~ N(c_i theta, var_i)."""
    prec = 1 / s0**2 + np.sum(c**2 / var)
    return (mu0 / s0**2 + np.sum(c * y / var)) / prec, math.sqrt(1 / prec)


@given(st.lists(st.integers(1, 4), min_size=1, max_size=8), st.integers(0, 10_000))
def test_known_spread_is_the_conjugate_normal_update(counts, seed):
    rng = np.random.default_rng(seed)
    c = np.array(counts, dtype=float)
    sig_p, mu0, s0 = 2.0 * DEG, 7.0 * DEG, 0.6 * DEG
    meas_var = (rng.uniform(0.1, 1.0, c.size) * DEG) ** 2
    y = c * 7.3 * DEG + rng.normal(0, 1, c.size) * np.sqrt(c * sig_p**2 + meas_var)
    post = theta_posterior(y, np.diag(meas_var), c, prior_mean_rad=mu0, prior_sd_rad=s0,
                           sigma_grid_rad=[sig_p])
    mean, sd = _textbook_posterior(y, c * sig_p**2 + meas_var, c, mu0, s0)
    assert post.theta_mean_rad == pytest.approx(mean, rel=1e-10, abs=1e-14)
    assert post.theta_sd_rad == pytest.approx(sd, rel=1e-8)


def test_correlated_measurement_matches_brute_force_integration():
    # linear-Gaussian with a full covariance: integrate prior x likelihood on a fine grid
    rng = np.random.default_rng(3)
    c = np.array([1.0, 2.0, 1.0])
    a = rng.normal(size=(3, 3)) * 0.5 * DEG
    cov = a @ a.T + np.eye(3) * (0.2 * DEG) ** 2
    sig_p, mu0, s0 = 1.5 * DEG, 6.9 * DEG, 0.6 * DEG
    y = np.array([7.4, 14.1, 6.8]) * DEG
    post = theta_posterior(y, cov, c, prior_mean_rad=mu0, prior_sd_rad=s0,
                           sigma_grid_rad=[sig_p])
    theta = np.linspace(mu0 - 8 * s0, mu0 + 8 * s0, 20001)
    s_mat = sig_p**2 * np.diag(c) + cov
    like = stats.multivariate_normal(np.zeros(3), s_mat).logpdf(y[None] - theta[:, None] * c)
    logp = like + stats.norm(mu0, s0).logpdf(theta)
    w = np.exp(logp - logp.max())
    w /= w.sum()
    mean = np.sum(w * theta)
    sd = math.sqrt(np.sum(w * (theta - mean) ** 2))
    assert post.theta_mean_rad == pytest.approx(mean, abs=1e-7 * DEG)
    assert post.theta_sd_rad == pytest.approx(sd, rel=1e-4)


def test_unknown_spread_matches_two_dimensional_integration():
    c = np.array([1.0, 1.0, 2.0, 1.0, 1.0])
    y = np.array([9.0, 5.5, 15.8, 7.9, 6.1]) * DEG
    cov = np.eye(5) * (0.3 * DEG) ** 2
    prior = SpreadPrior(points=200)
    post = theta_posterior(y, cov, c, prior_mean_rad=7.0 * DEG, prior_sd_rad=0.6 * DEG,
                           spread=prior)
    grid, pw = prior.grid()
    theta = np.linspace(4 * DEG, 10 * DEG, 4001)
    logp = np.zeros((grid.size, theta.size))
    for i, s in enumerate(grid):
        var = c * s**2 + 0.3**2 * DEG**2
        logp[i] = (np.log(pw[i]) + stats.norm(7.0 * DEG, 0.6 * DEG).logpdf(theta)
                   + np.sum(stats.norm.logpdf(y[:, None], c[:, None] * theta[None],
                                              np.sqrt(var)[:, None]), axis=0))
    w = np.exp(logp - logp.max())
    w /= w.sum()
    mean = np.sum(w * theta[None])
    sd = math.sqrt(np.sum(w * (theta[None] - mean) ** 2))
    assert post.theta_mean_rad == pytest.approx(mean, abs=1e-4 * DEG)
    assert post.theta_sd_rad == pytest.approx(sd, rel=2e-3)
    assert post.sigma_mean_rad == pytest.approx(np.sum(w.sum(axis=1) * grid), rel=1e-3)


def test_no_evidence_returns_the_prior():
    post = theta_posterior([], np.zeros((0, 0)), [], prior_mean_rad=0.12, prior_sd_rad=0.01)
    assert (post.theta_mean_rad, post.theta_sd_rad) == (0.12, 0.01)


# ------------------------------------------------------------------ shape fit ----
def _lab_frames(rolls, bends_groups, group_seg, feeds, n_seg):
    """Frames of an exactly known wire: a lab-frame frame after every pinch group (and
    after a straight segment), as the loop takes them."""
    state = WireProcessState()
    frames = []
    g = 0
    for k in range(n_seg):
        state.feed(feeds[k])
        state.roll_to(rolls[k])
        if g >= len(group_seg) or group_seg[g] != k:
            frames.append((k + 1, state.points.copy(), g))
        while g < len(group_seg) and group_seg[g] == k:
            state.pinch(bends_groups[g])
            g += 1
            frames.append((k + 1, state.points.copy(), g))
    return frames


def test_fit_recovers_bends_and_relative_rolls_without_noise():
    rolls = np.array([0.3, -0.4, 1.2, 2.0])
    groups = np.array([0.12, 0.10, 0.05, 0.2])
    gseg = np.array([0, 1, 1, 3])  # segment 3 (index 2) straight
    feeds = np.full(4, 2.0)
    frames = _lab_frames(rolls, groups, gseg, feeds, 4)
    meas = [(Measurement(j, pts[1:], 0.01), g) for j, pts, g in frames]
    fit = fit_bent_part(meas, gseg, rolls + 0.05, feeds, roll_sigma_rad=1e3)
    assert fit.group_bends_rad == pytest.approx(groups, abs=1e-7)
    d = fit.rolls_rad - rolls  # the gauge is free: only differences are observable
    bent = [0, 1, 3]
    assert d[bent] - d[bent].mean() == pytest.approx(np.zeros(3), abs=1e-6)


def test_fit_covariance_is_calibrated():
    rng = np.random.default_rng(0)
    rolls = np.zeros(3)
    groups = np.array([0.12, 0.13, 0.11])
    gseg = np.arange(3)
    feeds = np.full(3, 2.0)
    frames = _lab_frames(rolls, groups, gseg, feeds, 3)
    z = []
    for _ in range(150):
        meas = [(simulate_measurement(pts, 0.05, "3d", rng), g) for _, pts, g in frames]
        fit = fit_bent_part(meas, gseg, rolls, feeds, roll_sigma_rad=0.1)
        z.append((fit.group_bends_rad - groups) / np.sqrt(np.diag(fit.group_cov)))
    z = np.array(z)
    assert np.abs(z.mean(axis=0)).max() < 0.35
    assert z.std(axis=0) == pytest.approx(np.ones(3), abs=0.25)


def test_plane_mode_fits_planar_bends():
    rolls = np.array([0.0, math.pi, math.pi])
    groups = np.array([0.12, 0.2, 0.1])
    gseg = np.arange(3)
    feeds = np.full(3, 2.0)
    frames = _lab_frames(rolls, groups, gseg, feeds, 3)
    meas = [(Measurement(j, pts[1:, 1:], 0.01, "plane"), g) for j, pts, g in frames]
    fit = fit_bent_part(meas, gseg, rolls, feeds, roll_sigma_rad=0.05)
    assert fit.group_bends_rad == pytest.approx(groups, abs=1e-6)


def test_measurement_refuses_the_wrong_joint_count():
    with pytest.raises(ValueError, match=r"expected 2 rows .* of 3 coordinates"):
        Measurement(2, np.zeros((3, 3)), 0.05)


# ------------------------------------------------------------------ re-plan ------
def test_pinch_once_is_the_process_pinch():
    state = WireProcessState()
    state.feed(2.0)
    state.roll_to(0.7)
    state.pinch(0.1)
    state.feed(2.0)
    state.roll_to(-0.4)
    before = state.in_material_frame()
    state.pinch(0.15)
    after = state.in_material_frame()
    assert pinch_once(before, -0.4, 0.15) == pytest.approx(after, abs=1e-12)
    batch = pinch_batch(before, np.array([-0.4, 0.2]), np.array([0.15, 0.0]))
    assert batch[0] == pytest.approx(after, abs=1e-12)
    assert batch[1] == pytest.approx(before, abs=1e-12)  # no bend: unchanged


def test_replan_from_scratch_recovers_an_exact_plan():
    cal = Calibration(7.263 * DEG)
    cmds = paper_shape("Hook")
    target = predict_shape(cmds, cal)
    out = replan_remaining(target, np.zeros((1, 3)), np.array(cmds.feeds_mm),
                           np.array(cmds.rolls_rad), np.array(cmds.counts),
                           theta_rad=cal.theta_per_pinch_rad, max_pinches=4)
    assert tuple(out.counts) == cmds.counts
    assert out.cost_mm2 < 1e-16
    assert out.predicted_mm == pytest.approx(target, abs=1e-9)


def test_replan_compensates_a_short_distal_bend():
    theta = 7.263 * DEG
    cmds = paper_shape("C")
    target = predict_shape(cmds, Calibration(theta))
    # segments 1..3 bent, segment 2 only half as much as planned
    state = WireProcessState()
    for b in (theta, 0.5 * theta, theta):
        state.feed(2.0)
        state.pinch(b)
    distal = state.in_material_frame()
    warm = replan_remaining(target, distal, np.full(7, 2.0), np.zeros(7), np.ones(7),
                            theta_rad=theta, max_pinches=4, lm_iterations=0, max_rounds=0)
    out = replan_remaining(target, distal, np.full(7, 2.0), np.zeros(7), np.ones(7),
                           theta_rad=theta, max_pinches=4)
    assert out.cost_mm2 < 0.5 * warm.cost_mm2
    assert np.all((out.counts >= 0) & (out.counts <= 4))


# ------------------------------------------------------------------ controller ---
def test_exact_wire_closed_loop_reproduces_the_target():
    theta = 7.263 * DEG
    cmds = paper_shape("S")
    target = predict_shape(cmds, Calibration(theta))
    model = ExecutionModel("exact")
    wire = SimWire(model, theta, WireDraws.draw(10, 5, np.random.default_rng(0)))
    ctrl = ClosedLoopController(target, cmds, Calibration(theta, theta_std_rad=0.6 * DEG),
                                HardwareLimits(max_pinches=4),
                                ClosedLoopOptions(roll_sigma_rad=1 * DEG))
    shape = run_closed_loop(wire, ctrl, 1e-6, "3d", np.random.default_rng(1))
    assert shape == pytest.approx(target, abs=1e-4)
    assert wire.pinches == sum(cmds.counts)
    assert ctrl.posterior.theta_mean_rad == pytest.approx(theta, abs=0.01 * DEG)


def test_closed_loop_learns_a_biased_wire_and_beats_open_loop():
    # the wire bends 8 % more than calibrated, small scatter: the loop must learn it
    plan_theta = 6.89 * DEG
    cmds = paper_shape("C")
    cal = Calibration(plan_theta, theta_std_rad=0.6 * DEG)
    target = predict_shape(cmds, cal)
    model = ExecutionModel("bias", pinch_theta_sigma_rad=0.3 * DEG, roll_sigma_rad=1 * DEG)
    rng = np.random.default_rng(4)
    open_e, closed_e = [], []
    for _ in range(3):
        draws = WireDraws.draw(10, 5, rng)
        o = execute_open_loop(SimWire(model, 1.08 * plan_theta, draws), cmds)
        wire = SimWire(model, 1.08 * plan_theta, draws)
        ctrl = ClosedLoopController(target, cmds, cal, HardwareLimits(max_pinches=4),
                                    ClosedLoopOptions(roll_sigma_rad=1 * DEG))
        c = run_closed_loop(wire, ctrl, 0.05, "3d", rng)
        open_e.append(np.linalg.norm(o - target, axis=1).mean())
        closed_e.append(np.linalg.norm(c - target, axis=1).mean())
        assert abs(ctrl.posterior.theta_mean_rad - wire.theta_rad) < 0.2 * DEG
    assert np.mean(closed_e) < 0.4 * np.mean(open_e)


def test_controller_refuses_out_of_order_use():
    cmds = CommandSequence.uniform(np.zeros(3), [1, 1, 1], 2.0)
    ctrl = ClosedLoopController(predict_shape(cmds, Calibration(0.12)), cmds,
                                Calibration(0.12), HardwareLimits())
    with pytest.raises(ValueError, match="no segment is waiting"):
        ctrl.observe(Measurement(1, np.zeros((1, 3)), 0.05))
    ctrl.start_segment(ctrl.propose_segment())
    with pytest.raises(ValueError, match="expected the 1 joints"):
        ctrl.observe(Measurement(2, np.zeros((2, 3)), 0.05))


# ------------------------------------------------------------------ trims --------
def test_fit_recovers_a_trim_at_its_own_roll_from_the_process():
    # the bench's step-by-step process (not the chain formula): segment 1 at roll 0.3,
    # segment 2 at -0.4 then a trim of 0.03 rad at roll 0.6 on the same joint
    state = WireProcessState()
    frames = []
    state.feed(2.0)
    state.roll_to(0.3)
    state.pinch(0.12)
    frames.append((Measurement(1, state.points[1:].copy(), 0.005), 1, 1))
    state.feed(2.0)
    state.roll_to(-0.4)
    state.pinch(0.10)
    frames.append((Measurement(2, state.points[1:].copy(), 0.005), 2, 2))
    state.roll_to(0.6)
    state.pinch(0.03)
    frames.append((Measurement(2, state.points[1:].copy(), 0.005), 3, 3))
    fit = fit_bent_part(frames, np.array([0, 1, 2]), np.array([0.3, -0.4, 0.6]),
                        np.array([2.0, 2.0, 0.0]), roll_sigma_rad=0.02,
                        joint_units=np.array([True, True, False]))
    assert fit.group_bends_rad == pytest.approx([0.12, 0.10, 0.03], abs=1e-5)
    assert fit.rolls_rad == pytest.approx([0.3, -0.4, 0.6], abs=1e-4)
    assert fit.distal_mm.shape == (3, 3)  # the trim adds no joint
    assert fit.distal_mm == pytest.approx(state.in_material_frame(), abs=1e-5)


def _trim_run(plan_theta, true_theta, model, seed, trim_deg, shape="C"):
    cmds = paper_shape(shape)
    cal = Calibration(plan_theta, theta_std_rad=0.6 * DEG)
    target = predict_shape(cmds, cal)
    draws = WireDraws.draw(10, 5, np.random.default_rng(seed), trims=10)
    opts = ClosedLoopOptions(roll_sigma_rad=2 * DEG, trim_theta_rad=trim_deg * DEG,
                             max_trims=10)
    ctrl = ClosedLoopController(target, cmds, cal, HardwareLimits(max_pinches=4), opts)
    wire = SimWire(model, true_theta, draws)
    shape_c = run_closed_loop(wire, ctrl, 0.01, "3d", np.random.default_rng(seed + 1))
    return target, shape_c, ctrl, wire


def test_the_last_bend_is_approached_from_below_and_trimmed_to_the_target():
    # a wire with pinch scatter that bends 10 % more than calibrated: the base segment's
    # single full pinch cannot be corrected by anything bent after it; with 1 deg trims
    # the loop bends it in light steps, measured after each, and ends within reach
    theta = 6.89 * DEG
    model = ExecutionModel("scatter", pinch_theta_sigma_rad=1.5 * DEG)
    base_err, trim_err = [], []
    for seed in range(6):
        target, shape, _, _ = _trim_run(theta, 1.1 * theta, model, seed, 0.0)
        base_err.append(np.linalg.norm(shape[1:] - target[1:], axis=1).mean())
        target, shape, ctrl, _ = _trim_run(theta, 1.1 * theta, model, seed, 1.0)
        trim_err.append(np.linalg.norm(shape[1:] - target[1:], axis=1).mean())
        assert ctrl.counts[9] == 0  # the planned full pinch was replaced by trims
        assert sum(1 for s, _ in ctrl.trims if s == 9) >= 3  # bent in light steps
        # within reach: a trim is itself scattered (the simulated wire's own trim
        # model), so a lucky open-loop wire may end closer; but the trimmed one never
        # ends further off than one trim's swing of the whole tip (20 mm x 1 deg)
        assert trim_err[-1] < 20.0 * 1.0 * DEG
    # paired over the same wires and draws, the trims remove most of the error
    assert np.mean(trim_err) < 0.6 * np.mean(base_err)


def _s_shape_closed_loop(seed, on_report=None):
    """The paper's S on a wire bending 5 % more than calibrated, 2 deg pinch scatter,
    1.5 deg trims; returns the controller after the loop."""
    rng = np.random.default_rng(seed)
    model = ExecutionModel("noisy", pinch_theta_sigma_rad=2 * DEG,
                           roll_sigma_rad=float(rng.uniform(1, 20)) * DEG)
    cmds = paper_shape("S")
    cal = Calibration(6.89 * DEG, theta_std_rad=0.6 * DEG)
    ctrl = ClosedLoopController(predict_shape(cmds, cal), cmds, cal,
                                HardwareLimits(max_pinches=4, roll_step_rad=0.1 * DEG),
                                ClosedLoopOptions(trim_theta_rad=1.5 * DEG))
    wire = SimWire(model, 7.26 * DEG, WireDraws.draw(10, 5, rng, trims=7))
    run_closed_loop(wire, ctrl, 0.05, "3d", rng,
                    on_report=None if on_report is None else lambda rep: on_report(ctrl, rep))
    return ctrl


@given(st.integers(0, 10_000))
def test_a_trim_never_takes_bend_back(seed):
    trims = []

    def check(ctrl, rep):
        if rep.trim_roll_rad is None:
            return
        # the segment's bend so far, from the fit the decision was made on: the
        # small-angle sum of its units' bend vectors
        units = list(range(ctrl.active_unit, len(ctrl.unit_rolls)))
        b, r = ctrl.fit.bends_rad[units], ctrl.fit.rolls_rad[units]
        v = np.array([np.sum(b * np.cos(r)), np.sum(b * np.sin(r))])
        if np.hypot(*v) > 1e-6:
            u = np.array([math.cos(rep.trim_roll_rad), math.sin(rep.trim_roll_rad)])
            assert u @ v >= -1e-9 * np.hypot(*v)  # never against the bend
        trims.append(rep.trim_roll_rad)

    ctrl = _s_shape_closed_loop(seed, check)
    # every trim was checked; the no-harm gate may decline all of them on a wire
    # (test_the_no_harm_gate_leaves_trims_on checks that it rarely does)
    assert len(trims) == len(ctrl.trims)


def test_the_no_harm_gate_leaves_trims_on():
    # a 1.5 deg trim is worth taking on most of these wires, so a gate that declined
    # them all would have switched trimming off
    with_trims = sum(len(_s_shape_closed_loop(seed).trims) > 0 for seed in range(10))
    assert with_trims >= 8


def test_trims_are_refused_when_off():
    cmds = CommandSequence.uniform(np.zeros(3), [1, 1, 1], 2.0)
    ctrl = ClosedLoopController(predict_shape(cmds, Calibration(0.12)), cmds,
                                Calibration(0.12), HardwareLimits())
    ctrl.start_segment(ctrl.propose_segment())
    ctrl.observe(Measurement(1, np.array([[0.0, -0.24, 1.98]]), 0.05))
    with pytest.raises(ValueError, match="trims are off"):
        ctrl.add_trim(0.0)


# ------------------------------------------------------------------ plausibility -
def _frames_of(points_fn, cmds, cal, n_segments):
    """Drive a controller with frames from ``points_fn(j)`` (j joints, lab frame)."""
    ctrl = ClosedLoopController(predict_shape(cmds, cal), cmds, cal,
                                HardwareLimits(max_pinches=4))
    for j in range(1, n_segments + 1):
        ctrl.start_segment(ctrl.propose_segment())
        rep = ctrl.observe(Measurement(j, points_fn(j), 0.05))
        while rep.wants_more:
            if rep.extra_pinch:
                ctrl.add_pinch()
            else:
                ctrl.add_trim(rep.trim_roll_rad)
            rep = ctrl.observe(Measurement(j, points_fn(j), 0.05))
        ctrl.finish_segment()
    return ctrl


def test_a_wire_that_does_not_bend_stops_the_loop():
    # a camera that sees a straight wire (2 mm joints along +z) after every pinch: the
    # pinches do nothing; the loop must stop, not pile up pinches
    cmds = paper_shape("C")
    cal = Calibration(6.89 * DEG, theta_std_rad=0.6 * DEG)

    def straight(j):
        return np.column_stack([np.zeros(j), np.zeros(j), 2.0 * np.arange(1, j + 1)])

    with pytest.raises(ValueError, match="the wire slipped, the jaws did not close"):
        _frames_of(straight, cmds, cal, 10)


def test_frames_in_the_wrong_units_stop_the_loop():
    # the true C wire, but the camera reports cm: no wire of 2 mm segments fits that
    cmds = paper_shape("C")
    cal = Calibration(6.89 * DEG, theta_std_rad=0.6 * DEG)

    def in_cm(j):
        state = WireProcessState()
        for _ in range(j):
            state.feed(2.0)
            state.pinch(cal.theta_per_pinch_rad)
        return state.points[1:] / 10.0

    with pytest.raises(ValueError, match="does not fit a wire of the planned segment lengths"):
        _frames_of(in_cm, cmds, cal, 3)


def test_best_trim_finds_the_trims_that_complete_a_known_bend():
    # one bent segment (the base): the target is it plus 3 trims of 1.5 deg at roll
    # 30 deg; nothing is left to bend. Without scatter the search must return roll 30 deg
    # (on its 7.5 deg grid) and zero expected error; no other candidate reaches zero
    state = WireProcessState()
    state.feed(2.0)
    state.roll_to(0.1)
    state.pinch(6.0 * DEG)
    distal = state.in_material_frame()
    target = pinch_once(distal, 30 * DEG, 4.5 * DEG)
    empty = replan_remaining(target, target, np.zeros(0), np.zeros(0), np.zeros(0),
                             theta_rad=7 * DEG, max_pinches=4)
    rolls = trim_rolls(0.0, 90 * DEG, 0.0)
    assert rolls.size == 25 and np.any(np.isclose(rolls, 30 * DEG))
    roll, cost = best_trim(target, distal, np.zeros(0), [empty], theta_rad=7 * DEG,
                           trim_theta_rad=1.5 * DEG, trim_sigma_rad=0.0, roll_sigma_rad=0.0,
                           trims_left=5, rolls_rad=rolls)
    assert roll == pytest.approx(30 * DEG, abs=1e-12)
    assert cost == pytest.approx(0.0, abs=1e-12)
    # with scatter the expected error is the trims' variance: 3 independent trims,
    # each moving the joint by a x p per rad of bend (a the trim's axis through the bend
    # point, p the joint)
    _, cost_s = best_trim(target, distal, np.zeros(0), [empty], theta_rad=7 * DEG,
                          trim_theta_rad=1.5 * DEG, trim_sigma_rad=0.3 * DEG,
                          roll_sigma_rad=0.0, trims_left=5, rolls_rad=rolls)
    axis = np.array([math.cos(30 * DEG), math.sin(30 * DEG), 0.0])
    lever = np.linalg.norm(np.cross(axis, target[1]))
    assert cost_s == pytest.approx(3 * (0.3 * DEG * lever) ** 2, rel=1e-5)


def test_trim_rolls_stay_on_the_grid_inside_the_window():
    rolls = trim_rolls(0.3, 90 * DEG, 1.8 * DEG / 16 * 16 / 60 * 20)  # a coarse grid
    step = 1.8 * DEG / 16 * 16 / 60 * 20
    assert np.allclose(np.round(rolls / step) * step, rolls)
    assert np.all(np.abs(rolls - 0.3) <= 90 * DEG + 1e-12)


# ------------------------------------------------------------------ frames of another camera
def test_scale_of_a_straight_wire_is_the_least_squares_ratio():
    # a straight wire along lab z, frames after each of 3 segments of 2 mm: the bends
    # cannot move a joint along z (first order), so the fitted scale is the least-squares
    # ratio sum(z_meas z) / sum(z^2) with sd sigma / sqrt(sum z^2) (sum z^2 = 4 + 20 + 56)
    feeds = np.full(3, 2.0)
    frames = _lab_frames(np.zeros(3), np.zeros(0), np.zeros(0, dtype=int), feeds, 3)
    for scale in (1.0, 1.05, 0.9):
        meas = [(Measurement(j, scale * pts[1:], 0.05), g) for j, pts, g in frames]
        fit = fit_bent_part(meas, np.arange(3), np.zeros(3), feeds, roll_sigma_rad=0.1)
        assert fit.scale_error == pytest.approx(scale - 1.0, abs=1e-6)
        assert fit.scale_sd == pytest.approx(0.05 / math.sqrt(80.0), rel=1e-4)


def test_scale_error_is_calibrated_on_a_bent_wire():
    rng = np.random.default_rng(3)
    groups = np.array([0.12, 0.13, 0.11])
    feeds = np.full(3, 2.0)
    frames = _lab_frames(np.array([0.0, 0.5, -0.3]), groups, np.arange(3), feeds, 3)
    z = []
    for _ in range(150):
        meas = [(simulate_measurement(pts, 0.05, "3d", rng), g) for _, pts, g in frames]
        fit = fit_bent_part(meas, np.arange(3), np.array([0.0, 0.5, -0.3]), feeds,
                            roll_sigma_rad=0.1)
        z.append(fit.scale_error / fit.scale_sd)
    assert abs(np.mean(z)) < 0.3 and np.std(z) == pytest.approx(1.0, abs=0.2)


def _drive(ctrl, wire, frame_of, rng):
    """Shape ``wire`` under ``ctrl`` with frames ``frame_of(lab_points, rng)``; returns
    the segments whose pinches were applied before the loop stopped (or finished)."""
    bent = []
    while not ctrl.done:
        cmd = ctrl.propose_segment()
        wire.feed(cmd.feed_mm)
        wire.roll_to(cmd.roll_rad)
        for _ in range(cmd.count):
            wire.pinch()
        bent.append(cmd.segment)
        ctrl.start_segment(cmd)
        rep = ctrl.observe(frame_of(wire.lab_points(), rng))
        while rep.wants_more:
            if rep.extra_pinch:
                wire.pinch()
                ctrl.add_pinch()
            else:
                wire.trim(rep.trim_roll_rad, ctrl.options.trim_theta_rad / ctrl.prior_mean)
                ctrl.add_trim(rep.trim_roll_rad)
            rep = ctrl.observe(frame_of(wire.lab_points(), rng))
        ctrl.finish_segment()
    return bent


def _scatter_wire(seed):
    model = ExecutionModel("scatter", pinch_theta_sigma_rad=1.0 * DEG,
                           roll_sigma_rad=3 * DEG)
    return SimWire(model, 7.263 * DEG, WireDraws.draw(10, 5, np.random.default_rng(seed),
                                                      trims=7))


@pytest.mark.parametrize("mode", ["3d", "plane"])
def test_a_camera_whose_scale_is_5_percent_off_stops_the_loop_by_the_third_bend(mode):
    cmds = paper_shape("C")
    cal = Calibration(6.89 * DEG, theta_std_rad=0.6 * DEG)
    for seed in range(3):
        def scaled(pts, rng):
            m = simulate_measurement(pts, 0.05, mode, rng)
            return Measurement(m.segments_bent, 1.05 * m.points_mm, 0.05, mode)

        ctrl = ClosedLoopController(predict_shape(cmds, cal), cmds, cal,
                                    HardwareLimits(max_pinches=4),
                                    ClosedLoopOptions(trim_theta_rad=1.42 * DEG))
        wire = _scatter_wire(seed)
        with pytest.raises(ValueError, match=r"longer than its known segment lengths.* the "
                                             r"camera's scale \(mm per pixel\) is off"):
            _drive(ctrl, wire, scaled, np.random.default_rng(seed + 10))
        assert ctrl.k <= 2 and wire.segment <= 2  # no bend after the third segment's
        # the same wire and camera noise, correctly scaled: the loop finishes
        ctrl = ClosedLoopController(predict_shape(cmds, cal), cmds, cal,
                                    HardwareLimits(max_pinches=4),
                                    ClosedLoopOptions(trim_theta_rad=1.42 * DEG))
        bent = _drive(ctrl, _scatter_wire(seed),
                      lambda pts, rng: simulate_measurement(pts, 0.05, mode, rng),
                      np.random.default_rng(seed + 10))
        assert bent == list(range(1, 11))


@pytest.mark.parametrize(("camera_sigma", "stated", "message"), [
    (None, 50.0, r"states sigma_mm = 50 mm, more than one full pinch moves a joint of this "
                 r"wire \(0.241 mm\)"),  # 6.89 deg x the mean feed of 2 mm
    (0.05, 50.0, r"states sigma_mm = 50 mm, outside the plausible 0.01-0.25 mm"),
    (0.05, 0.005, r"states sigma_mm = 0.005 mm, outside the plausible 0.01-0.25 mm"),
])
def test_a_frame_stating_an_implausible_noise_is_refused_before_it_is_used(
        camera_sigma, stated, message):
    cmds = paper_shape("C")
    cal = Calibration(6.89 * DEG, theta_std_rad=0.6 * DEG)
    ctrl = ClosedLoopController(predict_shape(cmds, cal), cmds, cal,
                                HardwareLimits(max_pinches=4),
                                ClosedLoopOptions(camera_sigma_mm=camera_sigma))
    wire = _scatter_wire(0)
    cmd = ctrl.propose_segment()
    wire.feed(cmd.feed_mm)
    wire.roll_to(cmd.roll_rad)
    for _ in range(cmd.count):
        wire.pinch()
    ctrl.start_segment(cmd)
    rng = np.random.default_rng(1)
    frame = simulate_measurement(wire.lab_points(), 0.05, "3d", rng)
    bad = Measurement(frame.segments_bent, frame.points_mm, stated)
    with pytest.raises(ValueError, match=message):
        ctrl.observe(bad)
    # nothing of it was used: the frame retaken with its true noise is accepted
    assert ctrl.frames == [] and ctrl.awaiting_frame
    rep = ctrl.observe(frame)
    assert rep.segment == 1 and len(ctrl.frames) == 1


# ------------------------------------------------------------------ no-harm gate -
def _rms_3d(shape, target):
    return float(np.sqrt(np.mean(np.sum((shape[1:] - target[1:]) ** 2, axis=1))))


@pytest.mark.parametrize(("shape", "target_scale"), [
    ("C", 1.0), ("S", 1.0), ("Angled", 1.0), ("Hook", 1.0), ("C", 1.04), ("Hook", 1.04)])
def test_on_an_exact_wire_the_closed_loop_is_no_worse_than_open_loop(shape, target_scale):
    # no execution error at all: the open loop gives the plan's own error (0 for a target
    # the plan reaches, > 0 for the shape at a 4 % larger bend per pinch); the camera's
    # 0.05 mm noise alone must not make the loop act so that the tip ends worse (before
    # the gate it ended 0.03-0.09 mm worse, RMS)
    theta = 6.89 * DEG
    cmds = paper_shape(shape)
    cal = Calibration(theta, theta_std_rad=0.6 * DEG)
    target = predict_shape(cmds, Calibration(target_scale * theta))
    for seed in range(2):
        rng = np.random.default_rng(seed)
        draws = WireDraws.draw(10, 5, rng, trims=7)
        model = ExecutionModel("exact")
        open_rms = _rms_3d(execute_open_loop(SimWire(model, theta, draws), cmds), target)
        ctrl = ClosedLoopController(target, cmds, cal, HardwareLimits(max_pinches=4),
                                    ClosedLoopOptions(trim_theta_rad=1.42 * DEG))
        closed = run_closed_loop(SimWire(model, theta, draws), ctrl, 0.05, "3d", rng)
        assert _rms_3d(closed, target) <= open_rms + 0.005, (seed, open_rms)


def test_the_simulated_trim_has_a_model_of_its_own():
    # a trim calibrated at 0.2 of a full pinch, on a wire of 7.26 deg per pinch with 2 deg
    # pinch scatter; the simulator's trim bends 1.2 x its calibrated bend with 0.25 of a
    # full pinch's scatter and 0.3 deg on top: mean 1.2 x 0.2 x 7.26 deg, sd
    # hypot(0.25 x 2, 0.3) deg, whatever the controller assumes
    model = ExecutionModel("trims", pinch_theta_sigma_rad=2 * DEG, trim_level_factor=1.2,
                           trim_scatter_share=0.25, trim_sigma_rad=0.3 * DEG)
    rng = np.random.default_rng(7)
    bends = []
    for _ in range(2000):
        wire = SimWire(model, 7.26 * DEG, WireDraws.draw(1, 1, rng, trims=1))
        wire.feed(2.0)
        wire.roll_to(0.0)
        wire.trim(0.0, 0.2)
        d = wire.lab_points()[1]
        bends.append(math.atan2(math.hypot(d[0], d[1]), d[2]))
    bends = np.degrees(bends)
    sd = math.hypot(0.25 * 2, 0.3)
    assert np.mean(bends) == pytest.approx(1.2 * 0.2 * 7.26, abs=3 * sd / math.sqrt(2000))
    assert np.std(bends) == pytest.approx(sd, rel=0.06)
    # the default is the controller's own assumption: the calibrated share of the bend,
    # the same share of the scatter
    assert ExecutionModel("d", pinch_theta_sigma_rad=2 * DEG).trim_bend_sd_rad(0.2) \
        == pytest.approx(0.4 * DEG)

"""Paper Table I by simulation: error measure, bias-only table, wire sigma, CRN fit.

Expected values come from hand-derived cases, the polygon's closed form, finite
differences of the chord equation, the chi-square distribution's closed form for two
degrees of freedom, and plancore.execution.execute (the step-by-step process), never
from this package's own output.
"""

from __future__ import annotations

import math
import pickle
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from plancore import TipplanError, paper_shape, shape_errors
from plancore.calibration import solve_chord
from plancore.execution import ExecutionNoise, execute
from plancore.paper_validation import (
    PAPER_THETA_RAD,
    TABLE_SHAPES,
    StandardDraws,
    bias_only_table,
    camera_plane_errors,
    chain_points_batch,
    chord_derivative,
    chord_implied_wire_sigma,
    chord_root_theta_rad,
    fit_execution_noise,
    format_table_i,
    joint_errors,
    make_tasks,
    paper_table_i,
    realise,
    run_shape_task,
    simulate_table,
)
from plancore.types import Calibration

L, N = 2.0, 10
THETA_TRUE = solve_chord(18.7, N, L)


# --- the paper's numbers ------------------------------------------------------------

def test_paper_table_numbers_and_overall_mean():
    t = paper_table_i()
    assert t.shapes == ("C", "S", "Angled", "Hook")
    assert t.rows["S"] == (0.33, 1.68, 0.70)
    assert t.rows["Hook"] == (0.15, 1.37, 0.59)
    # the printed 0.56 is the mean of the four row means, rounded to 0.01 mm
    assert abs(np.mean([r[2] for r in t.rows.values()]) - t.overall_mean) < 0.005
    assert "Table I" in t.source
    assert t.vector().shape == (12,)
    assert t.labels()[:3] == ["C.min", "C.max", "C.mean"]


# --- the error measure --------------------------------------------------------------

def test_camera_plane_errors_hand_derived():
    pred = np.array([[0, 0, 0], [0, 0, 2], [0, -0.5, 3.9], [0, -1.2, 5.8]], float)
    offsets = np.array([[3.0, 4.0, 0.0],    # x is along the line of sight: e = 4
                        [5.0, 3.0, 4.0],    # e = 5
                        [-1.0, 0.0, -0.5]])  # e = 0.5
    meas = pred.copy()
    meas[1:] += offsets
    e = camera_plane_errors(pred, meas)
    np.testing.assert_allclose(e.per_point, [4.0, 5.0, 0.5], atol=1e-15)
    assert (e.min, e.max) == (0.5, 5.0)
    assert e.mean == pytest.approx(9.5 / 3, abs=1e-15)
    assert e.rms == pytest.approx(math.sqrt((16 + 25 + 0.25) / 3), abs=1e-15)
    # looking along z instead: the x-y plane
    ez = camera_plane_errors(pred, meas, normal=[0, 0, 3.0])
    np.testing.assert_allclose(ez.per_point, [5.0, math.sqrt(34), 1.0], atol=1e-14)
    # the project's general metric agrees (independent code path)
    ref = shape_errors(pred, meas, plane_normal=np.array([1.0, 0, 0]))
    np.testing.assert_allclose(ref.per_point, e.per_point, atol=1e-14)


def test_camera_plane_errors_rejects_bad_input():
    pred = np.zeros((4, 3))
    with pytest.raises(TipplanError, match="measured"):
        camera_plane_errors(pred, np.zeros((5, 3)))
    with pytest.raises(TipplanError, match="zero vector"):
        camera_plane_errors(pred, pred, normal=[0, 0, 0])


@given(arrays(float, (6, 3), elements=st.floats(-20, 20)),
       arrays(float, (6, 3), elements=st.floats(-3, 3)))
def test_camera_errors_never_exceed_3d_and_ignore_line_of_sight(pred, offset):
    meas = pred + offset
    cam = joint_errors(pred, meas)
    full = np.linalg.norm(offset[1:], axis=1)
    assert np.all(cam <= full + 1e-12)
    shifted = meas.copy()
    shifted[:, 0] += 7.0  # moving along the line of sight changes nothing
    np.testing.assert_allclose(joint_errors(pred, shifted), cam, atol=1e-12)


# --- the batched execution against plancore.execution.execute -----------------------

def _execute_draw_layout(commands, n_wires, seed):
    """StandardDraws filled with the normals in the order execute() consumes them."""
    n = commands.n
    m = max(max(commands.counts), 1)
    wire, feed, roll = np.zeros(n_wires), np.zeros((n_wires, n)), np.zeros((n_wires, n))
    pinch = np.zeros((n_wires, n, m))
    for i in range(n_wires):
        rng = np.random.default_rng([seed, i])
        wire[i] = rng.standard_normal()
        for k in range(n):
            feed[i, k] = rng.standard_normal()
            roll[i, k] = rng.standard_normal()
            for j in range(commands.counts[k]):
                pinch[i, k, j] = rng.standard_normal()
    return StandardDraws(wire, pinch, roll, feed, np.zeros((n_wires, n, 3)))


@pytest.mark.parametrize("name", ["C", "S", "Hook", "Helix"])
def test_batched_execution_equals_step_by_step_process(name):
    commands = paper_shape(name, n=N, pinches=2 if name == "Hook" else 1)
    noise = ExecutionNoise(wire_theta_sigma_rad=0.01, pinch_theta_sigma_rad=0.02,
                           roll_sigma_rad=0.2, feed_sigma_mm=0.1)
    cal = Calibration(PAPER_THETA_RAD)
    draws = _execute_draw_layout(commands, 4, seed=11)
    rolls, bends, feeds = realise(commands, THETA_TRUE, noise, draws)
    points = chain_points_batch(rolls, bends, feeds)
    for i in range(4):
        ex = execute(commands, cal, noise, np.random.default_rng([11, i]),
                     true_theta_per_pinch_rad=THETA_TRUE)
        np.testing.assert_allclose(rolls[i], ex.rolls_rad, atol=1e-15)
        np.testing.assert_allclose(bends[i], ex.bends_rad, atol=1e-15)
        np.testing.assert_allclose(feeds[i], ex.feeds_mm, atol=1e-15)
        np.testing.assert_allclose(points[i], ex.points, atol=1e-12)


# --- zero noise, bias only ----------------------------------------------------------

@pytest.mark.parametrize("theta_deg", [6.89, 7.263])
def test_zero_noise_and_exact_plan_gives_zero_error(theta_deg):
    theta = math.radians(theta_deg)
    table = simulate_table(ExecutionNoise(), rng=np.random.default_rng(3), n_wires=8,
                           plan_theta_rad=theta, true_theta_rad=theta,
                           shapes=("C", "S", "Angled", "Hook", "Helix"))
    for stats in table.stats.values():
        assert np.max(stats.joint_errors) < 1e-12
        assert np.max(stats.joint_errors_3d) < 1e-12


def _polygon_joints(theta, n, l):
    """Joints of the planar C by hand: the chord of j segments, at angle (j+1) theta/2.

    Segment j from the base points at j theta from +z, towards -y; summing the
    directions gives the chord l sin(j theta/2)/sin(theta/2) at the mean angle.
    """
    j = np.arange(1, n + 1)
    r = l * np.sin(j * theta / 2) / math.sin(theta / 2)
    a = (j + 1) * theta / 2
    return np.column_stack([np.zeros(n), -r * np.sin(a), r * np.cos(a)])


def test_bias_only_table_matches_polygon_closed_form_for_c():
    table = bias_only_table(plan_theta_rad=math.radians(6.89), shapes=("C",))
    e_hand = np.linalg.norm(_polygon_joints(THETA_TRUE, N, L)
                            - _polygon_joints(math.radians(6.89), N, L), axis=1)
    stats = table.stats["C"]
    np.testing.assert_allclose(stats.joint_errors[0], e_hand, atol=1e-12)
    row = table.expected_table().rows["C"]
    np.testing.assert_allclose(row, [e_hand.min(), e_hand.max(), e_hand.mean()], atol=1e-12)
    # the tip's error is the distance between the two polygons' end points (chords)
    c_true, c_plan = (L * math.sin(N * t / 2) / math.sin(t / 2)
                      for t in (THETA_TRUE, math.radians(6.89)))
    half = (N + 1) * (THETA_TRUE - math.radians(6.89)) / 2
    tip = math.sqrt(c_true**2 + c_plan**2 - 2 * c_true * c_plan * math.cos(half))
    assert row[1] == pytest.approx(tip, abs=1e-12)


def test_bias_only_angled_has_zero_error_on_the_straight_part():
    stats = bias_only_table().stats["Angled"]
    straight = N - N // 2  # proximal joints p_n .. p_(n/2+1) sit on the unbent shaft
    assert np.max(stats.joint_errors[0, :straight]) == 0.0
    assert stats.joint_errors[0, -1] > 0.1


# --- the chord-implied wire sigma ---------------------------------------------------

def test_wire_sigma_is_chord_slope_times_spread():
    ws = chord_implied_wire_sigma(18.7, 0.21, n_trials=3)
    h = 1e-4
    fd = (solve_chord(18.7 + h, N, L) - solve_chord(18.7 - h, N, L)) / (2 * h)
    assert ws.dtheta_dchord_rad_per_mm == pytest.approx(fd, rel=1e-7)
    assert ws.sigma_rad == pytest.approx(abs(fd) * 0.21, rel=1e-7)
    assert ws.theta_rad == pytest.approx(THETA_TRUE, abs=1e-14)
    # model.md: chord -/+ sigma map to 7.84 and 6.64 deg; the linear sigma is about half
    assert math.degrees(ws.sigma_rad) == pytest.approx((7.84 - 6.64) / 2, abs=0.02)
    # chi-square with 2 dof is exponential: quantiles -2 ln(1 - p), closed form
    lo = ws.sigma_rad * math.sqrt(2 / (-2 * math.log(0.025)))
    hi = ws.sigma_rad * math.sqrt(2 / (-2 * math.log(0.975)))
    np.testing.assert_allclose(ws.sigma_ci95_rad, (lo, hi), rtol=1e-9)


@given(st.floats(0.01, 0.6), st.integers(2, 20))
def test_chord_derivative_matches_finite_difference(theta, n):
    theta = min(theta, 2 * math.pi / n - 0.01)
    h = 1e-6
    chord = [L * math.sin(n * t / 2) / math.sin(t / 2) for t in (theta - h, theta + h)]
    assert chord_derivative(theta, n, L) == pytest.approx((chord[1] - chord[0]) / (2 * h),
                                                          rel=1e-6, abs=1e-7)


# --- runs: reproducible, order-free, picklable --------------------------------------

def test_shapes_are_independent_of_the_run_composition_and_pool():
    noise = ExecutionNoise(wire_theta_sigma_rad=0.01, pinch_theta_sigma_rad=0.01)
    full = simulate_table(noise, rng=np.random.default_rng(9), n_wires=50)
    only_s = simulate_table(noise, rng=np.random.default_rng(9), n_wires=50, shapes=["s"])
    np.testing.assert_array_equal(only_s.stats["S"].joint_errors,
                                  full.stats["S"].joint_errors)
    calls = []
    with ProcessPoolExecutor(max_workers=2) as pool:
        pooled = simulate_table(noise, rng=np.random.default_rng(9), n_wires=50,
                                map_fn=pool.map, progress=calls.append)
    assert calls == [1, 1, 1, 1]
    for s in TABLE_SHAPES:
        np.testing.assert_array_equal(pooled.stats[s].joint_errors, full.stats[s].joint_errors)
    task = make_tasks(noise, shapes=["Hook"], plan_theta_rad=PAPER_THETA_RAD,
                      true_theta_rad=THETA_TRUE, n_wires=5, entropy=1)[0]
    again = run_shape_task(pickle.loads(pickle.dumps(task)))
    np.testing.assert_array_equal(again.joint_errors, run_shape_task(task).joint_errors)


def test_bad_requests_are_user_errors():
    with pytest.raises(TipplanError, match="shape"):
        simulate_table(ExecutionNoise(), rng=np.random.default_rng(0), shapes=["Zigzag"])
    with pytest.raises(TipplanError, match="Generator"):
        simulate_table(ExecutionNoise(), rng=0)
    with pytest.raises(TipplanError, match="one or two"):
        fit_execution_noise(rng=np.random.default_rng(0),
                            parameters=["pinch_theta_sigma_rad", "roll_sigma_rad",
                                        "wire_theta_sigma_rad"])


# --- the fit ------------------------------------------------------------------------

def _synthetic_target(noise, seed, n_wires):
    return simulate_table(noise, rng=np.random.default_rng(seed), n_wires=n_wires,
                          true_theta_rad=THETA_TRUE).expected_table()


def test_fit_recovers_known_sigmas_on_its_own_draws():
    # same seed -> same draws: the objective is exactly zero at the truth, so a working
    # fit must land there (roll scatter is weakly identified, hence its wider tolerance)
    wire = chord_implied_wire_sigma().sigma_rad
    truth = ExecutionNoise(wire_theta_sigma_rad=wire, pinch_theta_sigma_rad=math.radians(0.8),
                           roll_sigma_rad=math.radians(25.0), feed_sigma_mm=0.003)
    target = _synthetic_target(truth, seed=21, n_wires=300)
    fit = fit_execution_noise(target, rng=np.random.default_rng(21), n_wires=300,
                              grid_points=6)
    assert fit.residual_rms_mm < 2e-3
    assert math.degrees(fit.noise.pinch_theta_sigma_rad) == pytest.approx(0.8, abs=0.03)
    assert math.degrees(fit.noise.roll_sigma_rad) == pytest.approx(25.0, abs=2.0)
    assert fit.noise.wire_theta_sigma_rad == wire
    d = fit.to_dict()
    assert set(d["fitted"]) == {"pinch_theta_sigma_rad", "roll_sigma_rad"}
    assert len(d["residuals_mm"]) == 12


def test_fit_recovers_pinch_sigma_from_independent_draws():
    # target from 4000 wires, fit on 1500 other wires: Monte Carlo error of the expected
    # statistics is ~0.01 mm; the tip error grows ~0.35 mm per deg of pinch scatter,
    # so 0.15 deg is several standard errors
    truth = ExecutionNoise(wire_theta_sigma_rad=math.radians(0.3),
                           pinch_theta_sigma_rad=math.radians(1.2), feed_sigma_mm=0.003)
    target = _synthetic_target(truth, seed=5, n_wires=4000)
    fit = fit_execution_noise(target, rng=np.random.default_rng(6), n_wires=1500,
                              parameters=["pinch_theta_sigma_rad"],
                              wire_theta_sigma_rad=math.radians(0.3), grid_points=7)
    assert math.degrees(fit.noise.pinch_theta_sigma_rad) == pytest.approx(1.2, abs=0.15)
    assert fit.residual_rms_mm < 0.03


def test_fit_to_paper_reports_parameters_and_the_finding_fields():
    fit = fit_execution_noise(rng=np.random.default_rng(1), n_wires=200, grid_points=4)
    assert fit.target.rows == paper_table_i().rows
    assert fit.residuals_mm.shape == (12,)
    assert fit.residual_rms_mm == pytest.approx(math.sqrt(np.mean(fit.residuals_mm**2)))
    assert 0 <= fit.noise.pinch_theta_sigma_rad <= math.radians(3.0)
    order = fit.table.ordering()
    assert set(order["expected"]) >= {"C_lowest_mean", "S_highest_max"}
    assert 0 <= order["probability_one_wire_per_shape"]["all_three"] <= 1
    assert chord_root_theta_rad() == pytest.approx(THETA_TRUE, abs=1e-15)


# --- report text, figures, import hygiene -------------------------------------------

def test_table_text_has_the_papers_format():
    bias = bias_only_table()
    text = format_table_i([("Paper", paper_table_i()), ("Bias", bias)],
                          reference=paper_table_i())
    rows = {line.split("|")[0].strip(): line for line in text.splitlines()}
    assert "0.04-0.52   0.33" in rows["C"]
    assert "0.33-1.68   0.70" in rows["S"]
    assert "0.56" in rows["Average"]
    # the bias-only C row by hand (polygon closed form), printed to 0.01 mm
    e = np.linalg.norm(_polygon_joints(THETA_TRUE, N, L)
                       - _polygon_joints(math.radians(6.89), N, L), axis=1)
    assert f"{e.min():4.2f}-{e.max():4.2f}   {e.mean():4.2f}" in rows["C"]
    rms = math.sqrt(np.mean((bias.vector() - paper_table_i().vector()) ** 2))
    assert f"{rms:4.2f}" in rows["vs ref"].split("|")[2]


def test_figures_are_written_as_png(tmp_path):
    from plancore.plots import plot_centerlines, plot_segment_errors

    table = simulate_table(ExecutionNoise(wire_theta_sigma_rad=0.01), n_wires=20,
                           rng=np.random.default_rng(4))
    for path in (plot_centerlines(table, tmp_path / "c.png"),
                 plot_segment_errors(table, tmp_path / "e.png", reference=paper_table_i(),
                                     bias_only=bias_only_table())):
        head = path.read_bytes()[:24]
        assert head[:8] == b"\x89PNG\r\n\x1a\n"
        width, height = int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")
        assert width > 800 and height > 600


def test_core_math_does_not_import_matplotlib():
    import subprocess
    import sys

    code = ("import sys, plancore.paper_validation as p; "
            "p.bias_only_table(); print('matplotlib' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "False"

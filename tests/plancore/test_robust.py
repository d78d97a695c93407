"""The executed result (Monte Carlo under the execution noise) and the robust choice.

Reference values come from closed forms (one bent segment under roll or bend scatter, a
wire in a straight tube), from the step-by-step process simulation (an implementation
independent of the batch chain formula) and from the paper fit re-run.
"""

from __future__ import annotations

import math
from dataclasses import replace
from statistics import NormalDist

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from plancore import Calibration, CommandSequence, HardwareLimits, InvalidValueError
from plancore.execution import TABLE_I_NOISE, ExecutionNoise, execute
from plancore.kinematics import forward_points
from plancore.planner import Lumen, plan_tip
from plancore.planner._align import rz
from plancore.planner._alternatives import Alternative
from plancore.robust import (
    CandidateScore,
    ExecutedStats,
    alternative_plan,
    choose_robust,
    pick,
    simulate_executed,
    standard_draws,
    summary_lines,
    wilson_interval,
)

CAL = Calibration.from_degrees(7.263)
LIMITS = HardwareLimits(max_pinches=4)


def _one_segment(counts: int, roll_rad: float = 0.3, feed_mm: float = 4.0) -> CommandSequence:
    return CommandSequence((roll_rad,), (counts,), (feed_mm,))


def _target(commands: CommandSequence) -> np.ndarray:
    return forward_points(np.array(commands.rolls_rad),
                          np.asarray(commands.counts, dtype=float) * CAL.theta_per_pinch_rad,
                          np.array(commands.feeds_mm))


@pytest.fixture(scope="module")
def bent_target() -> np.ndarray:
    """A gentle 3D bend from the base (+z shaft), 12 mm: no plan fits it exactly."""
    s = np.linspace(0.0, 12.0, 60)
    return np.column_stack([0.02 * s ** 2, 0.004 * s ** 3 / 3, s])


@pytest.fixture(scope="module")
def tube() -> Lumen:
    """A straight tube of radius 1.2 mm along +z around the target's base."""
    line = np.column_stack([np.zeros(30), np.zeros(30), np.linspace(-3.0, 16.0, 30)])
    return Lumen(line, np.full(30, 1.2), wire_radius_mm=0.32, margin_mm=0.05)


# ------------------------------------------------------------------ the noise model --
def test_table_i_noise_is_the_bench_fit():
    """TABLE_I_NOISE is what the benches fit (seed 0, 1000 wires): one source of truth."""
    from plancore.paper_validation import fit_execution_noise, paper_table_i

    fit = fit_execution_noise(paper_table_i(), rng=np.random.default_rng(0), n_wires=1000)
    for name, value in TABLE_I_NOISE.to_dict().items():
        assert getattr(fit.noise, name) == pytest.approx(value, rel=1e-6), name


# ------------------------------------------------------------------- Monte Carlo ----
def test_monte_carlo_is_reproducible_for_a_seed():
    cmd = CommandSequence((0.0, 0.5, -0.4), (2, 1, 3), (2.0, 2.0, 2.0))
    target = _target(cmd)

    def run(seed: int) -> ExecutedStats:
        draws = standard_draws(cmd.n, 4, 64, np.random.default_rng(seed))
        return simulate_executed(cmd, CAL.theta_per_pinch_rad, TABLE_I_NOISE, draws, target)

    a, b, c = run(7), run(7), run(8)
    np.testing.assert_array_equal(a.rms_mm, b.rms_mm)
    np.testing.assert_array_equal(a.tip_mm, b.tip_mm)
    assert not np.array_equal(a.rms_mm, c.rms_mm)


def test_zero_noise_executes_the_nominal_plan(bent_target):
    """No noise: every executed wire has the plan's RMS, and the shape is the one the
    step-by-step process simulation gives (independent of the batch chain formula)."""
    plan = plan_tip(bent_target, calibration=CAL, limits=LIMITS, segment_length_mm=2.0)
    draws = standard_draws(plan.n, 4, 16, np.random.default_rng(1))
    stats = simulate_executed(plan.commands, CAL.theta_per_pinch_rad, ExecutionNoise(), draws,
                              plan.target_points_mm)
    process = execute(plan.commands, CAL, ExecutionNoise(), np.random.default_rng(0)).points
    e = np.linalg.norm(process[1:] - plan.target_points_mm[1:], axis=1)
    independent_rms = math.sqrt(float(np.mean(e ** 2)))
    np.testing.assert_allclose(stats.rms_mm, independent_rms, rtol=0, atol=1e-9)
    assert plan.rms_mm == pytest.approx(independent_rms, abs=1e-9)


N_CLOSED_FORM = 20_000


def _check_mean(x: np.ndarray, expected: float, variance: float) -> None:
    """Monte Carlo mean within 4 standard errors of the closed form."""
    se = math.sqrt(variance / x.size)
    assert abs(float(np.mean(x)) - expected) < 4 * se, (float(np.mean(x)), expected, se)


def test_roll_scatter_of_one_bent_segment_matches_the_closed_form():
    """One segment of length L bent by theta, roll phi + sigma z: the tip moves on a
    circle of radius L sin(theta), so |dp|^2 = 2 L^2 sin^2(theta) (1 - cos(sigma z)) with
    E = 2 L^2 sin^2(theta) (1 - exp(-sigma^2 / 2)) and
    Var = (2 L^2 sin^2 theta)^2 ((1 + exp(-2 sigma^2)) / 2 - exp(-sigma^2))."""
    cmd = _one_segment(3)
    sigma, length = 0.3, 4.0
    theta = 3 * CAL.theta_per_pinch_rad
    draws = standard_draws(1, 4, N_CLOSED_FORM, np.random.default_rng(2))
    stats = simulate_executed(cmd, CAL.theta_per_pinch_rad, ExecutionNoise(roll_sigma_rad=sigma),
                              draws, _target(cmd))
    scale = 2 * length ** 2 * math.sin(theta) ** 2
    expected = scale * (1 - math.exp(-sigma ** 2 / 2))
    var = scale ** 2 * ((1 + math.exp(-2 * sigma ** 2)) / 2 - math.exp(-sigma ** 2))
    _check_mean(stats.tip_mm ** 2, expected, var)
    np.testing.assert_allclose(stats.rms_mm, stats.tip_mm)  # one joint: RMS = tip error


def test_bend_scatter_of_one_segment_matches_the_closed_form():
    """Wire and pinch scatter: the bend is m theta_w + sigma_p (sum of m draws), so its
    error is normal with s^2 = m^2 sigma_w^2 + m sigma_p^2 and |dp|^2 = 2 L^2 (1 - cos d):
    E = 2 L^2 (1 - exp(-s^2 / 2))."""
    m, length = 3, 4.0
    cmd = _one_segment(m)
    noise = ExecutionNoise(wire_theta_sigma_rad=0.02, pinch_theta_sigma_rad=0.05)
    s2 = m ** 2 * 0.02 ** 2 + m * 0.05 ** 2
    draws = standard_draws(1, 4, N_CLOSED_FORM, np.random.default_rng(3))
    stats = simulate_executed(cmd, CAL.theta_per_pinch_rad, noise, draws, _target(cmd))
    scale = 2 * length ** 2
    expected = scale * (1 - math.exp(-s2 / 2))
    var = scale ** 2 * ((1 + math.exp(-2 * s2)) / 2 - math.exp(-s2))
    _check_mean(stats.tip_mm ** 2, expected, var)


def test_contact_probability_in_a_straight_tube_matches_the_closed_form():
    """A segment bent by Theta ~ N(theta0, s^2) from the axis of a straight tube of radius
    R: its farthest point, the tip, is L sin(Theta) from the axis, so the wire touches
    (clearance R - L sin Theta - r_w < 0) with P = 1 - Phi((asin((R - r_w) / L) - theta0) / s);
    without noise the clearance is R - L sin(theta0) - r_w."""
    m, length, radius, r_w = 2, 4.0, 1.4, 0.32
    cmd = _one_segment(m, roll_rad=0.7, feed_mm=length)
    line = np.column_stack([np.zeros(20), np.zeros(20), np.linspace(-2.0, 8.0, 20)])
    lumen = Lumen(line, np.full(20, radius), wire_radius_mm=r_w, margin_mm=0.05)
    theta0 = m * CAL.theta_per_pinch_rad
    draws = standard_draws(1, 4, 4000, np.random.default_rng(4))
    exact = simulate_executed(cmd, CAL.theta_per_pinch_rad, ExecutionNoise(), draws,
                              _target(cmd), lumen_plan=lumen)
    np.testing.assert_allclose(exact.min_clearance_mm, radius - length * math.sin(theta0) - r_w,
                               atol=1e-9)
    assert exact.contact_probability == 0.0
    s = 0.08
    noisy = simulate_executed(cmd, CAL.theta_per_pinch_rad,
                              ExecutionNoise(wire_theta_sigma_rad=s / m, roll_sigma_rad=0.5),
                              draws, _target(cmd), lumen_plan=lumen)
    p = 1 - NormalDist().cdf((math.asin((radius - r_w) / length) - theta0) / s)
    assert 0.1 < p < 0.9
    assert abs(noisy.contact_probability - p) < 4 * math.sqrt(p * (1 - p) / 4000)


def test_wilson_interval_known_values():
    # 0 of n: upper bound z^2 / (n + z^2)
    z2 = 1.959963984540054 ** 2
    lo, hi = wilson_interval(0, 200)
    assert lo == 0.0 and hi == pytest.approx(z2 / (200 + z2), rel=1e-12)
    lo, hi = wilson_interval(200, 200)
    assert hi == 1.0 and lo == pytest.approx(200 / (200 + z2), rel=1e-12)
    lo, hi = wilson_interval(50, 100)  # symmetric about 1/2
    assert lo + hi == pytest.approx(1.0, abs=1e-12) and lo < 0.5 < hi


def test_samples_and_seed_are_checked(bent_target):
    with pytest.raises(InvalidValueError, match="samples"):
        standard_draws(1, 4, 0, np.random.default_rng(0))
    plan = plan_tip(bent_target, calibration=CAL, limits=LIMITS, segment_length_mm=2.0)
    with pytest.raises(InvalidValueError, match="seed"):
        choose_robust(plan, noise=TABLE_I_NOISE, seed=-1)


# ------------------------------------------------------------------ the choice ------
def _stats(rms: np.ndarray, clear: np.ndarray) -> ExecutedStats:
    return ExecutedStats(rms, rms, rms, clear, None, None, 0.05)


def _score(label: str, rms: np.ndarray, clear: np.ndarray, model_clear: float = 0.2
           ) -> CandidateScore:
    return CandidateScore(label, _one_segment(1), 0.1, model_clear, _stats(rms, clear))


def test_the_choice_on_a_constructed_case():
    """Nominal: 60 of 200 wires touch. A: 20 touch (a subset of those), RMS 5 % higher:
    chosen. B: none touch but RMS 20 % higher; C: lower RMS, more contacts; D: no
    contact but its model shape leaves the margin: none of B, C, D may be chosen."""
    rng = np.random.default_rng(5)
    rms = 1.0 + 0.1 * rng.standard_normal(200)
    touch = np.zeros(200, dtype=bool)
    touch[:60] = True
    clear_nom = np.where(touch, -0.5, 0.5)
    clear_a = np.where(np.arange(200) < 20, -0.5, 0.5)
    nominal = _score("nominal", rms, clear_nom)
    a = _score("runner-up 1", rms * 1.05, clear_a)
    b = _score("runner-up 2", rms * 1.2, np.full(200, 0.5))
    c = _score("runner-up 3", rms * 0.8, np.where(np.arange(200) < 80, -0.5, 0.5))
    d = _score("runner-up 4", rms, np.full(200, 0.5), model_clear=0.01)
    ranked = pick([nominal, b, c, d, a])
    assert ranked[0].label == "runner-up 1"
    assert {sc.label: sc.eligible for sc in ranked} == {
        "nominal": True, "runner-up 1": True, "runner-up 2": False, "runner-up 3": False,
        "runner-up 4": False}
    # a runner-up whose wires were not simulated against the wall (cut by a guard) never
    # wins, however low its RMS
    unsimulated = CandidateScore("runner-up 1", _one_segment(1), 0.1, 0.2,
                                 ExecutedStats(rms * 0.5, rms, rms))
    assert pick([nominal, unsimulated])[0].label == "nominal"
    # the same runner-up without the nominal plan's excess contacts: noise, not better
    ranked = pick([nominal, _score("runner-up 1", rms * 1.05, clear_nom)])
    assert ranked[0].label == "nominal"


@given(st.integers(min_value=0, max_value=2**32 - 1), st.integers(min_value=1, max_value=6))
def test_the_choice_never_touches_more_or_costs_more_than_allowed(seed, k):
    rng = np.random.default_rng(seed)
    n = 50
    scores = []
    for i in range(k + 1):
        rms = np.abs(1.0 + rng.normal(0, 0.3, n) + rng.normal(0, 0.2))
        clear = rng.normal(rng.uniform(-0.5, 0.5), 0.5, n)
        scores.append(_score("nominal" if i == 0 else f"runner-up {i}", rms, clear,
                             model_clear=float(rng.uniform(0.0, 0.3))))
    chosen = pick(scores)[0]
    nominal = scores[0].stats
    assert chosen.stats.contacts <= nominal.contacts
    assert chosen.stats.rms_mean_mm <= 1.1 * nominal.rms_mean_mm + 1e-12
    if chosen.label != "nominal":
        assert chosen.min_clearance_mm >= 0.05 - 1e-3


def test_robust_planning_end_to_end_on_a_tube(bent_target, tube):
    """The planner's own runners-up in a tube: the choice never touches more than the
    nominal plan on its wires, and the document carries both plans' numbers."""
    plan = plan_tip(bent_target, calibration=CAL, limits=LIMITS, segment_length_mm=2.0,
                    lumen=tube, free_feeds=True)
    assert plan.alternatives  # the search held runners-up
    out = choose_robust(plan, noise=TABLE_I_NOISE, lumen=tube, samples=100, seed=3)
    assert len(out.scores) == 1 + len(plan.alternatives)
    nominal = next(sc for sc in out.scores if sc.label == "nominal")
    assert out.scores[0].stats.contacts <= nominal.stats.contacts
    doc = out.document()
    assert doc["samples"] == 100 and doc["choice"]["mode"] == "robust"
    assert 0.0 <= doc["contact_probability"] <= 1.0
    lo, hi = doc["contact_probability_ci95"]
    assert lo <= doc["contact_probability"] <= hi
    assert any("--closed-loop" in line for line in summary_lines(doc))
    same = choose_robust(plan, noise=TABLE_I_NOISE, lumen=tube, samples=100, seed=3)
    for key in ("rms_mean_mm", "rms_p95_mm", "min_clearance_p5_mm", "contact_probability"):
        assert same.document()[key] == doc[key]


def test_a_runner_up_that_never_touches_replaces_the_nominal_plan(bent_target, tube):
    """A straight wire on the tube's axis never touches (no bend to scatter, feeds only
    along the axis); as a runner-up it must win against a nominal plan that touches, and
    its full result must be consistent: alignment, target, errors, clearance."""
    plan = plan_tip(bent_target, calibration=CAL, limits=LIMITS, segment_length_mm=2.0,
                    lumen=tube, free_feeds=True)
    g0 = plan.global_roll_rad
    straight = CommandSequence((0.0,) * plan.n, (0,) * plan.n, plan.feeds_mm)
    target_working = plan.target_points_mm @ rz(g0).T
    alt = Alternative(straight, 0.4, target_working, float("nan"))
    plan = replace(plan, alternatives=(alt,))
    out = choose_robust(plan, noise=TABLE_I_NOISE, lumen=tube, samples=200, seed=0,
                        rms_tolerance=100.0)
    assert out.nominal_stats.contacts > 20  # the constructed case: the nominal plan touches
    assert out.changed and out.plan.counts == (0,) * plan.n
    assert out.stats.contacts == 0 and out.stats.min_clearance_mm.min() == pytest.approx(
        1.2 - 0.32, abs=1e-6)
    doc = out.document()
    assert doc["nominal_plan"]["executed"]["contact_probability"] > doc["contact_probability"]
    # the runner-up's own plan frame maps its target back onto the input target
    chosen = alternative_plan(plan, alt, tube)
    back = chosen.alignment.to_input_frame(chosen.target_points_mm)
    np.testing.assert_allclose(back, plan.alignment.to_input_frame(plan.target_points_mm),
                               atol=1e-9)
    pred = chosen.alignment.to_input_frame(chosen.predicted_points_mm)
    np.testing.assert_allclose(pred[:, :2], 0.0, atol=1e-9)  # straight along the axis
    e = np.linalg.norm(chosen.predicted_points_mm[1:] - chosen.target_points_mm[1:], axis=1)
    assert chosen.rms_mm == pytest.approx(math.sqrt(float(np.mean(e ** 2))), abs=1e-12)
    assert chosen.lumen["min_clearance_mm"] == pytest.approx(1.2 - 0.32, abs=1e-6)
    assert chosen.global_roll_rad == pytest.approx(0.4)

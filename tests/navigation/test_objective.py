"""The navigation objective: a failing candidate is never chosen over a succeeding one, the
choice is deterministic for a seed, and the cheap screen ranks like the full model."""

from __future__ import annotations

import numpy as np
import pytest

from navigation import y_bifurcation
from navigation._objective import (
    SCREEN_PIECES,
    SCREEN_SETTINGS,
    Candidate,
    _sweep,
    candidates,
    choose_by_navigation,
)
from navigation._scene import shifted
from plancore import Calibration, CommandSequence, predict_shape
from plancore.execution import ExecutionNoise
from plancore.mechanics import WireMechanics

WIRE = WireMechanics(0.64, 20.0, 47.0, 1.0, 47.0 / 1.3, 1.0 / 1.3, 0.05, 5.0)
CAL = Calibration.from_degrees(7.263, method="manual")


def _cand(name: str, counts) -> Candidate:
    cmd = CommandSequence(np.zeros(10), np.asarray(counts), np.full(10, 2.0))
    return Candidate(name, cmd, predict_shape(cmd, CAL), 0.0, 0.0, "test")


@pytest.fixture(scope="module")
def y():
    return y_bifurcation("side")


def _choose(y, cands, seed):
    return choose_by_navigation(
        cands, screen_scene=shifted(y, 2.0), full_scene=shifted(y, 2.0),
        scene_factory=lambda d: shifted(y, 2.0 + d), calibration=CAL, mechanics=WIRE,
        noise=ExecutionNoise(pinch_theta_sigma_rad=0.01, roll_sigma_rad=0.05), seed=seed,
        screen_rolls=4, rolls=4, keep=1, robust_draws=2, jobs=1)


def test_a_failing_candidate_is_never_chosen_over_a_succeeding_one(y):
    # the first candidate plays the RMS-optimal plan: a straight wire never enters the
    # 60 deg side branch; the J does at the rolls that point it there
    straight = _cand("straight", np.zeros(10, int))
    j = _cand("J", [2, 2, 2, 0, 0, 0, 0, 0, 0, 0])
    choice = _choose(y, [straight, j], seed=3)
    assert choice.rms_optimal.success_rate == 0.0
    assert choice.chosen.candidate.name == "J"
    assert choice.chosen.success_rate > 0.0
    assert choice.advice["feasible"] and "enter the side" in choice.advice["instructions"]


def test_the_choice_is_deterministic_for_a_seed(y):
    cands = [_cand("straight", np.zeros(10, int)), _cand("J", [2, 2, 2] + [0] * 7),
             _cand("C", [1] * 10)]
    a, b = _choose(y, cands, seed=5), _choose(y, cands, seed=5)
    assert a.to_dict()["candidates"] == b.to_dict()["candidates"]
    assert a.chosen.candidate.name == b.chosen.candidate.name
    assert a.chosen.robust == b.chosen.robust


def test_the_cheap_screen_ranks_tips_as_the_full_model_does(y):
    # three tips whose torque windows differ: the screen's order is the full model's
    cands = [_cand("straight", np.zeros(10, int)), _cand("J", [2, 2, 2] + [0] * 7),
             _cand("soft C", [1, 1, 0, 0, 0, 0, 0, 0, 0, 0])]
    rolls = np.arange(6) * (2 * np.pi / 6)
    scene = shifted(y, 2.0)

    def fractions(settings, pieces):
        out = []
        for c in cands:
            runs = _sweep(scene, [c.points] * len(rolls), rolls, WIRE, settings, pieces, 1)
            out.append(np.mean([r.success for r in runs]))
        return np.array(out)

    cheap = fractions(SCREEN_SETTINGS, SCREEN_PIECES)
    full = fractions(None, {})
    assert list(np.argsort(-cheap, kind="stable")) == list(np.argsort(-full, kind="stable"))
    assert np.abs(cheap - full).max() <= 1 / 6 + 1e-9


def test_the_planners_runners_up_are_candidates_as_the_robot_makes_them():
    from plancore import HardwareLimits, Wire
    from plancore.planner._alternatives import Alternative

    wire, limits = Wire(), HardwareLimits(max_pinches=4)
    plan = _cand("plan", [0, 0, 0, 0, 0, 0, 0, 1, 1, 1])
    alt_cmd = CommandSequence(np.full(10, 0.3), np.array([0, 0, 0, 0, 0, 0, 1, 1, 1, 0]),
                              np.full(10, 2.0))
    alt = Alternative(alt_cmd, 0.7, np.zeros((11, 3)), 0.42)
    cands = candidates(plan.commands, plan.points, 0.1, 0.05, plan.points, wire, CAL, limits,
                       (alt,))
    assert [c.name for c in cands[:2]] == [
        "RMS-optimal plan", "planner runner-up 1 (counts 0 0 0 0 0 0 1 1 1 0)"]
    runner = cands[1]
    assert runner.nominal_roll_rad == 0.7 and runner.rms_mm == 0.42
    assert runner.commands is alt_cmd
    # its shape is the paper's forward model of its commands (what the robot bends)
    np.testing.assert_allclose(runner.points, predict_shape(alt_cmd, CAL), atol=1e-9)
    # then the helix family and the paper shapes at every pinch count, all shapeable
    assert {c.source for c in cands[2:]} == {"helix", "C", "S", "Angled", "Hook"}
    for c in cands:
        c.commands.check_limits(limits)

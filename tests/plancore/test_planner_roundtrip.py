"""Round trips: shapes the model can reach are recovered exactly, also under noise.

The targets are forward-model shapes of known commands (computed with
``plancore.forward_points``), so the expected counts are known independently of the
planner; rolls are compared modulo the global roll the planner reports.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from plancore import SHAPE_NAMES, Calibration, HardwareLimits, forward_points, paper_shape
from plancore.planner import Planner

THETA = math.radians(7.263)
CAL = Calibration(THETA)
N, M = 10, 3
STEP = 2 * math.pi / 9600  # 1.8 deg / 16 microsteps / 3:1 gear
CASES = 200


def _sequences(seed: int, on_grid: bool):
    rng = np.random.default_rng(seed)
    for _ in range(CASES):
        counts = rng.integers(0, M + 1, N)
        if on_grid:
            rolls = rng.integers(-4800, 4800, N) * STEP
        else:
            rolls = rng.uniform(-math.pi, math.pi, N)
        yield rolls, counts


def _check_roundtrip(plan, rolls, counts, target):
    assert plan.counts == tuple(int(c) for c in counts)
    assert plan.rms_mm <= 1e-6
    # rolls of bent segments equal the true ones up to the reported global roll
    bent = counts > 0
    diff = np.angle(np.exp(1j * (np.array(plan.rolls_rad) + plan.global_roll_rad - rolls)))
    np.testing.assert_allclose(diff[bent], 0.0, atol=1e-6)
    np.testing.assert_allclose(plan.target_points_mm @ _rz(plan.global_roll_rad).T,
                               target, atol=1e-9)


def _rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


@pytest.mark.parametrize("name", SHAPE_NAMES)
def test_paper_shapes_round_trip(name):
    cmd = paper_shape(name)
    target = forward_points(np.array(cmd.rolls_rad), np.array(cmd.counts) * THETA,
                            np.array(cmd.feeds_mm))
    plan = Planner(CAL, HardwareLimits(max_pinches=M)).plan(target)
    _check_roundtrip(plan, np.array(cmd.rolls_rad), np.array(cmd.counts), target)


@pytest.mark.parametrize("on_grid", [False, True], ids=["continuous", "roll-grid"])
def test_200_random_sequences_round_trip(on_grid):
    limits = HardwareLimits(max_pinches=M, roll_step_rad=STEP if on_grid else 0.0)
    planner = Planner(CAL, limits)
    failures = []
    for i, (rolls, counts) in enumerate(_sequences(11 if on_grid else 7, on_grid)):
        target = forward_points(rolls, counts * THETA, np.full(N, 2.0))
        plan = planner.plan(target)
        try:
            _check_roundtrip(plan, rolls, counts, target)
        except AssertionError as exc:
            failures.append((i, str(exc)[:200]))
        if on_grid:
            q = np.array(plan.rolls_rad) / STEP
            np.testing.assert_allclose(q, np.rint(q), atol=1e-9)
    assert not failures, f"{len(failures)} of {CASES} failed: {failures[:3]}"


def test_noise_of_20_micrometres_keeps_the_counts():
    planner = Planner(CAL, HardwareLimits(max_pinches=M))
    rng = np.random.default_rng(2024)
    same = 0
    for rolls, counts in _sequences(7, False):
        target = forward_points(rolls, counts * THETA, np.full(N, 2.0))
        noisy = target + np.vstack([np.zeros(3), rng.normal(0.0, 0.02, (N, 3))])
        plan = planner.plan(noisy)
        same += plan.counts == tuple(int(c) for c in counts)
    assert same >= 0.95 * CASES, f"same counts in {same} of {CASES}"

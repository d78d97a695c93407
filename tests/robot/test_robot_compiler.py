"""The compiler: the paper's six-step cycle, distal first, stable ids, rolls and their error."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import plancore
from robot import StepId, default_profile_text, parse_profile, plan_rolls

STEP_RAD = math.radians(1.8) / 16 / 3  # the default profile's nozzle microstep


def test_cycle_structure_by_hand(build, profile):
    cmds = plancore.CommandSequence((0.0, 0.5, 1.0), (1, 2, 0), (2.0, 2.0, 2.0))
    prog = build.program(cmds)
    ids = [(s.id.segment, s.id.step, s.id.pinch) for s in prog.steps]
    assert ids == [
        (1, 0, 0), (1, 1, 0), (1, 2, 0), (1, 3, 0), (1, 4, 1), (1, 5, 0), (1, 6, 0),
        (2, 1, 0), (2, 2, 0), (2, 3, 0), (2, 4, 1), (2, 4, 2), (2, 5, 0), (2, 6, 0),
        (3, 1, 0), (3, 2, 0),
    ]
    assert [s.ordinal for s in prog.steps] == list(range(len(ids)))
    assert prog.pinch_ids == (StepId(1, 4, 1), StepId(2, 4, 1), StepId(2, 4, 2))


def test_motor_units_of_the_paper_helix(build, profile):
    prog = build.program(plancore.paper_shape("Helix"))
    rolls = [s.moves[0].value for s in prog.steps if s.id.step == 2]
    # 45 deg = 1200 microsteps of 0.0375 deg; absolute and increasing (shortest travel)
    assert rolls == [1200 * k for k in range(10)]
    feeds = [max(m.value for m in s.moves if m.axis == "X") for s in prog.steps
             if s.id.step in (0, 6)]
    assert feeds == [640] * 10  # 2 mm x 320 steps/mm, delta_1 .. delta_10
    pinch = next(s for s in prog.steps if s.is_pinch)
    assert [m.axis for m in pinch.moves] == ["J", "X", "D", "J", "X"]
    assert pinch.moves[0].value == profile.pinch_levels[0].beta_deg
    assert pinch.moves[1].value == 320  # 1 mm stroke
    assert "nozzle +45.0000 deg" in prog.steps[8].physical


def test_step_count_formula(build, profile):
    for name in plancore.SHAPE_NAMES:
        for pinches in (1, 3):
            cmds = plancore.paper_shape(name, pinches=pinches)
            prog = build.program(cmds)
            n = cmds.n
            expected = 1 + sum(2 + (c > 0) * (2 + c) for c in cmds.counts) + (n - 1)
            assert len(prog.steps) == expected
            assert len(prog.pinch_ids) == sum(cmds.counts)
            segs = [s.id.segment for s in prog.steps]
            assert segs == sorted(segs)  # distal first
            assert len({s.id for s in prog.steps}) == len(prog.steps)  # ids unique


def test_ids_are_stable_across_compiles(build, profile):
    a = build.program(plancore.paper_shape("Hook", pinches=2))
    b = build.program(plancore.paper_shape("Hook", pinches=2))
    assert a.steps == b.steps


def test_motor_direction_flips_roll_counts(build):
    text = default_profile_text().replace("direction = 1", "direction = -1")
    flipped = parse_profile(text)
    prog = build.program(plancore.paper_shape("Helix"), flipped)
    rolls = [s.moves[0].value for s in prog.steps if s.id.step == 2]
    assert rolls == [-1200 * k for k in range(10)]


@settings(max_examples=150, deadline=None)
@given(st.lists(st.floats(-20.0, 20.0, allow_nan=False), min_size=1, max_size=12))
def test_shortest_travel_and_quantisation_error(rolls):
    positions, errors = plan_rolls(rolls, STEP_RAD, None)
    prev = 0
    for phi, pos, err in zip(rolls, positions, errors, strict=True):
        # never more than half a turn (plus one step of rounding) per roll
        assert abs(pos - prev) * STEP_RAD <= math.pi + STEP_RAD
        # the position is phi modulo a full turn, within half a grid step
        d = math.remainder(phi - pos * STEP_RAD, 2 * math.pi)
        assert abs(d) <= STEP_RAD / 2 + 1e-9
        assert err == pytest.approx(d, abs=1e-12)
        prev = pos


def _brute_force_travel(rolls, step, travel):
    limit = math.floor(0.5 * travel / step + 1e-9)
    reps = []
    for phi in rolls:
        reps.append([round((phi + 2 * math.pi * j) / step) for j in range(-6, 7)
                     if abs(round((phi + 2 * math.pi * j) / step)) <= limit])
    best = math.inf
    for combo in itertools.product(*reps):
        cost = abs(combo[0]) + sum(abs(b - a) for a, b in itertools.pairwise(combo))
        best = min(best, cost)
    return best


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-7.0, 7.0, allow_nan=False), min_size=1, max_size=4),
       st.sampled_from([2 * math.pi, 3 * math.pi, 4.5 * math.pi]))
def test_limited_roll_travel_unwinds_optimally(rolls, travel):
    step = math.radians(1.0)
    positions, _ = plan_rolls(rolls, step, travel)
    limit = math.floor(0.5 * travel / step + 1e-9)
    assert all(abs(p) <= limit for p in positions)
    cost = abs(positions[0]) + sum(abs(b - a) for a, b in itertools.pairwise(positions))
    assert cost == _brute_force_travel(rolls, step, travel)


def test_limited_travel_profile_unwinds_a_long_helix(build):
    text = default_profile_text().replace("roll_travel_deg = 0.0", "roll_travel_deg = 540.0")
    limited = parse_profile(text)
    cmds = plancore.paper_shape("Helix")  # rolls 0..405 deg: beyond +270 deg
    checked_rolls = [s.moves[0].value for s in build.program(cmds, limited).steps
                     if s.id.step == 2]
    step = limited.roll_step_rad
    assert max(abs(r) for r in checked_rolls) * step <= math.radians(270) + 1e-12
    for phi, r in zip(cmds.rolls_rad, checked_rolls, strict=True):
        assert math.remainder(phi - r * step, 2 * math.pi) == pytest.approx(0, abs=1e-9)


def test_roll_error_reported_per_segment(build, profile):
    off = 0.3 * STEP_RAD
    cmds = plancore.CommandSequence((off, 1.0 + off, -2.0), (1, 1, 1), (2.0, 2.0, 2.0))
    prog = build.program(cmds)
    expected = [math.remainder(r - round(r / STEP_RAD) * STEP_RAD, 2 * math.pi)
                for r in cmds.rolls_rad]
    np.testing.assert_allclose(prog.roll_error_rad, expected, atol=1e-13)
    assert prog.roll_error_rad[0] == pytest.approx(off, abs=1e-13)

"""Validated value types: bad values name the field, the value and the allowed range."""

from __future__ import annotations

import math

import pytest

from plancore import Calibration, CommandSequence, HardwareLimits, InvalidValueError, Wire


def test_defaults_are_the_papers_wire():
    w = Wire()
    assert (w.tip_length_mm, w.diameter_mm, w.segment_length_mm, w.n_segments) == (
        20.0, 0.64, 2.0, 10)
    assert w.shaped_length_mm == 20.0


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"tip_length_mm": -1}, "tip_length_mm"),
        ({"diameter_mm": float("nan")}, "diameter_mm"),
        ({"segment_length_mm": 0}, "segment_length_mm"),
        ({"n_segments": 11}, "n_segments"),
        ({"n_segments": 2.5}, "n_segments"),
    ],
)
def test_wire_rejects_bad_fields(kwargs, field):
    with pytest.raises(InvalidValueError, match=field) as err:
        Wire(**kwargs)
    assert "allowed" in str(err.value)


def test_calibration_ranges_and_degrees():
    assert Calibration.from_degrees(7.263).theta_per_pinch_rad == pytest.approx(
        math.radians(7.263))
    for bad in (0.0, -0.1, math.pi, float("inf")):
        with pytest.raises(InvalidValueError, match="theta_per_pinch_rad"):
            Calibration(bad)
    with pytest.raises(InvalidValueError, match="method"):
        Calibration(0.1, method="guess")


def test_commands_validate_and_round_trip():
    c = CommandSequence((0.0, 1.0), (1, 2), (2.0, 2.0))
    assert CommandSequence.from_dict(c.to_dict()) == c
    with pytest.raises(InvalidValueError, match=r"counts\[1\]"):
        CommandSequence((0.0, 1.0), (1, -1), (2.0, 2.0))
    with pytest.raises(InvalidValueError, match=r"feeds_mm\[0\]"):
        CommandSequence((0.0,), (1,), (0.0,))
    with pytest.raises(InvalidValueError, match="equal lengths"):
        CommandSequence((0.0, 1.0), (1,), (2.0, 2.0))
    with pytest.raises(InvalidValueError, match=r"rolls_rad\[0\]"):
        CommandSequence((float("nan"),), (1,), (2.0,))


def test_limits_check_and_roll_grid():
    lim = HardwareLimits(max_pinches=3, roll_step_rad=math.radians(1.8), feed_min_mm=1,
                         feed_max_mm=3)
    with pytest.raises(InvalidValueError, match="max_pinches"):
        CommandSequence((0.0,), (4,), (2.0,)).check_limits(lim)
    with pytest.raises(InvalidValueError, match=r"feeds_mm\[0\]"):
        CommandSequence((0.0,), (1,), (3.5,)).check_limits(lim)
    q = lim.quantize_roll(math.radians(10.0))
    assert math.degrees(float(q)) == pytest.approx(10.8)  # 6 steps of 1.8 deg
    assert HardwareLimits.from_dict(lim.to_dict()) == lim
    with pytest.raises(InvalidValueError, match="unknown field"):
        HardwareLimits.from_dict({"max_pinch": 3})

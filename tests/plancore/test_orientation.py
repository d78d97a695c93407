"""Anatomical directions, the radiological views and the turn of the shaft (issue 21, 2).

Reference values come from the definitions (RAS: +x right, +y anterior, +z superior;
LPS: +x left, +y posterior) and from a viewer's screen worked out by hand, not from the
module's tables.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from plancore import Calibration, HardwareLimits, paper_shape, predict_shape
from plancore.orientation import (
    direction_letters,
    direction_words,
    frame_edges,
    radiological_views,
    shaft_turn_text,
)
from plancore.planner import plan_tip

# each named direction as a vector in RAS; LPS negates x and y
RAS = {"R": (1, 0, 0), "L": (-1, 0, 0), "A": (0, 1, 0), "P": (0, -1, 0), "S": (0, 0, 1),
       "I": (0, 0, -1)}


def _vec(letter: str, system: str) -> np.ndarray:
    v = np.array(RAS[letter], dtype=float)
    return v if system == "RAS" else v * (-1, -1, 1)


@pytest.mark.parametrize("system", ["RAS", "LPS"])
def test_letters_and_words_of_the_axes(system):
    for letter in "RLAPSI":
        assert direction_letters(_vec(letter, system), system) == letter
    v = 0.8 * _vec("R", system) + 0.6 * _vec("S", system)  # oblique: both named, R first
    assert direction_letters(v, system) == "RS"
    assert direction_words(v, system) == "right and superior"
    # a small component (0.2 of the unit vector) does not earn a letter
    assert direction_letters(0.98 * _vec("A", system) + 0.2 * _vec("L", system), system) == "A"


@pytest.mark.parametrize("system", ["RAS", "LPS"])
def test_named_views_are_radiological_for_either_axes(system):
    """Screen right (increasing horizontal value unless flipped) and screen up, per view:
    axial and coronal show the patient's left on the viewer's right; sagittal, seen from
    the patient's left, shows posterior on the right; up is anterior (axial) or
    superior."""
    expected = {"axial": ("L", "A"), "coronal": ("L", "S"), "sagittal": ("P", "S")}
    for view in radiological_views(system):
        right, up = expected[view.name.split(",")[0]]
        e_h = np.eye(3)[view.horizontal] * (-1 if view.flip_horizontal else 1)
        e_v = np.eye(3)[view.vertical] * (-1 if view.flip_vertical else 1)
        np.testing.assert_array_equal(e_h, _vec(right, system))
        np.testing.assert_array_equal(e_v, _vec(up, system))
        assert (view.right, view.top) == (right, up)
        assert (view.left, view.bottom) == ({"L": "R", "P": "A"}[right],
                                            {"A": "P", "S": "I"}[up])


def test_frame_edges_follow_the_frame():
    # a frame whose x points anterior, y superior, z right (RAS)
    rot = np.column_stack([_vec("A", "RAS"), _vec("S", "RAS"), _vec("R", "RAS")])
    assert frame_edges(rot, "RAS", 0, 1) == ("P", "A", "I", "S")
    assert frame_edges(rot, "RAS", 1, 2) == ("I", "S", "L", "R")
    # the same anatomy in LPS axes: same letters
    assert frame_edges(rot * np.array([[-1], [-1], [1]]), "LPS", 0, 1) == ("P", "A", "I", "S")


def _clockwise_seen_from_minus_z(angle_rad: float) -> bool:
    """Does a rotation by ``angle`` about +z (right-hand rule) look clockwise to a viewer
    at the operator's end (behind the base, at -z) looking along +z? The viewer's screen:
    looking along d = +z with up u = +y, screen right is d x u = -x."""
    v = np.array([1.0, 0.0, 0.0])
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    w = np.array([c * v[0] - s * v[1], s * v[0] + c * v[1], 0.0])
    right, up = np.cross([0, 0, 1.0], [0, 1.0, 0]), np.array([0, 1.0, 0])
    sv, sw = np.array([v @ right, v @ up]), np.array([w @ right, w @ up])
    return float(sv[0] * sw[1] - sv[1] * sw[0]) < 0  # negative screen cross: clockwise


@given(st.floats(0.1, 179.0), st.sampled_from([1, -1]))
def test_shaft_turn_words_match_the_rotation(deg, sign):
    text = shaft_turn_text(sign * deg)
    clockwise = _clockwise_seen_from_minus_z(math.radians(sign * deg))
    assert ("counterclockwise" not in text) == clockwise
    assert "clockwise" in text and "operator's end" in text and f"{deg:.1f} deg" in text


def test_the_shaft_turns_the_plan_onto_the_target():
    """The planner's global roll g maps the plan (frame of the wire) onto the target by
    Rz(+g): the operator turns the wire by +g about +z, as shaft_turn_text words it."""
    theta = math.radians(7.263)
    turn = math.radians(40.0)
    rz = np.array([[math.cos(turn), -math.sin(turn), 0], [math.sin(turn), math.cos(turn), 0],
                   [0, 0, 1.0]])
    target = predict_shape(paper_shape("S"), Calibration(theta)) @ rz.T
    # rolls on a 90 deg grid: the 40 deg the grid cannot give is the shaft's turn
    plan = plan_tip(target, calibration=Calibration(theta),
                    limits=HardwareLimits(max_pinches=4, roll_step_rad=math.pi / 2),
                    rng=np.random.default_rng(0))
    g = plan.global_roll_rad
    pred = np.asarray(plan.predicted_points_mm)

    def rot(a: float) -> np.ndarray:
        return np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0],
                         [0, 0, 1.0]])

    plus = np.abs(pred @ rot(g).T - target).max()
    minus = np.abs(pred @ rot(-g).T - target).max()
    assert abs(g) > math.radians(5)  # the test means something only with a real turn
    assert plus < 0.05 < minus
    assert ("counterclockwise" in shaft_turn_text(math.degrees(g))) == (g < 0)

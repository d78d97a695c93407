"""The wire in the benchmark tubes: a pre-bent tip in a straight tube (closed form), the Y
bifurcation (roll picks the branch), and convergence in the step and the element length."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import brentq

from navigation import (
    RunLimits,
    SimSettings,
    bent_tube,
    field_from_tubes,
    push_run,
    wire_model,
    y_bifurcation,
)
from navigation._insertion import WireInVessel
from navigation._rod import _penalty
from navigation._run import new_wire
from plancore.kinematics import forward_points
from plancore.mechanics import WireMechanics

# the shared note's test wire: a 0.014-inch nitinol core shaft, soft distal 20 mm
NOTE_WIRE = WireMechanics(0.64, 20.0, 47.0, 1.0, 47.0 / 1.3, 1.0 / 1.3, 0.05, 5.0)
THETA = np.deg2rad(7.263)


def j_tip() -> np.ndarray:
    """3 bends x 2 pinches on the distal segments of a 10 x 2 mm tip (the note's J)."""
    theta = np.zeros(10)
    theta[:3] = 2 * THETA
    return np.asarray(forward_points(np.zeros(10), theta, np.full(10, 2.0)))


def _tube_distance(points: np.ndarray, radius: float, axis_z: bool = True) -> np.ndarray:
    """Analytic distance to the wall of a straight tube along z (positive inside)."""
    return radius - np.linalg.norm(points[:, :2], axis=1)


def test_prebent_tip_in_straight_tube_matches_moment_balance():
    # one bend of rest angle a0 at a joint, a rigid distal piece of length a, a stiff
    # shaft clamped on the axis: the distal end rests on the wall, and the joint's
    # moment k (a0 - b) balances the wall force F at lever a cos b, with the end's
    # clearance g set by the contact law F = P'(delta - g) and a sin b = c - g
    R, r_w, a, a0 = 1.5, 0.32, 3.0, np.deg2rad(45.0)
    # only the distal piece is soft (tip length a): the shaft up to the bend is stiff
    mech = WireMechanics(2 * r_w, a, 1e4, 1.0, 1e4, 1.0, 0.0, 5.0)
    base_len = 4.0
    tip = np.array([[0, 0, 0], [0, 0, base_len],
                    [0, -a * np.sin(a0), base_len + a * np.cos(a0)]])
    model = wire_model(tip, mech, tip_piece_mm=a, shaft_piece_mm=0.5, length_mm=40)
    z = np.linspace(-10, 40, 501)
    fld = field_from_tubes(np.c_[0 * z, 0 * z, z], np.full(len(z), R), [np.arange(len(z))],
                           spacing_mm=0.1)
    settings = SimSettings()
    w = WireInVessel(model, fld, np.zeros(3), np.eye(3), 0.0, settings)
    w.push(base_len + a + 2.0)
    pts = w.wire_points()
    # the joint of the bend is the second-last point, the distal end the last
    joint, end = pts[-2], pts[-1]
    seg = (end - joint) / np.linalg.norm(end - joint)
    prox = (joint - pts[-3]) / np.linalg.norm(joint - pts[-3])
    b_sim = np.arccos(np.clip(seg @ prox, -1, 1))
    # the joint's stiffness: EI over its Voronoi length (half of each piece beside it)
    i = int(np.argmin(np.abs(model.node_sigma - a)))
    vor = 0.5 * (model.node_sigma[i + 1] - model.node_sigma[i - 1])
    k = mech.ei_tip_n_mm2 / vor
    c = R - r_w
    k_c, delta = settings.contact_stiffness_n_per_mm, settings.contact_smoothing_mm

    def residual(b):
        F = k * (a0 - b) / (a * np.cos(b))
        # the joint sits where the stiff shaft holds it (y > 0: away from the contact)
        g = c - (a * np.sin(b) - joint[1])
        return _penalty(delta - g, k_c, delta)[1] - F

    b_ref = brentq(residual, 0.0, a0)
    assert np.rad2deg(b_sim) == pytest.approx(np.rad2deg(b_ref), abs=0.3)
    F_ref = k * (a0 - b_ref) / (a * np.cos(b_ref))
    assert w.eq.force.max() == pytest.approx(F_ref, rel=0.05)
    # it straightened (from 45 deg to about 23), and it stays inside the tube
    assert np.rad2deg(b_sim) < 30.0
    for f in w.frames:
        assert np.all(_tube_distance(f.wire, R) - r_w >= -0.05)


def _run(scene, roll_deg, **kw):
    return push_run(scene, j_tip(), NOTE_WIRE, np.deg2rad(roll_deg), **kw)


def test_y_roll_towards_side_branch_enters_it_and_away_goes_straight():
    side = y_bifurcation("side")
    toward = _run(side, 90.0)  # the J bends towards -y of the wire: roll 90 deg = +x
    assert toward.outcome == "success", toward.detail
    away = _run(side, 270.0)
    assert away.outcome == "wrong_branch" and away.branch == "straight", away.detail
    # the straight branch is reachable too
    straight = y_bifurcation("straight")
    assert _run(straight, 270.0).outcome == "success"
    # the wire never leaves the lumen (analytic distance to the Y's two tubes)
    for run in (toward, away):
        for f in run.frames:
            d = _y_distance(f.wire)
            assert np.all(d - NOTE_WIRE.radius_mm >= -0.05)


def _y_distance(points: np.ndarray, radius: float = 1.5, angle_deg: float = 60.0) -> np.ndarray:
    """Analytic distance to the wall of the Y (positive inside): the union of three tubes."""
    a = np.deg2rad(angle_deg)
    axes = [(np.array([0, 0, -40.0]), np.array([0, 0, 0.0])),
            (np.zeros(3), np.array([0, 0, 30.0])),
            (np.zeros(3), 30.0 * np.array([np.sin(a), 0, np.cos(a)]))]
    out = np.full(len(points), -np.inf)
    for p0, p1 in axes:
        d = p1 - p0
        t = np.clip((points - p0) @ d / (d @ d), 0, 1)
        out = np.maximum(out, radius - np.linalg.norm(points - p0 - t[:, None] * d, axis=1))
    return out


def _tip_after(scene, roll_deg, length, settings=None, piece=None):
    kw = {} if piece is None else {"tip_piece_mm": piece[0], "shaft_piece_mm": piece[1]}
    w = new_wire(scene, j_tip(), NOTE_WIRE, np.deg2rad(roll_deg), settings, **kw)
    w.push(length - w.s)
    return w.tip, scene.route.status(w.tip)[0]


@pytest.mark.parametrize("roll_deg", [60.0, 180.0])
def test_halving_step_and_elements_changes_no_outcome(roll_deg):
    scene = y_bifurcation("side")
    L = scene.route.success_s + 4.0
    coarse, out_c = _tip_after(scene, roll_deg, L)
    fine, out_f = _tip_after(scene, roll_deg, L, SimSettings(step_mm=0.25),
                             (0.25, 0.5))
    assert out_c == out_f
    assert np.linalg.norm(coarse - fine) < 0.1


def test_bent_tube_is_passed_at_every_roll_tried():
    scene = bent_tube()
    for roll in (0.0, 180.0):
        r = _run(scene, roll, limits=RunLimits(time_limit_s=300))
        assert r.outcome == "success", r.detail

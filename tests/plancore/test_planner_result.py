"""The plan result and its document; gauge, roll grid and rigid alignment."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from plancore import (
    Calibration,
    CommandSequence,
    HardwareLimits,
    InvalidValueError,
    PlanFormatError,
    Wire,
    dumps_plan,
    forward_points,
    loads_plan,
    seal,
    verify,
)
from plancore.planner import Planner, PlanResult, plan_tip
from plancore.planner._target import rotation_to_z

THETA = math.radians(7.263)
CAL = Calibration(THETA, method="chord")


def _arc(radius: float, length: float, samples: int = 400) -> np.ndarray:
    s = np.linspace(0.0, length, samples)
    return np.column_stack([np.zeros_like(s), -radius * (1 - np.cos(s / radius)),
                            radius * np.sin(s / radius)])


def _rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


@pytest.fixture(scope="module")
def plan() -> PlanResult:
    return plan_tip(_arc(9.0, 20.0), calibration=CAL, limits=HardwareLimits(max_pinches=4),
                    provenance={"source": "test"})


def test_result_is_consistent_with_the_forward_model(plan):
    pred = forward_points(np.array(plan.rolls_rad), np.array(plan.counts) * THETA,
                          np.array(plan.feeds_mm))
    np.testing.assert_allclose(plan.predicted_points_mm, pred, atol=1e-12)
    e = np.linalg.norm(pred[1:] - plan.target_points_mm[1:], axis=1)
    np.testing.assert_allclose(plan.errors.per_point, e, atol=1e-12)
    assert plan.errors.rms == pytest.approx(math.sqrt(np.mean(e**2)))
    assert plan.errors.min == pytest.approx(e.min()) and plan.errors.max == pytest.approx(e.max())
    assert plan.relaxed_rms_mm <= plan.rms_mm + 1e-12
    assert plan.rms_mm <= plan.rounding["naive_polished_rms_mm"] + 1e-12
    assert plan.rms_mm <= plan.rounding["naive_rms_mm"] + 1e-12
    assert plan.rolls_deg == pytest.approx([math.degrees(r) for r in plan.rolls_rad])
    assert plan.solver.status == "Solve_Succeeded" and plan.solver.iterations > 0
    assert plan.wall_time_s > 0 and plan.n == 10


def test_alignment_maps_the_input_onto_the_plan_frame(plan):
    target = _arc(9.0, 20.0)
    s = np.arange(11) * plan.feeds_mm[0]
    # resample the input independently at the joints' arc lengths
    seg = np.linalg.norm(np.diff(target, axis=0), axis=1)
    cum = np.concatenate([[0], np.cumsum(seg)])
    ref = np.column_stack([np.interp(s, cum, target[:, j]) for j in range(3)])
    np.testing.assert_allclose(plan.alignment.apply(ref), plan.target_points_mm, atol=1e-12)
    np.testing.assert_allclose(plan.alignment.rotation, _rz(-plan.global_roll_rad), atol=1e-12)


def test_document_round_trips_unchanged(plan):
    doc = plan.to_document()
    assert verify(doc) is doc
    assert loads_plan(dumps_plan(doc)) == doc
    assert json.loads(json.dumps(doc)) == doc
    again = PlanResult.from_document(json.loads(dumps_plan(doc)))
    assert again.to_document() == doc
    assert again.counts == plan.counts and again.rolls_rad == plan.rolls_rad


def test_document_carries_the_plancore_types_exactly(plan):
    doc = plan.to_document()
    assert doc["format"] == "tipplan.plan" and doc["version"] == 1
    assert doc["commands"] == plan.commands.to_dict()
    assert doc["calibration"] == CAL.to_dict()
    assert doc["limits"] == HardwareLimits(max_pinches=4).to_dict()
    assert Wire.from_dict(doc["wire"]).n_segments == 10
    cmd = CommandSequence.from_dict(doc["commands"])
    cmd.check_limits(HardwareLimits.from_dict(doc["limits"]))
    assert doc["target"]["source"] == "test" and doc["target"]["n_segments"] == 10
    assert doc["created_by"].startswith("tipplan ")


def test_tampered_document_is_refused(plan):
    doc = plan.to_document()
    doc["commands"]["counts"][0] += 1
    with pytest.raises(PlanFormatError, match="checksum"):
        PlanResult.from_document(doc)
    partial = {k: v for k, v in plan.to_document().items() if k != "errors"}
    with pytest.raises(PlanFormatError, match="planner"):
        PlanResult.from_document(seal(partial))


def test_global_roll_is_the_gauge_about_the_shaft():
    rng = np.random.default_rng(5)
    n = 8
    rolls, counts = rng.uniform(-3, 3, n), rng.integers(1, 4, n)
    target = forward_points(rolls, counts * THETA, np.full(n, 2.0))
    planner = Planner(CAL, HardwareLimits(max_pinches=3))
    a = planner.plan(target)
    gamma0 = 1.234
    b = planner.plan(target @ _rz(gamma0).T)
    assert a.counts == b.counts
    np.testing.assert_allclose(a.rolls_rad, b.rolls_rad, atol=1e-6)
    d = math.remainder(b.global_roll_rad - a.global_roll_rad - gamma0, 2 * math.pi)
    assert abs(d) < 1e-6
    assert a.rolls_rad[0] == 0.0  # the first bend (segment 1) is at nozzle roll 0


def test_rolls_land_on_a_coarse_roll_grid():
    step = math.radians(5.0)
    limits = HardwareLimits(max_pinches=4, roll_step_rad=step)
    rng = np.random.default_rng(9)
    s = np.linspace(0, 16, 300)
    helix = np.column_stack([3 * np.cos(s / 4) - 3, 3 * np.sin(s / 4), 0.5 * s])
    helix = helix @ _tangent_to_z(np.array([0, 0.75, 0.5])).T
    plan = plan_tip(helix, calibration=CAL, limits=limits, rng=rng)
    q = np.array(plan.rolls_rad) / step
    np.testing.assert_allclose(q, np.rint(q), atol=1e-9)
    assert all(0 <= c <= 4 for c in plan.counts)
    cont = plan_tip(helix, calibration=CAL, limits=HardwareLimits(max_pinches=4))
    # the grid costs little: a 5 deg grid with a continuous gauge stays close
    assert plan.rms_mm <= cont.rms_mm + 0.05


def _tangent_to_z(t):
    return rotation_to_z(t)


@pytest.mark.parametrize("base_count", [0, 2])
def test_rigid_alignment_recovers_a_moved_reachable_shape(base_count):
    # with the pose unknown, a bend of segment n (at the base) is a rotation about the
    # base, which the rigid fit absorbs: only the shape is identifiable then
    rng = np.random.default_rng(12)
    n = 8
    rolls, counts = rng.uniform(-3, 3, n), rng.integers(0, 4, n)
    counts[-1] = base_count
    shape = forward_points(rolls, counts * THETA, np.full(n, 2.0))
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    rot = np.eye(3) + math.sin(0.9) * k + (1 - math.cos(0.9)) * k @ k
    moved = shape @ rot.T + [3.0, -2.0, 5.0]
    plan = plan_tip(moved, calibration=CAL, limits=HardwareLimits(max_pinches=3),
                    align="rigid")
    if base_count == 0:
        assert plan.counts == tuple(int(c) for c in counts)
    else:
        assert plan.counts[:-1] == tuple(int(c) for c in counts[:-1])
    assert plan.rms_mm < 1e-6 and plan.alignment.base_offset_mm < 1e-6
    np.testing.assert_allclose(plan.alignment.apply(moved), plan.predicted_points_mm,
                               atol=1e-5)
    doc = plan.to_document()
    assert doc["alignment"]["mode"] == "rigid"
    assert PlanResult.from_document(doc).to_document() == doc


def test_bad_arguments_are_user_errors():
    target = _arc(9.0, 10.0)
    with pytest.raises(InvalidValueError, match="align"):
        plan_tip(target, calibration=CAL, align="sideways")
    with pytest.raises(InvalidValueError, match="exact mode"):
        plan_tip(_arc(9.0, 20.0), calibration=CAL, exact=True)
    with pytest.raises(InvalidValueError, match="segment_length_mm"):
        plan_tip(target, calibration=CAL, segment_length_mm=-1)
    with pytest.raises(InvalidValueError, match="calibration"):
        Planner("7 degrees")

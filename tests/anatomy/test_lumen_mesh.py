"""The planner's clearance along the wire against an independent check on the mesh.

The planner measures clearance with libigl (AABB distance, pseudo-normal sign); the
check here uses trimesh's signed distance to the capped (closed) surface on dense samples
of every straight segment, a different library and a different sign test.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

import anatomy
from anatomy.target._lumen import WallDistance
from plancore import Calibration, HardwareLimits
from plancore.planner import plan_tip

CAL = Calibration.from_degrees(7.263)
LIMITS = HardwareLimits(max_pinches=4, feed_step_mm=1 / 320)
WIRE_D, MARGIN = 0.64, 0.05


@pytest.fixture(scope="module")
def aca_target():
    return anatomy.target_from_vessel(None, path="ica_aca", progress=False)


def _trimesh_clearance(target, points_base: np.ndarray) -> np.ndarray:
    vc, fc, _ = target.vessel.capped()
    mesh = trimesh.Trimesh(vc, fc, process=False)
    patient = anatomy.target.to_patient(target.transform, points_base)
    # trimesh: positive inside a closed surface
    return trimesh.proximity.signed_distance(mesh, patient) - 0.5 * WIRE_D


def test_wall_distance_sign_matches_winding(aca_target):
    wall = WallDistance(aca_target.vessel, aca_target.transform)
    rng = np.random.default_rng(0)
    pts = aca_target.base_frame_points[rng.integers(0, len(aca_target.base_frame_points),
                                                    150)] + rng.normal(0, 1.0, (150, 3))
    ref = _trimesh_clearance(aca_target, pts) + 0.5 * WIRE_D
    got = wall(pts)
    assert np.all(np.sign(got) == np.sign(ref))
    np.testing.assert_allclose(got, ref, atol=1e-6)


def test_reported_clearance_agrees_with_trimesh(aca_target):
    """ica_aca penetrated the wall by 0.64 mm before the lumen was in the NLP."""
    lumen = anatomy.lumen_for_target(aca_target, WIRE_D, MARGIN)
    plan = plan_tip(aca_target.base_frame_points, calibration=CAL, limits=LIMITS,
                    lumen=lumen, free_feeds=True)
    rep = plan.lumen
    assert rep["feasible"] and rep["min_clearance_mm"] >= MARGIN - 1e-3
    base = plan.alignment.to_input_frame(plan.predicted_points_mm)
    # the reported profile, point by point (every 4th, trimesh is slow), at its own arc
    # lengths
    s = np.asarray(rep["clearance_along_wire"]["s_mm"])[::4]
    reported = np.asarray(rep["clearance_along_wire"]["clearance_mm"])[::4]
    joints_s = np.concatenate([[0.0], np.cumsum(np.asarray(plan.feeds_mm)[::-1])])
    pts = np.column_stack([np.interp(s, joints_s, base[:, k]) for k in range(3)])
    np.testing.assert_allclose(reported, _trimesh_clearance(aca_target, pts), atol=0.02)
    # and on its own samples of the straight segments (0.1 mm apart, and 0.005 mm around
    # the reported narrowest point): nothing narrower than reported
    dense = [a + np.linspace(0.0, 1.0, max(2, int(np.linalg.norm(b - a) / 0.1) + 1))[:, None]
             * (b - a) for a, b in zip(base[:-1], base[1:], strict=True)]
    s0 = rep["narrowest"]["s_mm"]
    near = np.clip(s0 + np.linspace(-0.5, 0.5, 201), 0.0, joints_s[-1])
    dense.append(np.column_stack([np.interp(near, joints_s, base[:, k]) for k in range(3)]))
    dense = np.vstack(dense)
    ref = _trimesh_clearance(aca_target, dense)
    assert abs(ref.min() - rep["min_clearance_mm"]) <= 0.02
    assert ref.min() >= 0.0

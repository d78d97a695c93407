"""Navigation on the bundled phantom: the field's sign on a mesh that is not watertight,
and every saved step of a run checked against the mesh itself (trimesh, not the field)."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

import anatomy
import robot
from navigation import push_run, scene_from_target
from navigation._scene import reachable_samples
from plancore.planner import plan_tip


@pytest.fixture(scope="module")
def phantom():
    target = anatomy.target_from_vessel(None, path="ica_pcom", progress=False)
    profile = robot.load_profile()
    scene = scene_from_target(target, start="catheter")
    return target, profile, scene


def _inside_distance(mesh: trimesh.Trimesh, points: np.ndarray) -> np.ndarray:
    """Distance to the surface, positive where the nearest face's outward normal points
    away from the point (inside), by trimesh's exact closest-point query."""
    closest, dist, face = trimesh.proximity.closest_point(mesh, points)
    side = np.einsum("ij,ij->i", points - closest, mesh.face_normals[face])
    return np.where(side <= 0, dist, -dist)


def test_field_sign_on_the_open_phantom(phantom):
    target, _profile, scene = phantom
    mesh = trimesh.Trimesh(target.vessel.vertices, target.vessel.faces, process=False)
    assert not mesh.is_watertight  # open vessel ends: a ray or pseudonormal sign would fail
    net = target.centerlines
    loc = net.locate(scene.clamp_point)
    # every centerline sample the wire can reach is inside, at its distance to the wall
    pts, _radii, _ = reachable_samples(net, (loc.branch, loc.s), scene.reach_mm - 3.0)
    phi = scene.field.sample(pts, hessian=False)
    assert len(pts) > 200 and phi.in_grid.all()
    assert np.all(phi.phi > 0)
    # deep inside, the C2 spline rounds the distance's ridge at the centerline down (it
    # never claims more room than there is); near the wall it is accurate (below)
    ref = trimesh.proximity.closest_point(mesh, pts)[1]
    assert np.all(phi.phi <= ref + 0.03)
    # the field agrees with trimesh's exact distance near the wall (points 0.3 mm in)
    rng = np.random.default_rng(0)
    pick = rng.choice(len(mesh.vertices), 400, replace=False)
    probe = mesh.vertices[pick] - 0.3 * mesh.vertex_normals[pick]
    s = scene.field.sample(probe, hessian=False)
    ok = s.in_grid & (s.phi > -0.99)
    ref = _inside_distance(mesh, probe[ok])
    # within a few hundredths of the exact distance, and never claiming more room than
    # there is (the C2 spline on a 0.25 mm grid narrows a lumen of radius R by ~h^2/6R)
    assert np.median(np.abs(s.phi[ok] - ref)) < 0.04
    assert np.percentile(s.phi[ok] - ref, 99) < 0.02


def test_a_run_never_leaves_the_lumen_by_the_mesh(phantom):
    target, profile, scene = phantom
    lumen = anatomy.lumen_for_target(target, profile.wire_diameter_mm,
                                     profile.clearance_margin_mm)
    plan = plan_tip(target.base_frame_points, calibration=profile.calibration(),
                    limits=profile.hardware_limits(), lumen=lumen, free_feeds=True)
    run = push_run(scene, plan.predicted_points_mm, profile.wire_mechanics(),
                   plan.global_roll_rad)
    assert run.outcome in ("success", "wrong_branch", "stalled", "buckled", "force_limit")
    mesh = trimesh.Trimesh(target.vessel.vertices, target.vessel.faces, process=False)
    r = profile.wire_mechanics().radius_mm
    worst = np.inf
    for f in run.frames:
        seg = np.linspace(0, 1, 5)[:-1]
        w = f.wire
        pts = np.vstack([w[:-1] + t * (w[1:] - w[:-1]) for t in seg] + [w[-1:]])
        worst = min(worst, float((_inside_distance(mesh, pts) - r).min()))
    assert worst >= -0.05, f"the wire's surface went {-worst:.3f} mm into the wall"

"""The tip target does not depend on how the vessel is meshed: the phantom closed at its
ends (no ports, centerlines seeded from the landmarks) and the phantom with every face
subdivided give the open mesh's target."""

from __future__ import annotations

import numpy as np
import trimesh

from anatomy import target_from_vessel
from anatomy.mesh import load_vessel
from anatomy.phantom import bundled_mesh_path


def equal_arc(points: np.ndarray, n: int = 81) -> np.ndarray:
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    t = np.linspace(0.0, s[-1], n)
    return np.stack([np.interp(t, s, points[:, k]) for k in range(3)], axis=1)


def _deviation(a, b) -> np.ndarray:
    return np.linalg.norm(equal_arc(a.patient_points) - equal_arc(b.patient_points), axis=1)


def _save_with_landmarks(tmp_path, name: str, mesh: trimesh.Trimesh):
    path = tmp_path / f"{name}.stl"
    mesh.export(str(path))
    (tmp_path / f"{name}.mrk.json").write_text(
        bundled_mesh_path().with_suffix(".mrk.json").read_text())
    return path


def test_closed_phantom_plans_from_its_landmarks(tmp_path, phantom_target):
    v = load_vessel(bundled_mesh_path(), coords="ras")
    vc, fc, _ = v.capped()
    path = _save_with_landmarks(tmp_path, "closed", trimesh.Trimesh(vc, fc, process=False))
    t = target_from_vessel(path, "ica_pcom", coords="ras", progress=False)
    assert t.vessel.ports == []
    # the PComm landmark lies mid-vessel: no spur, so no extra junction on the path
    assert len(t.centerlines.junction_ids()) == len(phantom_target.centerlines.junction_ids())
    err = _deviation(t, phantom_target)
    assert err.mean() < 0.01
    assert err.max() < 0.05


def test_subdivided_phantom_gives_the_same_window(tmp_path, phantom_target):
    # same geometry, four times the faces: the Voronoi poles and the junction nodes move
    v = load_vessel(bundled_mesh_path(), coords="ras")
    fine = trimesh.Trimesh(v.vertices, v.faces, process=False).subdivide()
    path = _save_with_landmarks(tmp_path, "fine", fine)
    t = target_from_vessel(path, "ica_pcom", coords="ras", progress=False)
    assert len(t.vessel.ports) == len(phantom_target.vessel.ports)
    err = _deviation(t, phantom_target)
    assert err.mean() < 0.1
    assert abs(t.window.length - phantom_target.window.length) < 1e-9

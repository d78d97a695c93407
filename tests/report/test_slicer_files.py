"""3D Slicer files: markups curves valid against Slicer's published schema, the planned
tip's points exactly the plan's, the wire model in the same space."""

from __future__ import annotations

import json
import struct
from pathlib import Path

import jsonschema
import numpy as np
import pytest

from anatomy.report import markups_document, tube_surface
from plancore import loads_plan

SCHEMA = Path(__file__).resolve().parents[1] / "data" / "slicer" / "markups-schema-v1.0.3.json"


@pytest.fixture(scope="module")
def validator():
    schema = json.loads(SCHEMA.read_text(encoding="utf-8"))
    jsonschema.Draft7Validator.check_schema(schema)
    return jsonschema.Draft7Validator(schema)


def _points(doc: dict) -> np.ndarray:
    return np.array([cp["position"] for cp in doc["markups"][0]["controlPoints"]])


def test_markups_validate_and_hold_the_plans_patient_tip(phantom_outputs, validator):
    result, out = phantom_outputs
    system = result.target.vessel.coordinate_system
    for name in ("target_window", "planned_tip", "narrowest_point"):
        doc = json.loads((out / "slicer" / f"{name}.mrk.json").read_text(encoding="utf-8"))
        validator.validate(doc)
        m = doc["markups"][0]
        # the fields Slicer's reader needs, with the values it accepts
        assert m["type"] in ("Curve", "Fiducial")
        assert (m["coordinateSystem"], m["coordinateUnits"]) == (system, "mm")
        assert all(cp["positionStatus"] == "defined" for cp in m["controlPoints"])
    planned = json.loads((out / "slicer" / "planned_tip.mrk.json").read_text(encoding="utf-8"))
    assert planned["markups"][0]["type"] == "Curve"
    plan_doc = loads_plan((out / "plan.json").read_text(encoding="utf-8"))
    tip_in_plan = np.array(plan_doc["anatomy"]["planned_tip_patient_mm"])
    np.testing.assert_allclose(_points(planned), tip_in_plan, rtol=0, atol=1e-6)
    np.testing.assert_allclose(_points(planned), result.planned_patient, rtol=0, atol=1e-9)
    # the planned tip = the target's base frame mapped to patient axes (independent path)
    T = result.target.transform
    base = result.plan.alignment.to_input_frame(result.plan.predicted_points_mm)
    np.testing.assert_allclose(_points(planned), base @ T[:3, :3].T + T[:3, 3], atol=1e-9)
    target = json.loads((out / "slicer" / "target_window.mrk.json").read_text(encoding="utf-8"))
    np.testing.assert_allclose(_points(target), result.target.patient_points, atol=1e-9)


def _read_binary_stl(path: Path) -> tuple[bytes, np.ndarray]:
    data = path.read_bytes()
    (n,) = struct.unpack("<I", data[80:84])
    rec = np.frombuffer(data[84:], dtype=np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)),
                                                   ("a", "<u2")]), count=n)
    return data[:80], rec["v"].astype(float)


def test_wire_model_is_the_planned_tip_as_a_tube_in_the_same_space(phantom_outputs):
    result, out = phantom_outputs
    header, tri = _read_binary_stl(out / "slicer" / "planned_wire.stl")
    assert f"SPACE={result.target.vessel.coordinate_system}".encode() in header
    from anatomy.centerlines import point_to_polyline

    r = 0.5 * result.plan.wire.diameter_mm
    d = point_to_polyline(tri.reshape(-1, 3), result.planned_patient)
    assert d.max() == pytest.approx(r, abs=2e-3)  # float32 file, chords of the curve
    assert np.median(d) == pytest.approx(r, abs=2e-3)


def test_lps_markups_keep_lps_and_validate(validator):
    pts = np.array([[1.0, 2.0, 3.0], [1.5, 2.5, 3.5]])
    doc = markups_document("Curve", "t", pts, "lps")
    validator.validate(doc)
    assert doc["markups"][0]["coordinateSystem"] == "LPS"
    np.testing.assert_array_equal(_points(doc), pts)
    with pytest.raises(ValueError, match="RAS or LPS"):
        markups_document("Curve", "t", pts, "base frame")


def test_tube_surface_is_closed_at_the_radius():
    import trimesh

    s = np.linspace(0.0, np.pi, 60)
    centre = np.stack([10 * np.cos(s), 10 * np.sin(s), 2 * s], axis=1)  # a helix
    v, f = tube_surface(centre, 0.32, n_around=24)
    mesh = trimesh.Trimesh(v, f, process=False)
    assert mesh.is_watertight and mesh.is_winding_consistent
    assert mesh.volume > 0  # outward
    ring = v[:-2].reshape(len(centre), 24, 3)
    np.testing.assert_allclose(np.linalg.norm(ring - centre[:, None], axis=2), 0.32, atol=1e-12)
    length = np.linalg.norm(np.diff(centre, axis=0), axis=1).sum()
    # prism of a regular 24-gon: area (24/2) r^2 sin(2 pi / 24) per unit length
    area = 12 * 0.32**2 * np.sin(2 * np.pi / 24)
    assert mesh.volume == pytest.approx(area * length, rel=0.01)

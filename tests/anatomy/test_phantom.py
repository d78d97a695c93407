"""The bundled phantom: files, sizes, landmarks, and its geometry against the literature."""

from __future__ import annotations

import json

import numpy as np
import pytest

from anatomy.mesh import load_vessel
from anatomy.phantom import (
    bundled_landmarks_path,
    bundled_mesh_path,
    cow_layout,
    data_dir,
)


def test_bundled_files():
    stl = bundled_mesh_path()
    assert stl.stat().st_size < 1_500_000
    assert b"SPACE=RAS" in stl.read_bytes()[:80]
    doc = json.loads(bundled_landmarks_path().read_text())
    assert doc["markups"][0]["coordinateSystem"] == "RAS"
    assert (data_dir() / "cow_centerlines_exact.csv").is_file()


def test_mesh_is_one_open_piece_with_13_ports(phantom_vessel):
    v = phantom_vessel
    assert v.report.components == 1
    assert v.report.non_manifold_edges == 0
    assert not v.report.normals_flipped
    assert len(v.ports) == 13
    layout = cow_layout()
    # every open end of the layout is a port, at its exact centre and radius
    for name in ("ica", "ica-r", "mca", "aca", "pca", "ophthalmic", "acha", "basilar"):
        c = layout.landmarks[name]
        d = [np.linalg.norm(p.centre - c) for p in v.ports]
        p = v.ports[int(np.argmin(d))]
        assert min(d) < 1e-3, name
        # mean vertex distance of a regular polygon inscribed in the circle = r
        assert p.radius == pytest.approx(float(_radius_at(layout, name)), rel=1e-3)


def _radius_at(layout, landmark):
    vessel = {"ica": "ica", "ica-r": "ica-r", "mca": "ica", "aca": "aca", "pca": "pca",
              "ophthalmic": "ophthalmic", "acha": "acha", "basilar": "basilar"}[landmark]
    v = layout.vessel(vessel)
    at_start = landmark in ("ica", "ica-r", "basilar")
    return v.radius(0.0 if at_start else v.curve.length)


def test_lengths_are_within_published_ranges():
    lay = cow_layout()

    def length(name):
        return lay.vessel(name).curve.length

    # published ranges, ../shared/docs/anatomy.md section 2 (mean +/- 2 SD or range)
    assert 27.3 - 2 * 5.7 <= length("basilar") <= 34.1 + 2 * 5.5
    assert 12.7 - 2 * 3.2 <= length("pcom") <= 14.98 + 2 * 4.77
    ica = lay.vessel("ica")
    s_te = ica.curve.nearest_s(next(j.position for j in lay.junctions
                                    if j.name == "ica-terminus"))
    s_pc = ica.curve.nearest_s(next(j.position for j in lay.junctions
                                    if j.name == "pcom-origin"))
    assert 4.0 <= s_te - s_pc <= 9.4  # C7 about 7 mm (Uz 2005: 5.3 + 4.0)
    m1 = ica.curve.length - s_te
    assert 15.0 - 2 * 1.1 <= m1 <= 22.5 + 8.1


def test_layout_is_mirror_symmetric():
    lay = cow_layout()
    for k, p in lay.landmarks.items():
        if k.endswith("-r"):
            np.testing.assert_allclose(p, lay.landmarks[k[:-2]] * [-1, 1, 1], atol=1e-9)


def test_regeneration_reproduces_the_bundle(tmp_path):
    pytest.importorskip("manifold3d", reason="regenerating the phantom needs manifold3d")
    from anatomy.phantom import build_phantom

    paths = build_phantom(tmp_path)
    assert paths["landmarks"].read_text() == bundled_landmarks_path().read_text()
    a = load_vessel(paths["stl"])
    b = load_vessel(bundled_mesh_path())
    assert len(a.faces) == len(b.faces)
    np.testing.assert_allclose(np.sort(a.vertices, axis=0), np.sort(b.vertices, axis=0),
                               atol=1e-5)


@pytest.mark.parametrize("siphon", ["U", "V", "C", "S"])
def test_siphon_variants_are_smooth_and_keep_the_distal_nodes(siphon):
    lay = cow_layout(siphon=siphon)
    ica = lay.vessel("ica").curve
    s = np.linspace(0.0, ica.length, 4001)
    t = ica.tangent(s)
    # C1: the tangent turns by at most curvature * step between samples
    step = s[1] - s[0]
    turn = np.arccos(np.clip(np.einsum("ij,ij->i", t[1:], t[:-1]), -1, 1))
    assert turn.max() <= step * ica.curvature(s).max() + 1e-9
    # the numeric derivative of the points is the tangent
    dp = np.diff(ica.point(s), axis=0) / step
    np.testing.assert_allclose(dp, 0.5 * (t[1:] + t[:-1]), atol=2e-3)
    # the genu's arc ends exactly at the ophthalmic origin of the layout
    o = next(j.position for j in lay.junctions if j.name == "ophthalmic-origin")
    np.testing.assert_allclose(o, [-10.0, 16.5, 0.5], atol=1e-9)


@pytest.mark.parametrize(("variant", "check"), [
    ("hypoplastic", lambda pcom, p1: 2 * pcom < 1.0),
    ("fetal", lambda pcom, p1: pcom >= p1),
    ("normal", lambda pcom, p1: 1.0 <= 2 * pcom <= 2.0)])
def test_pcom_variants(variant, check):
    lay = cow_layout(pcom=variant)
    pcom = float(lay.vessel("pcom").radius(0.0))
    p1 = float(lay.vessel("pca").radius(0.0))
    assert check(pcom, p1)

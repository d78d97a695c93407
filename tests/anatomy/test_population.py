"""The virtual population: parameters in their stated ranges, the bundled phantom as the
default point, meshes closed except at their ports, landmarks in the lumen."""

from __future__ import annotations

import math

import igl
import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import norm

from anatomy import load_vessel
from anatomy.phantom import PCOM_VARIANTS, SIPHON_TYPES, cow_layout, exact_centerlines
from anatomy.population import (
    DERIVED_RANGES,
    EXPECTED_PORTS,
    PCOM_FREQUENCIES,
    PORT_LANDMARKS,
    SHARED_PARAMETERS,
    SIDE_PARAMETERS,
    SIPHON_FREQUENCIES,
    Distribution,
    phantom_parameters,
    phantom_shared_parameters,
    population_layout,
    sample_patient,
    write_patient,
)

pytest.importorskip("manifold3d")


@pytest.mark.parametrize("siphon", SIPHON_TYPES)
@pytest.mark.parametrize("pcom", PCOM_VARIANTS)
def test_phantom_parameters_rebuild_the_bundled_phantom(siphon, pcom):
    side = phantom_parameters(siphon, pcom)
    layout, _ = population_layout(side, side, phantom_shared_parameters())
    ref = exact_centerlines(cow_layout(siphon, None, pcom))
    got = exact_centerlines(layout)
    assert sorted(got) == sorted(ref)
    for name, (pts, radii) in ref.items():
        assert got[name][0].shape == pts.shape, name
        np.testing.assert_allclose(got[name][0], pts, atol=1e-9, err_msg=name)
        np.testing.assert_allclose(got[name][1], radii, atol=1e-12, err_msg=name)


def _check_side(p: dict, side: int) -> None:
    assert p["siphon"] in SIPHON_FREQUENCIES
    assert p["pcom_variant"] in PCOM_FREQUENCIES
    for name, dists in SIDE_PARAMETERS.items():
        d = dists[side]
        if name.startswith(("pcom_diameter_", "fetal_")):
            continue
        if name == "p1_diameter_mm" and p["pcom_variant"] == "fetal":
            continue
        assert d.low <= p[name] <= d.high, (name, p[name], d.low, d.high)
    variant = p["pcom_variant"]
    d = SIDE_PARAMETERS[f"pcom_diameter_{variant}_mm"][side]
    assert d.low <= p["pcom_diameter_mm"] <= d.high
    if variant == "hypoplastic":
        assert p["pcom_diameter_mm"] < 1.0
    if variant == "fetal":  # PComm >= P1 by definition
        assert p["p1_diameter_mm"] < p["pcom_diameter_mm"]


@settings(max_examples=12)
@given(seed=st.integers(0, 2**31 - 1), index=st.integers(0, 10_000))
def test_every_parameter_within_its_range(seed, index):
    patient, _ = sample_patient(seed, index, build_mesh=False)
    _check_side(patient.left, 0)
    _check_side(patient.right, 1)
    for name, d in SHARED_PARAMETERS.items():
        assert d.low <= patient.shared[name] <= d.high
    for key, value in patient.derived.items():
        base = key.removeprefix("left_").removeprefix("right_")
        if base in DERIVED_RANGES:
            lo, hi, _ = DERIVED_RANGES[base]
            assert lo <= value <= hi, (key, value)
    assert patient.attempts == len(patient.rejections) + 1


def test_truncated_normal_and_triangular_draws_have_their_closed_form_means():
    rng = np.random.default_rng(7)
    n = 1000
    tn = Distribution("x", "truncnorm", (48.1, 13.7), 20.7, 75.5, "deg", "")
    a, b = (tn.low - 48.1) / 13.7, (tn.high - 48.1) / 13.7
    # closed form of the truncated normal's mean
    mean_tn = 48.1 + 13.7 * (norm.pdf(a) - norm.pdf(b)) / (norm.cdf(b) - norm.cdf(a))
    x = np.array([tn.draw(rng) for _ in range(n)])
    assert x.min() >= tn.low and x.max() <= tn.high
    assert abs(x.mean() - mean_tn) < 4 * x.std() / math.sqrt(n)
    tri = Distribution("y", "triangular", (13.4, 15.3, 19.0), 13.4, 19.0, "mm", "")
    y = np.array([tri.draw(rng) for _ in range(n)])
    assert abs(y.mean() - (13.4 + 15.3 + 19.0) / 3) < 4 * y.std() / math.sqrt(n)


def test_a_patient_depends_only_on_seed_and_index():
    a, _ = sample_patient(3, 17, build_mesh=False)
    b, _ = sample_patient(3, 17, build_mesh=False)
    c, _ = sample_patient(3, 18, build_mesh=False)
    assert a.row() == b.row()
    assert a.row() != c.row()


@pytest.fixture(scope="module")
def patients(tmp_path_factory):
    out = tmp_path_factory.mktemp("population")
    built = []
    for index in (0, 1):
        patient, mesh = sample_patient(11, index)
        files = write_patient(mesh, out)
        built.append((patient, mesh, files))
    return built


def test_mesh_closed_except_at_its_ports(patients):
    for patient, mesh, files in patients:
        layout = patient.layout()
        f = mesh.faces
        edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
        _, counts = np.unique(edges, axis=0, return_counts=True)
        assert set(counts.tolist()) <= {1, 2}  # manifold: no edge in three faces
        vessel = load_vessel(files["stl"])  # the library's own port finder
        assert len(vessel.ports) == EXPECTED_PORTS
        ends = {}
        for v in layout.vessels:  # every open end of the layout: (centre, radius)
            for which, kind in (("start", v.start), ("end", v.end)):
                if kind == "port":
                    s = 0.0 if which == "start" else v.curve.length
                    ends[f"{v.name}:{which}"] = (v.curve.point(s), float(v.radius(s)))
        assert len(ends) == EXPECTED_PORTS
        for name, (centre, radius) in ends.items():
            d = [np.linalg.norm(p.centre - centre) for p in vessel.ports]
            k = int(np.argmin(d))
            assert d[k] < 0.02 * radius, name
            # a regular polygon of the tube's ring: mean vertex distance = radius
            assert vessel.ports[k].radius == pytest.approx(radius, rel=1e-6), name
        vc, fc, _ = vessel.capped()
        capped = trimesh.Trimesh(vc, fc, process=True)
        assert capped.is_watertight
        assert capped.volume > 0
        assert len(trimesh.graph.connected_components(capped.face_adjacency)) == 1


def test_landmarks_on_the_lumen(patients):
    for patient, mesh, _files in patients:
        layout = patient.layout()
        exact = exact_centerlines(layout, spacing_mm=0.05)
        vessel = load_vessel(_files["stl"])
        vc, fc, _ = vessel.capped()
        for name, p in mesh.landmarks.items():
            # on a vessel's exact centerline ...
            dist = min(float(np.min(np.linalg.norm(pts - p, axis=1)))
                       for pts, _ in exact.values())
            assert dist < 0.03, name
            if name in PORT_LANDMARKS:
                # ... at the centre of an open end
                assert min(np.linalg.norm(q.centre - p) for q in vessel.ports) < 0.02, name
            else:
                # ... inside the closed surface, not near the wall
                w = igl.fast_winding_number(vc, fc, np.ascontiguousarray(p[None, :]))
                assert w[0] > 0.5, name
                wall = trimesh.proximity.closest_point(
                    trimesh.Trimesh(vessel.vertices, vessel.faces, process=False), p[None, :])[1]
                assert wall[0] > 0.2, name


def _check_diameters(p: dict) -> None:
    # a vessel is never wider than the one it leaves or joins (a fetal PComm excepted)
    assert p["ica_terminus_diameter_mm"] <= p["ica_cavernous_diameter_mm"]
    assert p["m1_diameter_mm"] <= p["ica_terminus_diameter_mm"]
    assert p["a1_diameter_mm"] <= p["ica_terminus_diameter_mm"]
    if p["pcom_variant"] == "fetal":
        assert p["pcom_diameter_mm"] > p["p1_diameter_mm"]
    else:
        assert p["pcom_diameter_mm"] <= min(p["p1_diameter_mm"], p["p2_diameter_mm"])


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), index=st.integers(0, 10_000))
def test_diameters_correlated_and_drawn_lengths_and_angles_met(seed, index):
    patient, _ = sample_patient(seed, index, build_mesh=False)
    for side in ("left", "right"):
        p = getattr(patient, side)
        _check_diameters(p)
        # drawn, not derived: the layout meets the P2 length and the ACA takeoff drawn
        assert patient.derived[f"{side}_p2_length_mm"] == pytest.approx(p["p2_length_mm"],
                                                                        abs=1e-5)
        assert patient.derived[f"{side}_aca_takeoff_deg"] == pytest.approx(
            p["aca_takeoff_deg"], abs=1e-6)
        assert 11.0 <= p["p2_length_mm"] <= 26.0  # Uz 2019: 20.1 (11-26) mm
        assert 100 - 2 * 10.7 <= p["aca_takeoff_deg"] <= 100 + 2 * 10.7


def test_accepted_population_keeps_the_published_centres():
    """Rejection (invalid anatomies) must not move the ACA takeoff or the P2 length off
    their published centres: the truncated normal's mean is 100 deg by symmetry, the
    triangular's (11 + 20.1 + 26) / 3 = 19.03 mm; M1 and terminus are positively
    correlated (conditional truncation)."""
    sides = []
    for index in range(120):
        patient, _ = sample_patient(21, index, build_mesh=False)
        sides += [(patient.left, patient.derived["left_aca_takeoff_deg"]),
                  (patient.right, patient.derived["right_aca_takeoff_deg"])]
    aca = np.array([a for _, a in sides])
    p2 = np.array([p["p2_length_mm"] for p, _ in sides])
    n = len(sides)
    assert abs(aca.mean() - 100.0) < 4 * aca.std() / math.sqrt(n)
    assert abs(p2.mean() - (11 + 20.1 + 26) / 3) < 4 * p2.std() / math.sqrt(n)
    m1 = np.array([p["m1_diameter_mm"] for p, _ in sides])
    te = np.array([p["ica_terminus_diameter_mm"] for p, _ in sides])
    assert np.corrcoef(m1, te)[0, 1] > 0.1


def test_a1_landmark_makes_the_window_end_in_the_a1(patients):
    """ica_a1 ends inside the A1: its last bifurcation is the ICA terminus, so the
    default window ends 5 mm into the A1 (not past the ACoA, as ica_aca's does)."""
    from anatomy import target_from_vessel

    patient, mesh, files = patients[0]
    layout = patient.layout()
    terminus = next(j.position for j in layout.junctions if j.name == "ica-terminus")
    aca = layout.vessel("aca").curve
    s_aj = aca.nearest_s(next(j.position for j in layout.junctions if j.name == "a1-a2"))
    np.testing.assert_allclose(mesh.landmarks["a1"], aca.point(0.6 * s_aj), atol=1e-12)
    target = target_from_vessel(files["stl"], path="ica_a1", progress=False)
    w = target.window
    assert w.s_end - w.bifurcation_s == pytest.approx(5.0, abs=1e-9)
    path = target.path.path
    at = np.array([np.interp(w.bifurcation_s, path.s, path.points[:, k]) for k in range(3)])
    # the separation point lies just past the terminus (within the ICA's radius)
    assert np.linalg.norm(at - terminus) < 0.5 * patient.left["ica_terminus_diameter_mm"] + 1.0

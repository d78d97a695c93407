"""The production engine against MuJoCo's flex rod on the benchmark tubes (issue 18).

The criterion of the issue: the same branch on at least 11 of 12 rolls of the Y and of the
bent tube, and the distal end within 0.5 mm at the end of the insertion. Here a subset of
4 rolls per tube (the full 12 are in ``benchmarks/bench_crosscheck.py``): at most one may
differ in branch, every agreeing roll's distal end within 0.5 mm. The MuJoCo model itself
is checked first: its rod against beam theory, its wall of ring pieces against the tubes.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

pytest.importorskip("mujoco", reason="mujoco (a test extra) is not installed: "
                                     "pip install -e '.[test]'")

from navigation import bent_tube, y_bifurcation  # noqa: E402
from navigation.crosscheck.compare import (  # noqa: E402
    TIP_TOLERANCE_MM,
    compare_roll,
    note_wire,
)
from navigation.crosscheck.mujoco_flex import (  # noqa: E402
    cantilever_deflection_mm,
    scene_lines,
    scene_walls,
)

INSERT_MM = 45.0  # past every decision of the production engine on both tubes (<= 42.5 mm)
Y_ROLLS_DEG = (0.0, 90.0, 150.0, 270.0)
BENT_ROLLS_DEG = (0.0, 90.0, 180.0, 270.0)


# -- the cross-check engine itself ---------------------------------------------------------
def test_flex_rod_cantilever_matches_beam_theory():
    """Tip load on the MuJoCo rod: PL^3/3EI for the soft tip alone, and the stepped
    cantilever (shaft EI_s over the first 10 mm, tip EI_t over the distal 20 mm):
    P/3 ((L^3 - l^3)/EI_s + l^3/EI_t). Small loads (deflection < 1.5 % of L)."""
    _tip, mech = note_wire()
    p = 1e-4
    assert cantilever_deflection_mm(mech, 20.0, p) == pytest.approx(
        p * 20.0**3 / (3 * mech.ei_tip_n_mm2), rel=0.01)
    stepped = p / 3 * ((30.0**3 - 20.0**3) / mech.ei_shaft_n_mm2
                       + 20.0**3 / mech.ei_tip_n_mm2)
    assert cantilever_deflection_mm(mech, 30.0, p) == pytest.approx(stepped, rel=0.01)
    stiff = dataclasses.replace(mech, ei_tip_n_mm2=mech.ei_shaft_n_mm2)
    assert cantilever_deflection_mm(stiff, 20.0, 1e-3) == pytest.approx(
        1e-3 * 20.0**3 / (3 * mech.ei_shaft_n_mm2), rel=0.01)


def _segment_distance(points: np.ndarray, line: np.ndarray) -> np.ndarray:
    """Brute force: distance (mm) from each point (m, 3) to the polyline (k, 3)."""
    a, ab = line[:-1], np.diff(line, axis=0)
    t = np.clip(np.einsum("mkj,kj->mk", points[:, None] - a[None], ab)
                / np.einsum("kj,kj->k", ab, ab), 0.0, 1.0)
    foot = a[None] + t[..., None] * ab[None]
    return np.linalg.norm(points[:, None] - foot, axis=2).min(axis=1)


def _in_any_box(points: np.ndarray, walls) -> np.ndarray:
    """Whether each point (m, 3) is inside one of the boxes (those near it are tested)."""
    from scipy.spatial import cKDTree

    reach = float(np.linalg.norm(walls.half_sizes, axis=1).max())
    near = cKDTree(walls.centers).query_ball_point(points, reach)
    out = np.zeros(len(points), bool)
    for i, boxes in enumerate(near):
        if not boxes:
            continue
        b = np.asarray(boxes)
        local = np.einsum("bji,bj->bi", walls.rotations[b], points[i] - walls.centers[b])
        out[i] = bool((np.abs(local) <= walls.half_sizes[b] + 1e-9).all(axis=1).any())
    return out


@pytest.mark.parametrize("make", [y_bifurcation, bent_tube], ids=["Y", "bent"])
def test_ring_pieces_wall_the_tubes_and_leave_junctions_open(make):
    """Points inside any tube (0.06 mm clear of its surface) are in no wall piece; points
    of the wall (0.07 to 0.95 mm outside one tube, beyond the corners of the 12-gon that
    circumscribes it, r / cos 15 deg = r + 0.053 mm, and 0.45 mm clear of every other
    tube) are all in one, so the wire can leave the lumen only through holes smaller than
    it."""
    scene = make()
    walls = scene_walls(scene)
    # centerlines every 0.5 mm (chord error on the 8 mm bend 0.004 mm, within the margins)
    lines = [c[np.unique(np.r_[np.arange(0, len(c), 5), len(c) - 1])]
             for c, _r in scene_lines(scene)]
    radius = scene_lines(scene)[0][1][0]
    rng = np.random.default_rng(18)
    inside, wall = [], []
    for c in lines:
        k = rng.integers(0, len(c) - 1, 3000)
        t = rng.random(3000)
        centre = c[k] + t[:, None] * (c[k + 1] - c[k])
        d = rng.normal(size=(3000, 3))
        tangent = (c[k + 1] - c[k]) / np.linalg.norm(c[k + 1] - c[k], axis=1)[:, None]
        d -= np.einsum("ij,ij->i", d, tangent)[:, None] * tangent
        d /= np.linalg.norm(d, axis=1)[:, None]
        inside.append(centre + d * (rng.random(3000) * (radius - 0.06))[:, None])
        wall.append(centre + d * (radius + 0.07 + 0.88 * rng.random(3000))[:, None])
    inside, wall = np.vstack(inside), np.vstack(wall)
    dist = np.stack([_segment_distance(wall, c) for c in lines], axis=1)
    wall = wall[dist.min(axis=1) >= radius + 0.07]
    dist = np.stack([_segment_distance(wall, c) for c in lines], axis=1)
    # clear of every other tube: only the nearest tube is within reach
    second = np.sort(dist, axis=1)[:, 1] if dist.shape[1] > 1 else np.full(len(wall), np.inf)
    wall = wall[second >= radius + 0.45]
    assert len(wall) > 1000
    assert not _in_any_box(inside, walls).any()
    assert _in_any_box(wall, walls).all()


# -- the two engines on the benchmark tubes --------------------------------------------------
def _rows(make, rolls_deg):
    scene = make()
    tip, mech = note_wire()
    walls = scene_walls(scene)
    return [compare_roll(scene, tip, mech, np.deg2rad(r), INSERT_MM, walls=walls)[0]
            for r in rolls_deg]


@pytest.fixture(scope="module")
def y_rows():
    return _rows(y_bifurcation, Y_ROLLS_DEG)


@pytest.fixture(scope="module")
def bent_rows():
    return _rows(bent_tube, BENT_ROLLS_DEG)


def _check(rows):
    differ = [r["roll_deg"] for r in rows if not r["same_branch"]]
    assert len(differ) <= 1, f"branches differ at rolls {differ}: {rows}"
    for r in rows:
        # the ring pieces held the MuJoCo wire (brief soft-contact overshoots when the tip
        # snaps along the wall reach 0.15 mm; an escape through a hole is millimetres)
        assert r["mujoco_outside_mm"] < 0.2, r
        assert abs(r["mujoco_inserted_mm"] - INSERT_MM) < 0.1, r
        if r["same_branch"]:
            assert r["tip_distance_mm"] <= TIP_TOLERANCE_MM, r


def test_y_bifurcation_same_branch_and_tip(y_rows):
    """Rolled towards the side branch (90, 150 deg) both engines enter it, away from it
    (0, 270 deg) both go straight on: both branches are reached, so agreement is not
    one branch for every roll."""
    _check(y_rows)
    outcomes = {r["production"] for r in y_rows} | {r["mujoco"] for r in y_rows}
    assert {"success:side", "wrong_branch:straight"} <= outcomes


def test_bent_tube_same_outcome_and_tip(bent_rows):
    _check(bent_rows)
    assert all(r["production"] == "success:tube" for r in bent_rows)

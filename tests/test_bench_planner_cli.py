"""Section 7 of benchmarks/bench_planner.py (issue 21, section 4): the reference set through
plan-tip, re-evaluated with the benchmark's own forward model and exactly 2 mm feeds."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]


def _bench():
    spec = importlib.util.spec_from_file_location(
        "bench_planner", REPO / "benchmarks" / "bench_planner.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_independent_model_matches_closed_forms():
    b = _bench()
    theta, n, l = math.radians(7.2632), 10, 2.0
    # a C shape (every roll 0, one pinch each): its chord is the paper's equation
    pts = b.independent_points([1] * n, [0.0] * n, theta, l)
    chord = l * math.sin(n * theta / 2) / math.sin(theta / 2)
    assert float(np.linalg.norm(pts[-1] - pts[0])) == pytest.approx(chord, abs=1e-12)
    # it stays in one plane and bends towards -y at roll 0 (docs/conventions.md)
    assert np.all(np.abs(pts[:, 0]) < 1e-12) and pts[-1, 1] < 0
    # a straight wire, then the best rotation about +z undoes a turn exactly
    turn = math.radians(33)
    rz = np.array([[math.cos(turn), -math.sin(turn), 0], [math.sin(turn), math.cos(turn), 0],
                   [0, 0, 1]])
    assert b.rms_best_z_rotation(pts, pts @ rz.T) == pytest.approx(0.0, abs=1e-12)
    # resampling a polyline every 2 mm of its own length
    line = np.column_stack([np.zeros(5), np.zeros(5), [0, 1, 5, 12, 20.0]])
    np.testing.assert_allclose(b.target_every(line, 2.0, 10)[:, 2], np.arange(11) * 2.0)


def test_reference_targets_through_the_cli(shared_dir):
    b = _bench()
    folder = shared_dir / "data" / "planner_reference"
    rows = b.cli_reference_section(folder, names=["p00", "p18"])
    for r in rows:
        assert r["feeds_mm"] == [2.0] * 10  # 640 stage steps each, as asked
        assert r["ratio"] <= 1.03
        # the plan's own RMS is its RMS against the whole target
        assert r["plan_own_rms_mm"] == pytest.approx(r["cli_rms_mm"], abs=1e-4)

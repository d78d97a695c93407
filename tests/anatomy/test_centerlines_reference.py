"""The built-in extraction against VMTK's reference centerlines on real meshes.

Criteria of the issue: mean distance <= 0.1 mm; 95% of points within max(0.15 mm, 25% of
the local radius); path lengths within 2% (each VMTK line's appended first and last
point dropped first). Skips when ../shared is absent.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from anatomy.centerlines import compare_line, extract_centerlines, port_path, read_lines_csv
from anatomy.mesh import load_vessel

CASES = [("cerebral_ica_tree", "mm"), ("aneurisk_c0015_artery", "mm"),
         ("aorta_open_ends", "mm"), ("carotid_bifurcation_metres", "m")]


@pytest.mark.parametrize(("name", "units"), CASES)
def test_against_vmtk_reference(shared_data, name, units):
    meshes, ref = shared_data
    scale = 1000.0 if units == "m" else 1.0
    vessel = load_vessel(meshes / f"{name}.stl", units=units)
    summary = json.loads((ref / f"{name}_summary.json").read_text())

    def port_at(c):
        return int(np.argmin([np.linalg.norm(p.centre - np.array(c) * scale)
                              for p in vessel.ports]))

    inlet = port_at(summary["profiles"][summary["inlet"]]["centre"])
    net = extract_centerlines(vessel, inlet=inlet)
    assert net.n_rings() == 0
    lines = read_lines_csv(ref / f"{name}_centerlines.csv")
    assert len(lines) == len(summary["targets"])
    for k, (pts, rad) in enumerate(lines):
        target = port_at(summary["profiles"][summary["targets"][k]]["centre"])
        c = compare_line(pts[1:-1] * scale, rad[1:-1] * scale, port_path(net, inlet, target))
        assert c.mean <= 0.1, (k, c)
        assert c.within_tolerance >= 0.95, (k, c)
        assert abs(c.length_error) <= 0.02, (k, c)


def test_vmtk_summary_ports_match_ours(shared_data):
    meshes, ref = shared_data
    vessel = load_vessel(meshes / "cerebral_ica_tree.stl")
    summary = json.loads((ref / "cerebral_ica_tree_summary.json").read_text())
    assert len(vessel.ports) == len(summary["profiles"])
    for prof in summary["profiles"]:
        d = [np.linalg.norm(p.centre - np.array(prof["centre"])) for p in vessel.ports]
        p = vessel.ports[int(np.argmin(d))]
        assert min(d) < 0.1  # VMTK averages the vertices; we weight by edge length
        assert p.radius == pytest.approx(prof["mean_radius"], rel=0.02)

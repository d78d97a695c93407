"""The optional VMTK backend (runs vmtkCenterlines in a Python with vmtk), when present."""

from __future__ import annotations

import numpy as np
import pytest

from anatomy import BackendUnavailableError
from anatomy.centerlines import compare_line, extract_centerlines, find_vmtk_python, port_path
from anatomy.mesh import load_vessel


def test_vmtk_backend_agrees_with_the_builtin(shared_data):
    if find_vmtk_python() is None:
        pytest.skip("no Python with vmtk found (python3.12 -m venv .venv312 && "
                    ".venv312/bin/pip install vmtk, or set TIPPLAN_VMTK_PYTHON)")
    meshes, _ = shared_data
    vessel = load_vessel(meshes / "aneurisk_c0015_artery.stl")
    ours = extract_centerlines(vessel, inlet=0)
    theirs = extract_centerlines(vessel, backend="vmtk", inlet=0)
    assert theirs.backend == "vmtk"
    for target in (1, 2):
        ref = port_path(theirs, 0, target)
        radii = [b.radii for b in theirs.branches]
        r_min = min(float(r.min()) for r in radii)
        c = compare_line(ref, np.full(len(ref), r_min), port_path(ours, 0, target))
        assert c.mean <= 0.1
        assert abs(c.length_error) <= 0.02


def test_missing_vmtk_is_a_clear_error(monkeypatch, make_tube):
    from anatomy.centerlines import _vmtk
    from anatomy.mesh import surface_from_arrays

    monkeypatch.setattr(_vmtk, "find_vmtk_python", lambda explicit=None: None)
    m = make_tube()
    with pytest.raises(BackendUnavailableError, match="pip install vmtk"):
        extract_centerlines(surface_from_arrays(m.vertices, m.faces), backend="vmtk")

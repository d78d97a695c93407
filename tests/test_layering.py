"""The arrows run one way: plancore imports neither anatomy, robot nor the CLI, and no
core package pulls in matplotlib at import time."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

CORE = {
    "plancore": ("plancore", "plancore.planner", "plancore.calibration",
                 "plancore.paper_validation", "plancore.execution", "plancore.robust"),
    "anatomy": ("anatomy",),
    "robot": ("robot",),
    "cohort": ("cohort",),
    "navigation": ("navigation",),
}
FORBIDDEN = {
    "plancore": {"anatomy", "robot", "tipplan_cli", "cohort", "navigation", "matplotlib"},
    "anatomy": {"robot", "tipplan_cli", "cohort", "navigation", "matplotlib"},
    "robot": {"anatomy", "tipplan_cli", "cohort", "navigation", "matplotlib"},
    # above plancore and anatomy; plotting and the cross-check engine load on use
    "navigation": {"tipplan_cli", "cohort", "robot", "matplotlib", "plotly", "mujoco"},
    # the study runner: only the CLI imports it; dask, pandas and figures load on use
    "cohort": {"tipplan_cli", "matplotlib", "distributed", "pandas"},
}


@pytest.mark.parametrize("package", sorted(CORE))
def test_package_imports_only_downstream(package):
    code = ("import json, sys\n" + "".join(f"import {m}\n" for m in CORE[package])
            + "print(json.dumps(sorted({m.split('.')[0] for m in sys.modules})))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    loaded = set(json.loads(out))
    assert not loaded & FORBIDDEN[package], f"{package} imports {loaded & FORBIDDEN[package]}"

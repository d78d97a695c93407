"""Optional second backend: VMTK's own vmtkCenterlines, run in a separate Python.

vmtk 1.5.2 on the package index needs Python >= 3.12 (it brings vtk 9.6); tipplan runs on
3.11 too, so VMTK is never imported here. An interpreter with vmtk is found from
``TIPPLAN_VMTK_PYTHON``, or a ``.venv312`` beside the project, or ``python3.12`` on PATH,
and the worker script runs there. Never a hard dependency: without it this backend
raises BackendUnavailableError and "auto" uses the built-in extraction.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from .._errors import BackendUnavailableError, CenterlineError
from ..mesh import VesselMesh
from ._merge import network_from_polylines
from ._network import CenterlineNetwork

ENV_VAR = "TIPPLAN_VMTK_PYTHON"
_WORKER = Path(__file__).with_name("_vmtk_worker.py")
_TIMEOUT_S = 1800


def _candidates() -> list[str]:
    out = []
    if os.environ.get(ENV_VAR):
        out.append(os.environ[ENV_VAR])
    here = Path(__file__).resolve()
    for up in here.parents[:4]:
        for name in (".venv312", ".venv-vmtk"):
            cand = up / name / "bin" / "python"
            if cand.is_file():
                out.append(str(cand))
    which = shutil.which("python3.12")
    if which:
        out.append(which)
    return out


def _has_vmtk(python: str) -> bool:
    try:
        r = subprocess.run([python, "-c", "import vmtk.vmtkscripts"], capture_output=True,
                           timeout=120, check=False)
    except (OSError, subprocess.TimeoutExpired):
        return False
    return r.returncode == 0


def find_vmtk_python(explicit: str | None = None) -> str | None:
    """Path of a Python interpreter that can import vmtk, or None."""
    if explicit:
        return explicit if _has_vmtk(explicit) else None
    for cand in _candidates():
        if _has_vmtk(cand):
            return cand
    return None


@dataclass(frozen=True)
class VmtkRun:
    """Raw output of one vmtkCenterlines run (mm), and its wall time in that process."""

    lines: list[tuple[np.ndarray, np.ndarray]]
    seconds: float
    vmtk_version: str
    vtk_version: str
    target_ports: list[int]  # port index of each line's target, in line order


def run_vmtk_centerlines(vessel: VesselMesh, inlet: int, *, python: str | None = None
                         ) -> VmtkRun:
    """vmtkCenterlines from port ``inlet`` to every other port (profile seeds).

    Raises
    ------
    BackendUnavailableError
        No interpreter with vmtk, or the run failed.
    """
    py = find_vmtk_python(python)
    if py is None:
        raise BackendUnavailableError(
            "the VMTK backend needs vmtk in a Python >= 3.12: python3.12 -m venv .venv312 && "
            f".venv312/bin/pip install vmtk (or set {ENV_VAR}); use --backend voronoi otherwise")
    with tempfile.TemporaryDirectory(prefix="tipplan-vmtk-") as tmp:
        surf = Path(tmp) / "surface.stl"
        trimesh.Trimesh(vessel.vertices, vessel.faces, process=False).export(str(surf))
        req = {"surface": str(surf), "inlet": vessel.ports[inlet].centre.tolist(),
               "targets": [p.centre.tolist() for p in vessel.ports if p.index != inlet]}
        rq, ans = Path(tmp) / "request.json", Path(tmp) / "answer.json"
        rq.write_text(json.dumps(req), encoding="utf-8")
        try:
            r = subprocess.run([py, str(_WORKER), str(rq), str(ans)], capture_output=True,
                               text=True, timeout=_TIMEOUT_S, check=False)
        except subprocess.TimeoutExpired:
            raise BackendUnavailableError(f"vmtkCenterlines did not finish in {_TIMEOUT_S} s"
                                          ) from None
        if r.returncode != 0 or not ans.is_file():
            tail = (r.stderr or r.stdout).strip().splitlines()[-1:] or ["no output"]
            raise BackendUnavailableError(f"vmtkCenterlines failed: {tail[0][:200]}")
        data = json.loads(ans.read_text(encoding="utf-8"))
    # vmtkCenterlines writes one line per target seed, in the order the targets were given
    targets = [p.index for p in vessel.ports if p.index != inlet]
    lines, kept = [], []
    for ln, t in zip(data["lines"], targets, strict=False):
        if len(ln["points"]) >= 2:
            lines.append((np.array(ln["points"], dtype=float),
                          np.array(ln["radius"], dtype=float)))
            kept.append(t)
    return VmtkRun(lines, float(data["seconds"]), data["vmtk_version"], data["vtk_version"],
                   kept)


def extract_vmtk(vessel: VesselMesh, *, inlet: int | None = None, python: str | None = None
                 ) -> CenterlineNetwork:
    """Centerline network from VMTK's lines (a tree: VMTK lines do not close rings)."""
    if len(vessel.ports) < 2:
        raise BackendUnavailableError("the VMTK backend needs at least two open vessel ends")
    start = 0 if inlet is None else inlet
    run = run_vmtk_centerlines(vessel, start, python=python)
    src = vessel.ports[start]
    short = []
    for (pts, _r), t in zip(run.lines, run.target_ports, strict=True):
        tgt = vessel.ports[t]
        if (np.linalg.norm(pts[0] - src.centre) > 2 * src.radius + 1.0
                or np.linalg.norm(pts[-1] - tgt.centre) > 2 * tgt.radius + 1.0):
            short.append(tgt.name)
    missing = [p.name for p in vessel.ports
               if p.index != start and p.index not in run.target_ports]
    if short or missing:
        raise CenterlineError(f"vmtkCenterlines did not connect {src.name} to "
                              f"{', '.join(short + missing)} (its backtracking stops short, "
                              "e.g. on rings); use the built-in backend (voronoi)")
    return network_from_polylines(run.lines, ports=vessel.ports, backend="vmtk", inlet=start)

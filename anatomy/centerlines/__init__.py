"""Vessel centerlines: extraction (built-in Voronoi/Dijkstra, or VMTK), the branch
network, centerline files, and comparison against a reference."""

from __future__ import annotations

from .._errors import CenterlineError
from ..mesh import VesselMesh
from ._compare import LineComparison, compare_line, point_to_polyline, port_path
from ._io import (
    CSV_COLUMNS,
    RADIUS_ARRAY_NAMES,
    read_centerlines,
    read_lines_csv,
    read_lines_vtp,
    vtk_available,
    write_centerlines_csv,
    write_centerlines_vtp,
)
from ._merge import network_from_polylines
from ._network import Branch, CenterlineNetwork, Location, NetworkPath, Node
from ._vmtk import VmtkRun, extract_vmtk, find_vmtk_python, run_vmtk_centerlines
from ._voronoi_backend import DEFAULT_SMOOTHING, DEFAULT_SPACING_MM, extract_voronoi

BACKENDS = ("voronoi", "vmtk")


def extract_centerlines(vessel: VesselMesh, *, backend: str = "voronoi",
                        inlet: int | None = None, seeds=None,
                        spacing_mm: float = DEFAULT_SPACING_MM,
                        smoothing: float = DEFAULT_SMOOTHING, progress: bool = False,
                        vmtk_python: str | None = None) -> CenterlineNetwork:
    """Centerline network of a vessel between its ports.

    Parameters
    ----------
    vessel : VesselMesh (mm)
    backend : "voronoi" (built in, default) or "vmtk" (needs vmtk in a Python >= 3.12)
    inlet : port index the minimal paths start from (default port0, the largest)
    seeds : extra end points, (3,) mm each (landmarks on a mesh without open ends)
    spacing_mm : point spacing along branches, mm (voronoi backend)
    smoothing : Gaussian width / median branch radius (voronoi backend)
    progress : show a progress bar on stderr
    vmtk_python : interpreter with vmtk (vmtk backend; default: searched)
    """
    if backend == "voronoi":
        return extract_voronoi(vessel, inlet=inlet, seeds=seeds, spacing_mm=spacing_mm,
                               smoothing=smoothing, progress=progress)
    if backend == "vmtk":
        return extract_vmtk(vessel, inlet=inlet, python=vmtk_python)
    raise CenterlineError(f"backend = {backend!r} is invalid; allowed: {', '.join(BACKENDS)}")


__all__ = [
    "BACKENDS",
    "CSV_COLUMNS",
    "DEFAULT_SMOOTHING",
    "DEFAULT_SPACING_MM",
    "RADIUS_ARRAY_NAMES",
    "Branch",
    "CenterlineNetwork",
    "LineComparison",
    "Location",
    "NetworkPath",
    "Node",
    "VmtkRun",
    "compare_line",
    "extract_centerlines",
    "extract_vmtk",
    "extract_voronoi",
    "find_vmtk_python",
    "network_from_polylines",
    "point_to_polyline",
    "port_path",
    "read_centerlines",
    "read_lines_csv",
    "read_lines_vtp",
    "run_vmtk_centerlines",
    "vtk_available",
    "write_centerlines_csv",
    "write_centerlines_vtp",
]

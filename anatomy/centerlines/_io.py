"""Centerline files: CSV (line_id, x, y, z, radius) and VTK PolyData (VTP) with a
``MaximumInscribedSphereRadius`` or ``Radius`` point array, as VMTK and 3D Slicer write.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from plancore.fileio import write_atomic

from .._errors import CenterlineError
from ..mesh import Port, unit_scale
from ._merge import is_branch_structured, network_from_branches, network_from_polylines
from ._network import CenterlineNetwork

RADIUS_ARRAY_NAMES = ("MaximumInscribedSphereRadius", "Radius", "radius")
CSV_COLUMNS = ("line_id", "x", "y", "z", "radius")

Lines = list[tuple[np.ndarray, np.ndarray]]


def read_lines_csv(path: str | Path) -> Lines:
    """Polylines from a CSV with columns x, y, z, radius and optionally line_id.

    Rows of one line_id form one polyline in file order (other columns are ignored,
    e.g. VMTK's point_idx and abscissa). Without line_id the file is one line.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise CenterlineError(f"centerlines {p}: cannot read ({exc})") from None
    rows = list(csv.DictReader(io.StringIO(text)))
    need = {"x", "y", "z", "radius"}
    if not rows or not need <= {(k or "").strip() for k in rows[0]}:
        raise CenterlineError(f"centerlines {p}: expected a CSV header with columns "
                              "x,y,z,radius (and optionally line_id)")
    lines: dict[str, list[list[float]]] = {}
    for i, row in enumerate(rows, start=2):
        r = {(k or "").strip(): v for k, v in row.items()}
        try:
            vals = [float(r["x"]), float(r["y"]), float(r["z"]), float(r["radius"])]
        except (TypeError, ValueError):
            raise CenterlineError(f"centerlines {p}: line {i}: x, y, z and radius must be "
                                  "numbers") from None
        if not np.all(np.isfinite(vals)) or vals[3] <= 0:
            raise CenterlineError(f"centerlines {p}: line {i}: non-finite value or radius <= 0")
        lines.setdefault(str(r.get("line_id", "0")).strip(), []).append(vals)
    out = []
    for rows_of_line in lines.values():
        a = np.array(rows_of_line)
        if len(a) >= 2:
            out.append((a[:, :3], a[:, 3]))
    if not out:
        raise CenterlineError(f"centerlines {p}: no line has two or more points")
    return out


def _import_vtk():
    """The vtk classes the centerline files need, from vtk's own modules: importing the
    whole ``vtk`` package loads every VTK library and takes seconds."""
    try:
        from vtkmodules.util.numpy_support import (  # noqa: PLC0415
            numpy_to_vtk,
            vtk_to_numpy,
        )
        from vtkmodules.vtkCommonCore import vtkObject, vtkPoints  # noqa: PLC0415
        from vtkmodules.vtkCommonDataModel import (  # noqa: PLC0415
            vtkCellArray,
            vtkPolyData,
            vtkPolyLine,
        )
        from vtkmodules.vtkIOLegacy import vtkPolyDataReader  # noqa: PLC0415
        from vtkmodules.vtkIOXML import (  # noqa: PLC0415
            vtkXMLPolyDataReader,
            vtkXMLPolyDataWriter,
        )
    except ImportError:
        raise CenterlineError("reading or writing VTP centerlines needs the optional 'vtk' "
                              "package: pip install 'tipplan[vtk]' (or use CSV)") from None
    vtk = SimpleNamespace(vtkObject=vtkObject, vtkPoints=vtkPoints, vtkCellArray=vtkCellArray,
                          vtkPolyData=vtkPolyData, vtkPolyLine=vtkPolyLine,
                          vtkPolyDataReader=vtkPolyDataReader,
                          vtkXMLPolyDataReader=vtkXMLPolyDataReader,
                          vtkXMLPolyDataWriter=vtkXMLPolyDataWriter, numpy_to_vtk=numpy_to_vtk)
    return vtk, vtk_to_numpy


def read_lines_vtp(path: str | Path) -> Lines:
    """Polylines of a VTP/VTK file with a radius point array (see RADIUS_ARRAY_NAMES)."""
    p = Path(path)
    if not p.is_file():
        raise CenterlineError(f"centerlines {p} does not exist")
    vtk, vtk_to_numpy = _import_vtk()
    vtk.vtkObject.GlobalWarningDisplayOff()  # our own error names a broken file
    reader = vtk.vtkXMLPolyDataReader() if p.suffix.lower() == ".vtp" else vtk.vtkPolyDataReader()
    reader.SetFileName(str(p))
    reader.Update()
    poly = reader.GetOutput()
    if poly is None or poly.GetNumberOfPoints() == 0 or poly.GetNumberOfLines() == 0:
        raise CenterlineError(f"centerlines {p}: no polylines found (broken file, or a surface?)")
    pts = vtk_to_numpy(poly.GetPoints().GetData()).astype(float)
    radius = None
    for name in RADIUS_ARRAY_NAMES:
        arr = poly.GetPointData().GetArray(name)
        if arr is not None:
            radius = vtk_to_numpy(arr).astype(float).reshape(len(pts), -1)[:, 0]
            break
    if radius is None:
        raise CenterlineError(f"centerlines {p}: no point array named "
                              f"{' or '.join(RADIUS_ARRAY_NAMES[:2])}")
    lines_ca = poly.GetLines()
    offsets = vtk_to_numpy(lines_ca.GetOffsetsArray()).astype(np.int64)
    conn = vtk_to_numpy(lines_ca.GetConnectivityArray()).astype(np.int64)
    out = []
    for a, b in zip(offsets[:-1], offsets[1:], strict=True):
        ids = conn[a:b]
        if len(ids) >= 2:
            out.append((pts[ids], radius[ids]))
    return out


def read_centerlines(path: str | Path, *, units: str = "mm", ports: list[Port] | None = None,
                     inlet: int | None = None) -> CenterlineNetwork:
    """A branch network from a centerline file made elsewhere (VMTK, 3D Slicer, this tool).

    Parameters
    ----------
    path : .csv (x, y, z, radius [, line_id]) or .vtp/.vtk (radius point array)
    units : the file's length unit (m, cm, mm); the network is in mm
    ports : the vessel's ports, to label the line ends that lie at them
    """
    p = Path(path)
    scale = unit_scale(units)
    suffix = p.suffix.lower()
    if suffix == ".csv":
        lines = read_lines_csv(p)
    elif suffix in (".vtp", ".vtk"):
        lines = read_lines_vtp(p)
    else:
        raise CenterlineError(f"centerlines {p}: unknown format {suffix!r}; use .csv or .vtp")
    lines = [(pt * scale, r * scale) for pt, r in lines]
    # files of branches (this tool's, vmtkBranchExtractor's split output) keep their
    # topology; overlapping lines (vmtkCenterlines' inlet-to-outlet lines) are merged
    build = network_from_branches if is_branch_structured(lines) else network_from_polylines
    return build(lines, ports=ports, backend=f"file:{p.name}", inlet=inlet)


def write_centerlines_csv(path: str | Path, network: CenterlineNetwork) -> Path:
    """Write every branch as one line: columns line_id, x, y, z, radius (mm)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CSV_COLUMNS)
    for b in network.branches:
        for (x, y, z), r in zip(b.points.tolist(), b.radii.tolist(), strict=True):
            w.writerow([b.id, f"{x:.5f}", f"{y:.5f}", f"{z:.5f}", f"{r:.5f}"])
    return write_atomic(path, buf.getvalue())


def vtk_available() -> bool:
    """Whether the optional vtk package can be imported."""
    try:
        _import_vtk()
    except CenterlineError:
        return False
    return True


def write_centerlines_vtp(path: str | Path, network: CenterlineNetwork) -> Path:
    """Write the branches as VTK PolyData lines with ``MaximumInscribedSphereRadius``.

    Raises CenterlineError when vtk is not installed.
    """
    vtk, _ = _import_vtk()
    numpy_to_vtk = vtk.numpy_to_vtk
    pts_all = np.vstack([b.points for b in network.branches])
    rad_all = np.concatenate([b.radii for b in network.branches])
    points = vtk.vtkPoints()
    points.SetData(numpy_to_vtk(np.ascontiguousarray(pts_all), deep=True))
    cells = vtk.vtkCellArray()
    k = 0
    for b in network.branches:
        line = vtk.vtkPolyLine()
        ids = line.GetPointIds()
        ids.SetNumberOfIds(len(b.points))
        for j in range(len(b.points)):
            ids.SetId(j, k + j)
        cells.InsertNextCell(line)
        k += len(b.points)
    poly = vtk.vtkPolyData()
    poly.SetPoints(points)
    poly.SetLines(cells)
    arr = numpy_to_vtk(np.ascontiguousarray(rad_all), deep=True)
    arr.SetName("MaximumInscribedSphereRadius")
    poly.GetPointData().AddArray(arr)
    writer = vtk.vtkXMLPolyDataWriter()
    writer.SetInputData(poly)
    writer.SetWriteToOutputString(True)
    writer.SetDataModeToAscii()
    writer.Write()
    return write_atomic(path, writer.GetOutputString())

"""VTP (XML PolyData) and legacy VTK polydata readers, through vtk when it is installed."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .._errors import MeshFileError
from ._registry import RawMesh, register_reader, stated_space_in_header


def import_vtk():
    """The ``vtk`` module, or MeshFileError naming the extra to install."""
    try:
        import vtk  # noqa: PLC0415 - optional dependency, imported only when needed
    except ImportError:
        raise MeshFileError("reading VTK/VTP files needs the optional 'vtk' package: "
                            "pip install 'tipplan[vtk]' (or convert the mesh to STL)") from None
    return vtk


def _field_space(poly) -> str | None:
    fd = poly.GetFieldData()
    if fd is None:
        return None
    for i in range(fd.GetNumberOfArrays()):
        arr = fd.GetAbstractArray(i)
        if arr is not None and (arr.GetName() or "").upper() == "SPACE" \
                and arr.GetNumberOfValues() > 0:
            value = str(arr.GetVariantValue(0).ToString()).upper()
            if value in ("RAS", "LPS"):
                return value
    return None


@register_reader((".vtp", ".vtk"), "vtk")
def read_with_vtk(path: Path) -> RawMesh:
    """Read polygonal data, triangulate it, and return its points and triangles."""
    vtk = import_vtk()
    # broken files are reported by our own error, not by vtk's output window
    vtk.vtkObject.GlobalWarningDisplayOff()
    if path.suffix.lower() == ".vtp":
        reader = vtk.vtkXMLPolyDataReader()
    else:
        reader = vtk.vtkPolyDataReader()
    reader.SetFileName(str(path))
    reader.Update()
    poly = reader.GetOutput()
    if poly is None or poly.GetNumberOfPoints() == 0:
        raise MeshFileError(f"mesh file {path}: cannot be read as VTK polydata (empty or "
                            "broken file?)")
    tri = vtk.vtkTriangleFilter()
    tri.SetInputData(poly)
    tri.PassLinesOff()
    tri.PassVertsOff()
    tri.Update()
    out = tri.GetOutput()
    from vtk.util.numpy_support import vtk_to_numpy  # noqa: PLC0415

    pts = vtk_to_numpy(out.GetPoints().GetData()).astype(float)
    polys = out.GetPolys()
    if polys is None or polys.GetNumberOfCells() == 0:
        raise MeshFileError(f"mesh file {path}: no polygons found (is it a centerline file?)")
    # after vtkTriangleFilter every cell is a triangle: connectivity is 3 ids per cell
    faces = vtk_to_numpy(polys.GetConnectivityArray()).astype(np.int64).reshape(-1, 3)
    space = _field_space(poly) or stated_space_in_header(path)
    return RawMesh(pts, faces, space, "vtk")

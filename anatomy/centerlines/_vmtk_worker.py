"""Run vmtkCenterlines on a surface; executed in the Python that has vmtk installed.

Not imported by tipplan: ``anatomy.centerlines._vmtk`` runs this file as a script in a
separate interpreter (vmtk needs Python >= 3.12), reading a JSON request on argv[1] and
writing a JSON answer to argv[2]. Standard library and vmtk/vtk only.

Request: {"surface": STL path, "inlet": [x, y, z], "targets": [[x, y, z], ...]}
(port centres, mm). Answer: {"lines": [{"points": [...], "radius": [...]}],
"seconds": wall time of vmtkCenterlines alone, "vmtk_version": str, "vtk_version": str}.
"""

import json
import sys
import time


def main() -> int:
    with open(sys.argv[1], encoding="utf-8") as fh:
        req = json.load(fh)
    import vtk
    from vmtk import vmtkscripts, vtkvmtk

    reader = vtk.vtkSTLReader()
    reader.SetFileName(req["surface"])
    reader.Update()
    cleaner = vtk.vtkCleanPolyData()
    cleaner.SetInputConnection(reader.GetOutputPort())
    cleaner.Update()
    tri = vtk.vtkTriangleFilter()
    tri.SetInputConnection(cleaner.GetOutputPort())
    tri.Update()
    surface = tri.GetOutput()
    # the profile ids vmtkCenterlines uses are the order of its capper's cap centres
    capper = vtkvmtk.vtkvmtkCapPolyData()
    capper.SetInputData(surface)
    capper.SetDisplacement(0.0)
    capper.SetInPlaneDisplacement(0.0)
    capper.Update()
    capped = capper.GetOutput()
    ids = capper.GetCapCenterIds()
    centres = [capped.GetPoint(ids.GetId(i)) for i in range(ids.GetNumberOfIds())]

    def nearest(p):
        return min(range(len(centres)),
                   key=lambda i: sum((centres[i][k] - p[k]) ** 2 for k in range(3)))

    source = nearest(req["inlet"])
    targets = [nearest(t) for t in req["targets"]]
    cl = vmtkscripts.vmtkCenterlines()
    cl.Surface = surface
    cl.SeedSelectorName = "profileidlist"
    cl.SourceIds = [source]
    cl.TargetIds = targets
    cl.AppendEndPoints = 0
    cl.Quiet = 1
    t0 = time.perf_counter()
    cl.Execute()
    seconds = time.perf_counter() - t0
    out = cl.Centerlines
    radius = out.GetPointData().GetArray("MaximumInscribedSphereRadius")
    lines = []
    for c in range(out.GetNumberOfCells()):
        cell = out.GetCell(c)
        pids = [cell.GetPointId(j) for j in range(cell.GetNumberOfPoints())]
        lines.append({"points": [list(out.GetPoint(i)) for i in pids],
                      "radius": [radius.GetValue(i) for i in pids]})
    try:
        from importlib.metadata import version
        vmtk_version = version("vmtk")
    except Exception:  # noqa: BLE001 - metadata missing in odd installs; not essential
        vmtk_version = "unknown"
    answer = {"lines": lines, "seconds": seconds, "vmtk_version": vmtk_version,
              "vtk_version": vtk.vtkVersion.GetVTKVersion(), "targets": targets,
              "source": source}
    with open(sys.argv[2], "w", encoding="utf-8") as fh:
        json.dump(answer, fh)
    return 0


if __name__ == "__main__":
    sys.exit(main())

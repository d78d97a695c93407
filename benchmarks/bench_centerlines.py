"""Centerline extraction: this project's built-in method against VMTK, same meshes, same run.

For every mesh (the real ones in ../shared/data/meshes and the bundled phantom) it times
``anatomy.centerlines.extract_centerlines`` (capping, Delaunay, winding numbers, paths,
smoothing, radii; mesh loading not included) and vmtkCenterlines (run in a Python with
vmtk, timed inside that process around ``Execute``, which includes VMTK's own cleaning and
capping), from the largest port to every other port. Accuracy: distance from VMTK's line
points to our path between the same ports (mean, 95th percentile, fraction within
max(0.15 mm, 25% of the local radius)) and the relative path length difference.

    python benchmarks/bench_centerlines.py [--vmtk-python PATH] [--repeats 3]

Prints a table and writes benchmarks/results/bench_centerlines.json. Speed is reported
as the ratio of our time to VMTK's time measured in this run (goal <= 0.5x).
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from anatomy.centerlines import (
    compare_line,
    extract_centerlines,
    find_vmtk_python,
    point_to_polyline,
    port_path,
    run_vmtk_centerlines,
)
from anatomy.mesh import load_vessel
from anatomy.phantom import bundled_mesh_path
from plancore.fileio import write_atomic

REPO = Path(__file__).resolve().parents[1]
SHARED_MESHES = REPO.parent / "shared" / "data" / "meshes"
OUT = REPO / "benchmarks" / "results" / "bench_centerlines.json"
CASES = [("cerebral_ica_tree.stl", "mm"), ("aneurisk_c0015_artery.stl", "mm"),
         ("aorta_open_ends.stl", "mm"), ("carotid_bifurcation_metres.stl", "m")]


def _nearest_port(vessel, point) -> int:
    return int(np.argmin([np.linalg.norm(p.centre - point) for p in vessel.ports]))


def bench_mesh(path: Path, units: str, vmtk_python: str | None, repeats: int) -> dict:
    vessel = load_vessel(path, units=units)
    inlet = 0
    ours_t, vmtk_t, net, run = [], [], None, None
    # alternate the two methods so that both see the same machine load
    for _ in range(repeats):
        t0 = time.perf_counter()
        net = extract_centerlines(vessel, inlet=inlet)
        ours_t.append(time.perf_counter() - t0)
        if vmtk_python is not None:
            run = run_vmtk_centerlines(vessel, inlet, python=vmtk_python)
            vmtk_t.append(run.seconds)
    row = {"mesh": path.name, "faces": int(len(vessel.faces)), "ports": len(vessel.ports),
           "ours_s": statistics.median(ours_t), "ours_runs_s": ours_t,
           "n_rings": net.n_rings()}
    if vmtk_python is None:
        return row
    row.update({"vmtk_s": statistics.median(vmtk_t), "vmtk_runs_s": vmtk_t,
                "vmtk_version": run.vmtk_version, "vtk_version": run.vtk_version})
    row["ratio"] = row["ours_s"] / row["vmtk_s"]
    lines, d_all = [], []
    r_in = vessel.ports[inlet]
    for (pts, rad), target in zip(run.lines, run.target_ports, strict=True):
        port = vessel.ports[target]
        # VMTK's backtracking can stop short (it does on the phantom's ring): a line is
        # complete when it runs from the inlet's end to the target's end
        complete = bool(np.linalg.norm(pts[0] - r_in.centre) <= 2 * r_in.radius + 1.0
                        and np.linalg.norm(pts[-1] - port.centre) <= 2 * port.radius + 1.0)
        ours = port_path(net, inlet, target)
        c = compare_line(pts, rad, ours)
        lines.append({"target_port": target, "complete": complete, **c.to_dict()})
        d_all.append(point_to_polyline(pts, ours))
    d = np.concatenate(d_all)
    full = [ln for ln in lines if ln["complete"]]
    row.update({"mean_mm": float(d.mean()), "p95_mm": float(np.percentile(d, 95)),
                "max_mm": float(d.max()),
                "within_tol_min": min(ln["within_tolerance"] for ln in lines),
                "vmtk_lines_complete": len(full), "vmtk_lines": len(lines),
                "length_err_max": max((abs(ln["length_error"]) for ln in full),
                                      default=float("nan")),
                "lines": lines})
    return row


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--vmtk-python", default=None, metavar="PATH",
                   help="Python interpreter with vmtk (default: searched: "
                        "TIPPLAN_VMTK_PYTHON, .venv312 beside the repo, python3.12)")
    p.add_argument("--repeats", type=int, default=3, help="runs per mesh and method (median)")
    p.add_argument("--out", type=Path, default=OUT, help="JSON output path")
    args = p.parse_args(argv)
    vmtk = find_vmtk_python(args.vmtk_python)
    if vmtk is None:
        print("VMTK not found: only this project's times are reported (pass --vmtk-python)",
              file=sys.stderr)
    meshes = [(SHARED_MESHES / n, u) for n, u in CASES if (SHARED_MESHES / n).is_file()]
    if not meshes:
        print(f"{SHARED_MESHES} is absent: benchmarking the bundled phantom only",
              file=sys.stderr)
    meshes.append((bundled_mesh_path(), "mm"))
    rows = []
    for path, units in meshes:
        print(f"... {path.name}", file=sys.stderr)
        rows.append(bench_mesh(path, units, vmtk, args.repeats))
    rows.sort(key=lambda r: r["faces"])
    head = (f"{'mesh':<32}{'faces':>7}{'ports':>6}{'ours s':>8}{'VMTK s':>8}{'ratio':>7}"
            f"{'mean mm':>9}{'p95 mm':>8}{'in tol':>8}{'|dL|':>7}{'VMTK ok':>9}")
    print(head)
    print("-" * len(head))
    for r in rows:
        if "vmtk_s" in r:
            print(f"{r['mesh']:<32}{r['faces']:>7}{r['ports']:>6}{r['ours_s']:>8.2f}"
                  f"{r['vmtk_s']:>8.2f}{r['ratio']:>6.2f}x{r['mean_mm']:>9.3f}"
                  f"{r['p95_mm']:>8.3f}{r['within_tol_min']:>8.3f}"
                  f"{100 * r['length_err_max']:>6.2f}%"
                  f"{r['vmtk_lines_complete']:>5}/{r['vmtk_lines']:<3}")
        else:
            print(f"{r['mesh']:<32}{r['faces']:>7}{r['ports']:>6}{r['ours_s']:>8.2f}"
                  f"{'-':>8}{'-':>7}")
    doc = {"benchmark": "bench_centerlines", "repeats": args.repeats,
           "vmtk_python": vmtk, "python": platform.python_version(),
           "machine": platform.machine(), "rows": rows,
           "columns": {"ours_s": "median wall time of extract_centerlines (s)",
                       "vmtk_s": "median wall time of vmtkCenterlines.Execute (s)",
                       "ratio": "ours_s / vmtk_s", "mean_mm/p95_mm": "distance from VMTK's "
                       "line points to our path between the same ports",
                       "within_tol_min": "worst line: fraction of points within max(0.15 mm, "
                       "0.25 r)", "length_err_max": "worst |our length / VMTK's - 1| over "
                       "complete VMTK lines", "vmtk_lines_complete": "VMTK lines that run "
                       "from the inlet to their target (its backtracking can stop short)"}}
    write_atomic(args.out, json.dumps(doc, indent=2) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

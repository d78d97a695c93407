"""``plan-tip ports``: list a vessel mesh's open ends (ports) and its landmarks; with
``--path`` also check a named path and show its tip window (and write centerlines).

Landmarks are checked the way planning checks a path's ends (``anatomy.landmark_problems``:
names a path can use, points inside the vessel): the listing flags every landmark
planning would refuse, with planning's message, and the command then exits 2.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

NAME = "ports"
HELP = "list the open vessel ends (ports) of a mesh, its landmarks, and check a --path"
EXAMPLES = """\
  plan-tip ports                                  # the bundled Circle of Willis phantom
  plan-tip ports --vessel artery.stl --units m --coords lps
  plan-tip ports --vessel cow.stl --path ica_pcom --centerlines-out out/"""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--vessel", type=Path, metavar="MESH",
                   help="vessel surface (STL, OBJ, PLY, OFF; VTP/VTK with vtk); default: the "
                        "bundled Circle of Willis phantom")
    p.add_argument("--units", choices=("m", "cm", "mm"), default="mm",
                   help="length unit of the mesh file (default mm)")
    p.add_argument("--coords", choices=("ras", "lps"), default=None,
                   help="axes of the mesh file (default: what the file states, else LPS as "
                        "3D Slicer assumes)")
    p.add_argument("--landmarks", type=Path, metavar="JSON",
                   help="landmarks (.mrk.json or plain JSON); default NAME.mrk.json or "
                        "NAME.landmarks.json beside the mesh")
    p.add_argument("--path", metavar="FROM_TO",
                   help="also compute centerlines and check this path, e.g. ica_pcom")
    p.add_argument("--tip-length", type=float, default=None, metavar="MM",
                   help="with --path: shapeable tip length, mm (default 20)")
    p.add_argument("--window-end", type=float, default=None, metavar="MM",
                   help="with --path: window end, mm along the path from its start")
    p.add_argument("--centerlines-out", type=Path, metavar="DIR",
                   help="with --path: write centerlines.csv (and .vtp with vtk) here")
    p.add_argument("--json", action="store_true", help="print JSON instead of text")


def _path_only(args: argparse.Namespace) -> None:
    from plancore import InvalidValueError  # noqa: PLC0415

    given = [name for name, value in (("--tip-length", args.tip_length),
                                      ("--window-end", args.window_end),
                                      ("--centerlines-out", args.centerlines_out))
             if value is not None]
    if given and not args.path:
        raise InvalidValueError(f"{', '.join(given)}: only with --path (they describe the "
                                "path's tip window); add --path FROM_TO or leave them out")


def run(args: argparse.Namespace) -> int:
    from anatomy import (  # noqa: PLC0415
        LandmarkError,
        landmark_problems,
        load_vessel,
        target_from_vessel,
        vtk_available,
    )
    from anatomy.centerlines import write_centerlines_csv, write_centerlines_vtp  # noqa: PLC0415
    from anatomy.paths import landmarks_beside, load_landmarks  # noqa: PLC0415
    from anatomy.phantom import bundled_mesh_path  # noqa: PLC0415
    from anatomy.target import DEFAULT_TIP_LENGTH_MM  # noqa: PLC0415

    _path_only(args)
    mesh = args.vessel if args.vessel is not None else bundled_mesh_path()
    vessel = load_vessel(mesh, units=args.units, coords=args.coords)
    lm_path = args.landmarks if args.landmarks is not None else landmarks_beside(mesh)
    marks = (load_landmarks(lm_path, mesh_system=vessel.coordinate_system, units=args.units)
             if lm_path is not None else None)
    out: dict = {"vessel": str(mesh), "n_faces": len(vessel.faces),
                 "coordinate_system": vessel.coordinate_system,
                 "ports": [p.to_dict() for p in vessel.ports], "notes": vessel.report.notes,
                 "landmarks": None if marks is None else marks.to_dict()}
    target = None
    if args.path:
        target = target_from_vessel(mesh, args.path, landmarks=lm_path, units=args.units,
                                    coords=args.coords, window_end_mm=args.window_end,
                                    tip_length_mm=args.tip_length or DEFAULT_TIP_LENGTH_MM,
                                    progress=not args.json)
        out["path"] = target.path.to_dict()
        out["window"] = target.window.to_dict()
        out["centerlines"] = target.centerlines.summary()
        if args.centerlines_out is not None:
            written = [str(write_centerlines_csv(args.centerlines_out / "centerlines.csv",
                                                 target.centerlines))]
            if vtk_available():
                written.append(str(write_centerlines_vtp(args.centerlines_out /
                                                         "centerlines.vtp",
                                                         target.centerlines)))
            out["written"] = written
    problems = {} if marks is None else landmark_problems(
        vessel, marks, None if target is None else target.centerlines, mesh_path=mesh,
        units=args.units, progress=not args.json)
    out["landmark_problems"] = problems
    refused = None
    if problems:
        first = next(iter(problems.values()))
        more = f" (and {len(problems) - 1} more, listed above)" if len(problems) > 1 else ""
        refused = LandmarkError(f"{len(problems)} landmark(s) of {marks.source} would be "
                                f"refused by planning: {first}{more}")
    if args.json:
        print(json.dumps(out, indent=2))
        if refused is not None:
            raise refused
        return 0
    print(f"{mesh}: {len(vessel.faces)} faces, {len(vessel.ports)} ports, axes "
          f"{vessel.coordinate_system} ({vessel.coordinate_source})")
    for note in vessel.report.notes:
        print(f"  note: {note}")
    print("  port     centre (x, y, z) mm               radius mm  outward normal")
    for p in vessel.ports:
        c, n = p.centre, p.normal
        print(f"  {p.name:<8} ({c[0]:8.2f}, {c[1]:8.2f}, {c[2]:8.2f})   {p.radius:8.3f}  "
              f"({n[0]:5.2f}, {n[1]:5.2f}, {n[2]:5.2f})")
    if marks is not None:
        print(f"landmarks ({marks.source}, file axes {marks.file_system}):")
        for name, pt in marks.points.items():
            near = min(vessel.ports, key=lambda q: float(((q.centre - pt) ** 2).sum()),
                       default=None)
            at = ""
            if near is not None and float(((near.centre - pt) ** 2).sum()) ** 0.5 < \
                    2 * near.radius:
                at = f"  (at {near.name})"
            flag = "  REFUSED by planning (below)" if name in problems else ""
            print(f"  {name:<12} ({pt[0]:8.2f}, {pt[1]:8.2f}, {pt[2]:8.2f}){at}{flag}")
        for msg in problems.values():
            print(f"  refused: {msg}")
    else:
        print("no landmarks file: name ports in --path (e.g. port0_port1) or write "
              "NAME.landmarks.json beside the mesh")
    if target is not None:
        print("\n".join(target.summary_lines()[1:4]))
        for w in out.get("written", []):
            print(f"wrote    {w}")
    if refused is not None:
        raise refused
    return 0

"""Scenes from a patient's vessel: the anatomy target's mesh, centerlines and named path.

The insertion point (``start``) is given on the named path:

- ``None`` or ``"path-start"``: 5 mm along the path from its start (for ``ica_*`` paths of
  the phantom: the petrous ICA);
- ``"catheter"``: a guide catheter tip 25 mm proximal of where the target branch leaves
  the path (the distal ICA for ``ica_pcom``), or the path's start if that is nearer;
- a number: an arc length along the path, mm;
- a landmark or port name: its foot on the path.

Roll 0 is the orientation the plan was made for: the clamp's x axis is the target base
frame's x parallel-transported back along the path (see :func:`insertion_frame`).
"""

from __future__ import annotations

import numpy as np

from anatomy import AnatomyTarget
from anatomy.centerlines import NetworkPath
from anatomy.target import branch_origin_s

from ._errors import NavigationInputError
from ._field import DEFAULT_SPACING_MM
from ._route import Route, _project
from ._scene import (
    DEFAULT_START_MM,
    PUSH_SLACK_MM,
    REACH_MARGIN_MM,
    NavigationScene,
    build_field,
    insertion_frame,
)

CATHETER_BEFORE_ORIGIN_MM = 25.0


def _cut(path: NetworkPath, s0: float) -> NetworkPath:
    """The path from arc ``s0`` on, re-based so that ``s0`` is 0."""
    keep = path.s > s0
    first = np.array([np.interp(s0, path.s, path.points[:, k]) for k in range(3)])
    pts = np.vstack([first, path.points[keep]])
    rad = np.r_[np.interp(s0, path.s, path.radii), path.radii[keep]]
    s = np.r_[0.0, path.s[keep] - s0]
    junctions = [(sj - s0, n, d) for sj, n, d in path.junctions if sj > s0]
    return NetworkPath(pts, rad, s, list(path.pieces), junctions, path.cost)


def start_arc(target: AnatomyTarget, start: str | float | None, origin_s: float) -> float:
    """Arc length (mm) on the target's path of the insertion point ``start``."""
    path = target.path.path
    if start is None or start == "path-start":
        s = DEFAULT_START_MM
    elif start == "catheter":
        s = max(origin_s - CATHETER_BEFORE_ORIGIN_MM, DEFAULT_START_MM)
    elif isinstance(start, int | float) or _is_number(start):
        s = float(start)
    else:
        point = _named_point(target, str(start))
        s, d = _project(path.points, path.s, point)
        if d > 3.0 * float(np.interp(s, path.s, path.radii)) + 2.0:
            raise NavigationInputError(
                f"--from {start}: that point is {d:.1f} mm from the path {target.path.name}; "
                "give a landmark or port on the path, an arc length in mm, or 'catheter'")
    if not np.isfinite(s) or s < 0 or s >= origin_s - 1.0:
        raise NavigationInputError(
            f"--from {start}: arc {s:.1f} mm is not on the path before the target branch "
            f"(which leaves it at {origin_s:.1f} mm); give a smaller arc length")
    return float(s)


def _is_number(x: object) -> bool:
    try:
        float(x)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return False
    return True


def _named_point(target: AnatomyTarget, name: str) -> np.ndarray:
    marks = target.landmarks
    if marks is not None and name in marks.points:
        return np.asarray(marks.points[name], dtype=float)
    for p in target.vessel.ports:
        if p.name == name:
            return np.asarray(p.centre, dtype=float)
    known = sorted(marks.points) if marks is not None else []
    known += [p.name for p in target.vessel.ports]
    raise NavigationInputError(f"--from {name}: no landmark or port of that name; known: "
                               f"{', '.join(known) or 'none'} (or an arc length in mm, or "
                               "'catheter')")


def branch_names(target: AnatomyTarget) -> dict[int, str]:
    """Branch id -> the landmark (or port) name whose point lies on that branch."""
    net = target.centerlines
    names: dict[int, str] = {}
    if target.landmarks is not None:
        for name, point in target.landmarks.points.items():
            names.setdefault(net.locate(np.asarray(point, float)).branch, name)
    for node in net.nodes:
        if node.port is None:
            continue
        for b in net.branches:
            if node.id in (b.start, b.end):
                names.setdefault(b.id, f"port{node.port}")
    return names


def scene_from_target(target: AnatomyTarget, start: str | float | None = None,
                      field_source: str = "mesh",
                      spacing_mm: float = DEFAULT_SPACING_MM) -> NavigationScene:
    """The navigation scene of an anatomy target.

    Parameters
    ----------
    target : from :func:`anatomy.target_from_vessel`
    start : the insertion point (module docstring)
    field_source : "mesh" (signed distance to the surface) or "centerlines" (tube model)
    spacing_mm : the field's voxel size, mm
    """
    named = target.path
    full = named.path
    origin = branch_origin_s(full, target.centerlines)
    if origin is None:
        # no bifurcation on the path: success is reaching the window's end
        origin = float(target.window.s_end) - 5.0
    s0 = start_arc(target, start, origin)
    path = _cut(full, s0)
    clamp = path.points[0].copy()
    loc = target.centerlines.locate(clamp)
    path.pieces[:] = [(loc.branch, loc.s, loc.s)] + [p for p in full.pieces
                                                     if p[0] != loc.branch]
    route = Route(target.centerlines, path, origin - s0, named.end, branch_names(target))
    # the plan's base frame (at the window's base) carried back to the insertion point
    base_R = target.transform[:3, :3]
    frame = insertion_frame(path, 0.0, base_R, target.window.s_start - s0)
    reach = route.success_s + PUSH_SLACK_MM + REACH_MARGIN_MM
    V = np.asarray(target.vessel.vertices) if field_source == "mesh" else None
    F = np.asarray(target.vessel.faces) if field_source == "mesh" else None
    fld = build_field(target.centerlines, (loc.branch, loc.s), reach, V, F, field_source,
                      spacing_mm)
    return NavigationScene(f"{named.name} from {s0:.1f} mm", fld, route, clamp, frame,
                           V if V is not None else np.asarray(target.vessel.vertices),
                           F if F is not None else np.asarray(target.vessel.faces),
                           {"from": str(start) if start is not None else "path-start",
                            "arc_mm": round(s0, 2), "origin_arc_mm": round(origin, 2)},
                           reach)

"""The benchmark tubes: a Y bifurcation and a bent tube, exact centerlines and radii.

Used by the tests, the cross-check against another engine and the benchmark. The lumen
field is the tubes' exact union-of-spheres distance (:func:`navigation.field_from_tubes`).
"""

from __future__ import annotations

import numpy as np

from anatomy.centerlines import CenterlineNetwork
from anatomy.centerlines._network import Branch, Node

from ._route import Route
from ._scene import (
    PUSH_SLACK_MM,
    REACH_MARGIN_MM,
    NavigationScene,
    build_field,
    insertion_frame,
)

SAMPLE_MM = 0.1


def _line(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    n = max(int(np.ceil(np.linalg.norm(b - a) / SAMPLE_MM)), 1)
    return a + (b - a) * np.linspace(0.0, 1.0, n + 1)[:, None]


def _scene(name: str, nodes: list[np.ndarray], branches: list[tuple[int, int, np.ndarray]],
           radius: float, path_branches: list[int], target: str, names: dict[int, str],
           start_mm: float, origin_s: float) -> NavigationScene:
    net = CenterlineNetwork([Node(i, p) for i, p in enumerate(nodes)],
                            [Branch(i, a, b, pts, np.full(len(pts), radius))
                             for i, (a, b, pts) in enumerate(branches)])
    pts = np.vstack([net.branches[b].points if k == 0 else net.branches[b].points[1:]
                     for k, b in enumerate(path_branches)])
    from anatomy.centerlines import NetworkPath  # noqa: PLC0415
    from anatomy.centerlines._smooth import arc_length  # noqa: PLC0415

    s = arc_length(pts)
    keep = s >= start_mm
    full = NetworkPath(pts[keep], np.full(int(keep.sum()), radius), s[keep] - start_mm,
                       [(b, 0.0, net.branches[b].length) for b in path_branches], [], 0.0)
    full.pieces[0] = (path_branches[0], start_mm, net.branches[path_branches[0]].length)
    route = Route(net, full, origin_s - start_mm, target, names)
    reach = route.success_s + PUSH_SLACK_MM + REACH_MARGIN_MM
    fld = build_field(net, (path_branches[0], start_mm), reach, None, None, "centerlines")
    frame = np.eye(3)
    R = insertion_frame(full, 0.0)
    # x of the world where it is perpendicular to the path (the tubes lie in the x-z plane)
    frame = R if abs(R[:, 2] @ np.array([1.0, 0, 0])) > 0.9 else np.stack(
        [np.array([1.0, 0, 0]), np.cross(R[:, 2], [1.0, 0, 0]), R[:, 2]], axis=1)
    return NavigationScene(name, fld, route, full.points[0].copy(), frame,
                           insertion={"from": f"{start_mm} mm up the parent tube"},
                           reach_mm=reach)


def y_bifurcation(side: str = "side", radius_mm: float = 1.5, angle_deg: float = 60.0,
                  parent_mm: float = 40.0, branch_mm: float = 30.0,
                  start_mm: float = 5.0) -> NavigationScene:
    """A Y: parent along +z to the origin, a straight branch on along +z and a side branch
    at ``angle_deg`` towards +x. ``side`` picks the target: "side" or "straight"."""
    a = np.deg2rad(angle_deg)
    nodes = [np.array([0, 0, -parent_mm]), np.zeros(3), np.array([0, 0, branch_mm]),
             branch_mm * np.array([np.sin(a), 0, np.cos(a)])]
    branches = [(0, 1, _line(nodes[0], nodes[1])), (1, 2, _line(nodes[1], nodes[2])),
                (1, 3, _line(nodes[1], nodes[3]))]
    # where the side branch has left the straight one by half a radius (as anatomy does)
    origin = parent_mm + 0.5 * radius_mm / np.sin(a) + radius_mm / np.tan(a)
    target = 2 if side == "straight" else 3
    names = {0: "parent", 1: "straight", 2: "side"}
    return _scene(f"Y {angle_deg:g} deg, target {side}", nodes, branches, radius_mm,
                  [0, target - 1], names[target - 1], names, start_mm, origin)


def bent_tube(radius_mm: float = 1.5, bend_deg: float = 90.0, bend_radius_mm: float = 8.0,
              before_mm: float = 30.0, after_mm: float = 25.0,
              start_mm: float = 5.0) -> NavigationScene:
    """A tube along +z that bends by ``bend_deg`` towards +x on a centerline radius
    ``bend_radius_mm``, then runs straight; the target is its far end."""
    a = np.deg2rad(bend_deg)
    n = max(int(np.ceil(a * bend_radius_mm / SAMPLE_MM)), 2)
    t = np.linspace(0.0, a, n + 1)
    arc = np.stack([bend_radius_mm * (1 - np.cos(t)), 0 * t, bend_radius_mm * np.sin(t)],
                   axis=1)
    d = np.array([np.sin(a), 0.0, np.cos(a)])
    pts = np.vstack([_line(np.array([0, 0, -before_mm]), np.zeros(3))[:-1], arc,
                     _line(arc[-1], arc[-1] + after_mm * d)[1:]])
    nodes = [pts[0], pts[-1]]
    # no bifurcation: success is the distal end 5 mm into the straight part after the bend
    origin = before_mm + a * bend_radius_mm
    return _scene(f"bent tube {bend_deg:g} deg, R {bend_radius_mm:g} mm", nodes,
                  [(0, 1, pts)], radius_mm, [0], "after the bend", {0: "tube"}, start_mm,
                  origin)

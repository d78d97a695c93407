"""A navigation scene: the lumen's field, the route to the target, the insertion point.

:func:`scene_from_target` builds one from an anatomy target (mesh, centerlines, named
path); :mod:`navigation._tubes` builds the analytic benchmark tubes.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from anatomy.centerlines import CenterlineNetwork, NetworkPath

from ._field import DEFAULT_SPACING_MM, DistanceField, field_from_mesh, field_from_tubes
from ._route import Route, transport_frame

DEFAULT_START_MM = 5.0
PUSH_SLACK_MM = 25.0
# the field reaches this far beyond the push limit along the network
REACH_MARGIN_MM = 5.0


@dataclass
class NavigationScene:
    """Everything a run needs besides the wire.

    Attributes
    ----------
    name : for reports; field : the lumen (positive inside, mm); route : path to the target
    clamp_point : (3,) mm, where the wire leaves the catheter (path arc 0)
    clamp_frame : (3, 3), columns x, y, z: z along the path there, x the material x axis
        at proximal roll 0 (see :func:`insertion_frame`)
    vertices, faces : the vessel surface, for checks and pages (None for analytic tubes)
    insertion : how the insertion point was chosen (for reports)
    reach_mm : how far along the network from the insertion point the field reaches
    """

    name: str
    field: DistanceField
    route: Route
    clamp_point: np.ndarray
    clamp_frame: np.ndarray
    vertices: np.ndarray | None = None
    faces: np.ndarray | None = None
    insertion: dict = field(default_factory=dict)
    reach_mm: float = 0.0

    @property
    def push_limit_mm(self) -> float:
        """How much wire a run feeds at most: the path distance to success + 25 mm (the
        slack a tortuous route takes; more means the wire is stuck)."""
        return self.route.success_s + PUSH_SLACK_MM


def reachable_samples(network: CenterlineNetwork, route_start: tuple[int, float],
                      reach_mm: float) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    """Centerline samples within ``reach_mm`` (along the network) of a start location.

    Returns centres (m, 3) mm, radii (m,) mm and index arrays of consecutive samples.
    """
    from ._route import Route  # noqa: PLC0415

    dummy = NetworkPath(np.zeros((2, 3)), np.ones(2), np.array([0.0, 1.0]),
                        [(route_start[0], route_start[1], route_start[1])], [], 0.0)
    dist = Route(network, dummy, 0.0, "")._node_dist
    centres, radii, lines, n = [], [], [], 0
    for br in network.branches:
        d = np.minimum(dist.get(br.start, np.inf) + br.s, dist.get(br.end, np.inf)
                       + br.length - br.s)
        if br.id == route_start[0]:
            d = np.minimum(d, np.abs(br.s - route_start[1]))
        keep = np.nonzero(d <= reach_mm)[0]
        if len(keep) < 2:
            continue
        # contiguous runs of kept samples
        cuts = np.nonzero(np.diff(keep) > 1)[0] + 1
        for run in np.split(keep, cuts):
            if len(run) < 2:
                continue
            centres.append(br.points[run])
            radii.append(br.radii[run])
            lines.append(np.arange(n, n + len(run)))
            n += len(run)
    return np.vstack(centres), np.concatenate(radii), lines


def insertion_frame(path: NetworkPath, s_insert: float, reference: np.ndarray | None = None,
                    s_reference: float | None = None) -> np.ndarray:
    """The clamp's frame at arc ``s_insert`` of ``path``: z along the path.

    With a ``reference`` frame (3, 3) at arc ``s_reference`` (the plan's base frame at the
    window's base), x is that frame's x parallel-transported back along the path, so that
    proximal roll 0 is the orientation the plan was made for; without one, x is the
    patient axis most perpendicular to z, projected.
    """
    if reference is not None and s_reference is not None:
        return transport_frame(path.points, path.s, reference, s_reference, s_insert)
    k = int(np.clip(np.searchsorted(path.s, s_insert), 1, len(path.s) - 1))
    z = path.points[k] - path.points[k - 1]
    z /= np.linalg.norm(z)
    ax = np.eye(3)[int(np.argmin(np.abs(z)))]
    x = ax - (ax @ z) * z
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z], axis=1)


def build_field(network: CenterlineNetwork, start: tuple[int, float], reach_mm: float,
                vertices: np.ndarray | None, faces: np.ndarray | None, source: str,
                spacing_mm: float = DEFAULT_SPACING_MM) -> DistanceField:
    """The field over the part of the network within ``reach_mm`` of ``start``."""
    c, r, lines = reachable_samples(network, start, reach_mm)
    if source == "mesh" and vertices is not None:
        return field_from_mesh(vertices, faces, c, r, lines, spacing_mm)
    return field_from_tubes(c, r, lines, spacing_mm)


def timed_field(*args, **kwargs) -> tuple[DistanceField, float]:
    t = time.perf_counter()
    f = build_field(*args, **kwargs)
    return f, time.perf_counter() - t


def shifted(scene: NavigationScene, arc_mm: float) -> NavigationScene:
    """The same scene with the catheter exit moved to arc ``arc_mm`` of its route's path
    (the frame carried along by parallel transport); the field and route are shared."""
    from dataclasses import replace  # noqa: PLC0415

    path = scene.route.path
    s = float(np.clip(arc_mm, 0.0, path.s[-1]))
    point = np.array([np.interp(s, path.s, path.points[:, k]) for k in range(3)])
    frame = transport_frame(path.points, path.s, scene.clamp_frame, 0.0, s)
    return replace(scene, clamp_point=point, clamp_frame=frame,
                   insertion={**scene.insertion, "shift_mm": round(s, 3)})

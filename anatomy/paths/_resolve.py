"""Named paths along a centerline network: ends from landmarks or ports, snapped to the
nearest centerline point, joined by the minimal (integral ds / r^2) path."""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

from .._errors import LandmarkError, NoPathError
from ..centerlines import CenterlineNetwork, Location, NetworkPath
from ..mesh import Port
from ._landmarks import Landmarks
from ._names import parse_path_name, port_number

# a landmark farther than SNAP_RADII * r + SNAP_MM from the centerline is not in the vessel
SNAP_RADII = 2.0
SNAP_MM = 1.0


@dataclass
class NamedPath:
    """A path ``start_end`` along the network, start (proximal) to end (distal).

    offsets_mm : distance of each named point from the centerline point it snapped to
    """

    name: str
    start: str
    end: str
    path: NetworkPath
    start_location: Location
    end_location: Location
    offsets_mm: tuple[float, float]

    def to_dict(self) -> dict:
        return {"name": self.name, "from": self.start, "to": self.end,
                "length_mm": round(self.path.length, 4),
                "snap_offsets_mm": [round(x, 4) for x in self.offsets_mm],
                "bifurcations_at_mm": [round(s, 4) for s, _n, deg in self.path.junctions
                                       if deg >= 3]}


def ports_table(ports: list[Port]) -> str:
    """One line per port: name, centre, radius (mm)."""
    return "\n".join(f"  {p.name}: centre ({p.centre[0]:.2f}, {p.centre[1]:.2f}, "
                     f"{p.centre[2]:.2f}) mm, radius {p.radius:.2f} mm" for p in ports)


def landmarks_help(ports: list[Port], mesh_name: str) -> str:
    """The example JSON to write, built from the first two ports."""
    ex = {f"name{i + 1}": [round(float(x), 2) for x in p.centre] for i, p in
          enumerate(ports[:2])}
    return (f"ports of {mesh_name}:\n{ports_table(ports)}\n"
            f"write {mesh_name}.landmarks.json beside the mesh (mesh axes, mm), e.g.\n  "
            f"{json.dumps(ex)}\nor name ports directly, e.g. --path port0_port1")


def _end_point(name: str, landmarks: Landmarks | None, ports: list[Port],
               path_name: str, mesh_name: str) -> tuple[np.ndarray, int | None]:
    if landmarks is not None and name in landmarks.points:
        return landmarks.points[name], None
    k = port_number(name)
    if k is not None:
        if 0 <= k < len(ports):
            return ports[k].centre, k
        raise LandmarkError(f"port{k} in --path {path_name} does not exist; the mesh has "
                            f"port0..port{len(ports) - 1}" if ports else
                            f"port{k} in --path {path_name}: the mesh has no open ends")
    if landmarks is None:
        raise LandmarkError(f"no landmark file for {mesh_name}, so {name!r} in --path "
                            f"{path_name} is unknown\n" + landmarks_help(ports, mesh_name))
    known = ", ".join(sorted(landmarks.points)) or "(none)"
    raise LandmarkError(f"unknown landmark {name!r} in --path {path_name}; {landmarks.source} "
                        f"has: {known}; ports: port0..port{max(len(ports) - 1, 0)}")


def end_points(name: str, landmarks: Landmarks | None, ports: list[Port],
               mesh_name: str = "the mesh") -> tuple[tuple[str, np.ndarray, int | None], ...]:
    """Both ends of ``name``: (end name, point (3,) mm, port index or None)."""
    a, b = parse_path_name(name)
    return tuple((n, *_end_point(n, landmarks, ports, name, mesh_name)) for n in (a, b))


def locate_landmark(network: CenterlineNetwork, name: str, point: np.ndarray, *,
                    path_name: str = "", note: str = "") -> Location:
    """The centerline point a named point snaps to, the check planning makes of a path's
    ends (and ``plan-tip ports`` of every landmark).

    Parameters
    ----------
    point : (3,) float, mm, the mesh's axes
    path_name : the path being resolved (its name starts the message), or ""
    note : appended to the reason (dropped mesh pieces, :meth:`Landmarks.hint`)

    Raises
    ------
    NoPathError
        When the point is farther than ``SNAP_RADII`` local radii + ``SNAP_MM`` from the
        centerline: outside the vessel.
    """
    loc = network.locate(point)
    if loc.distance > SNAP_RADII * loc.radius + SNAP_MM:
        start = f"no path {path_name}: " if path_name else "landmark "
        raise NoPathError(f"{start}{name!r} at ({point[0]:.1f}, {point[1]:.1f}, "
                          f"{point[2]:.1f}) mm is {loc.distance:.1f} mm from the nearest "
                          f"centerline (local radius {loc.radius:.1f} mm), outside the vessel"
                          f"{note}; check the landmark's axes (--coords) and units")
    return loc


def _snap(network: CenterlineNetwork, end: str, point: np.ndarray, port: int | None,
          path_name: str, dropped_note: str) -> Location:
    if port is not None:
        node = network.port_node(port)
        if node is not None:
            return network.node_location(node)
    return locate_landmark(network, end, point, path_name=path_name, note=dropped_note)


def resolve_named_path(network: CenterlineNetwork, name: str, landmarks: Landmarks | None,
                       ports: list[Port], *, mesh_name: str = "the mesh",
                       dropped_note: str = "") -> NamedPath:
    """The minimal path ``a_b`` along ``network``.

    Raises
    ------
    PathNameError, LandmarkError, NoPathError
    """
    (a, pa, ka), (b, pb, kb) = end_points(name, landmarks, ports, mesh_name)
    la = _snap(network, a, pa, ka, name, dropped_note)
    lb = _snap(network, b, pb, kb, name, dropped_note)
    if la.branch == lb.branch and abs(la.s - lb.s) < 1e-9:
        raise NoPathError(f"path {name}: both ends snap to the same centerline point")
    path = network.path(la, lb, names=(a, b))
    return NamedPath(name, a, b, path, la, lb, (la.distance, lb.distance))

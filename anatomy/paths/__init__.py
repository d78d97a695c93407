"""Landmarks and named paths (``a_b``) along the centerline network."""

from ._landmarks import BESIDE_SUFFIXES, Landmarks, landmarks_beside, load_landmarks
from ._names import NAME_RE, parse_path_name, port_number
from ._resolve import (
    SNAP_MM,
    SNAP_RADII,
    NamedPath,
    end_points,
    landmarks_help,
    locate_landmark,
    ports_table,
    resolve_named_path,
)

__all__ = [
    "BESIDE_SUFFIXES",
    "NAME_RE",
    "SNAP_MM",
    "SNAP_RADII",
    "Landmarks",
    "NamedPath",
    "end_points",
    "landmarks_beside",
    "landmarks_help",
    "load_landmarks",
    "locate_landmark",
    "parse_path_name",
    "port_number",
    "ports_table",
    "resolve_named_path",
]

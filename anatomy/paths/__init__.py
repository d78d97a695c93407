"""Landmarks and named paths (``a_b``) along the centerline network."""

from ._landmarks import BESIDE_SUFFIXES, Landmarks, landmarks_beside, load_landmarks
from ._names import (
    NAME_RE,
    SIDE_RULE,
    end_words,
    parse_path_name,
    path_side,
    path_words,
    port_number,
)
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
    "SIDE_RULE",
    "SNAP_RADII",
    "Landmarks",
    "NamedPath",
    "end_points",
    "end_words",
    "landmarks_beside",
    "landmarks_help",
    "load_landmarks",
    "locate_landmark",
    "parse_path_name",
    "path_side",
    "path_words",
    "port_number",
    "ports_table",
    "resolve_named_path",
]

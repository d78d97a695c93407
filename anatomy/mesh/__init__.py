"""Vessel surfaces: reading (a registry of readers by suffix: meshes and label maps),
checks, units, axes, ports."""

from ._coords import DEFAULT_UNSTATED, SYSTEMS, convert_points, normalize_system
from ._labelmap import LabelVolume, surface_from_mask
from ._ports import Port, boundary_loops, find_ports
from ._registry import (
    RawMesh,
    matching_suffix,
    mesh_stem,
    read_raw,
    register_reader,
    supported_suffixes,
)
from ._repair import MeshReport, repair_surface
from ._units import UNIT_TO_MM, check_extent, unit_scale
from ._vessel import VesselMesh, cap_ports, load_vessel, signed_volume, surface_from_arrays

__all__ = [
    "DEFAULT_UNSTATED",
    "SYSTEMS",
    "UNIT_TO_MM",
    "LabelVolume",
    "MeshReport",
    "Port",
    "RawMesh",
    "VesselMesh",
    "boundary_loops",
    "cap_ports",
    "check_extent",
    "convert_points",
    "find_ports",
    "load_vessel",
    "matching_suffix",
    "mesh_stem",
    "normalize_system",
    "read_raw",
    "register_reader",
    "repair_surface",
    "signed_volume",
    "supported_suffixes",
    "surface_from_arrays",
    "surface_from_mask",
    "unit_scale",
]

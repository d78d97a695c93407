"""A checked vessel surface in mm with its ports: :func:`load_vessel`."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._errors import MeshFileError, UnitsError
from ._coords import DEFAULT_UNSTATED, convert_points, normalize_system
from ._ports import Port, find_ports
from ._registry import read_raw
from ._repair import MeshReport, repair_surface
from ._units import check_extent, unit_scale


@dataclass
class VesselMesh:
    """A vessel surface ready for centerline extraction.

    Attributes
    ----------
    vertices : (v, 3) float, mm, in ``coordinate_system`` axes
    faces : (f, 3) int, wound so that normals point out of the lumen
    ports : list of Port, largest first
    coordinate_system : "RAS" or "LPS"
    coordinate_source : how the system was decided ("option", "file header", "assumed")
    units : the units the file was read in (m, cm, mm)
    source : str, the file (or a description)
    report : MeshReport
    """

    vertices: np.ndarray
    faces: np.ndarray
    ports: list[Port]
    coordinate_system: str = "RAS"
    coordinate_source: str = "assumed"
    units: str = "mm"
    source: str = "mesh"
    report: MeshReport = field(default_factory=MeshReport)

    @property
    def bbox_mm(self) -> np.ndarray:
        """(2, 3) float, mm: min and max corners."""
        return np.stack([self.vertices.min(axis=0), self.vertices.max(axis=0)])

    def capped(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The surface closed with a centre-point fan at every port.

        Returns
        -------
        vertices : (v + p, 3) float, mm, the port centres appended
        faces : (f', 3) int, outward wound
        cap_centres : (p,) int, index of each port's centre vertex, in port order
        """
        return cap_ports(self.vertices, self.faces, self.ports)

    def provenance(self) -> dict:
        return {"source": self.source, "units_in_file": self.units,
                "coordinate_system": self.coordinate_system,
                "coordinate_system_from": self.coordinate_source,
                "n_vertices": int(len(self.vertices)), "n_faces": int(len(self.faces)),
                "ports": [p.to_dict() for p in self.ports], "checks": self.report.to_dict()}


def cap_ports(vertices: np.ndarray, faces: np.ndarray,
              ports: list[Port]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Close each port loop with a fan around its centre (see :meth:`VesselMesh.capped`)."""
    n = len(vertices)
    centres = np.array([p.centre for p in ports]).reshape(-1, 3)
    caps = []
    for i, p in enumerate(ports):
        loop = p.loop
        # the loop follows the faces' boundary edges a->b; the cap uses them reversed
        caps.append(np.stack([np.roll(loop, -1), loop, np.full(len(loop), n + i)], axis=1))
    all_faces = np.vstack([faces, *caps]) if caps else faces
    return np.vstack([vertices, centres]), all_faces.astype(np.int64), np.arange(n, n + len(ports))


def signed_volume(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Signed enclosed volume, mm^3 (positive when normals point outward)."""
    a, b, c = vertices[faces[:, 0]], vertices[faces[:, 1]], vertices[faces[:, 2]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def surface_from_arrays(vertices: np.ndarray, faces: np.ndarray, *, units: str = "mm",
                        coordinate_system: str = "RAS", coordinate_source: str = "given",
                        source: str = "mesh", keep: str = "largest",
                        stated_space: str | None = None) -> VesselMesh:
    """Check, repair and orient a surface given as arrays (see :func:`load_vessel`)."""
    scale = unit_scale(units)
    v_mm = np.asarray(vertices, dtype=float) * scale
    check_extent(v_mm, units, source)
    v, f, rep = repair_surface(v_mm, np.asarray(faces, dtype=np.int64), keep=keep,
                               source=source)
    ports = find_ports(v, f)
    vc, fc, _ = cap_ports(v, f, ports)
    if signed_volume(vc, fc) < 0:
        f = f[:, ::-1].copy()
        ports = find_ports(v, f)
        rep.normals_flipped = True
        rep.notes.append("face normals pointed into the lumen; flipped them")
    if stated_space and stated_space != coordinate_system and coordinate_source == "option":
        rep.notes.append(f"the file says SPACE={stated_space} but --coords "
                         f"{coordinate_system.lower()} was given; using {coordinate_system}")
    return VesselMesh(v, f, ports, coordinate_system, coordinate_source, units, source, rep)


def load_vessel(path: str | Path, *, units: str = "mm", coords: str | None = None,
                keep: str = "largest", label: int | None = None) -> VesselMesh:
    """Read, check and repair a vessel surface; find its ports.

    Parameters
    ----------
    path : STL, OBJ, PLY, OFF; VTP or VTK polydata when vtk is installed; or a label map
        (NIfTI ``.nii``/``.nii.gz``, NRRD ``.nrrd``/``.seg.nrrd``), whose surface is
        extracted in the image's world coordinates (mm)
    units : "mm" (default), "cm" or "m": the file's length unit; output is mm (a label
        map carries its own spacing: only "mm" is accepted for it)
    coords : "ras", "lps" or None: the file's axes. None takes what the file states
        (3D Slicer writes ``SPACE=...``), else LPS, as 3D Slicer assumes. For a label map,
        whose world is fixed by the image, the surface is converted to these axes.
    keep : "largest" connected piece (default; the others are reported) or "all"
    label : the label value to mesh in a label map (default: its only label)

    Raises
    ------
    MeshFileError, UnitsError, CoordinateSystemError
    """
    p = Path(path)
    raw = read_raw(p, label=label)
    vertices = raw.vertices
    if raw.from_image:
        if units != "mm":
            raise UnitsError(f"{p}: a label map carries its own voxel spacing in mm; drop "
                             f"--units {units}")
        system, how = raw.stated_space or "RAS", "image"
        if coords is not None and normalize_system(coords) != system:
            vertices = convert_points(vertices, system, coords)
            how = f"option (converted from the image's {system})"
            system = normalize_system(coords)
    elif coords is not None:
        system, how = normalize_system(coords), "option"
    elif raw.stated_space:
        system, how = raw.stated_space, "file header"
    else:
        system, how = DEFAULT_UNSTATED, "assumed (file states none; as 3D Slicer does)"
    vessel = surface_from_arrays(vertices, raw.faces, units=units, coordinate_system=system,
                                 coordinate_source=how, source=str(p), keep=keep,
                                 stated_space=None if raw.from_image else raw.stated_space)
    vessel.report.notes[:0] = list(raw.notes)
    if len(vessel.faces) < 4:
        raise MeshFileError(f"{p}: only {len(vessel.faces)} usable faces; not a vessel surface")
    return vessel

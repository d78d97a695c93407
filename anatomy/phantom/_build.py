"""Build the phantom surface: union of the swept tubes, opened at each vessel end."""

from __future__ import annotations

import json
import struct
from pathlib import Path

import numpy as np

from plancore.fileio import write_atomic

from ._layout import Layout, cow_layout
from ._sweep import sphere, sweep_tube

STL_HEADER = b"tipplan Circle of Willis phantom, mm, SPACE=RAS"
EXACT_SPACING_MM = 0.2


def _import_manifold():
    try:
        import manifold3d  # noqa: PLC0415 - only needed to regenerate the phantom
    except ImportError:
        raise RuntimeError("regenerating the phantom needs manifold3d: pip install manifold3d"
                           ) from None
    return manifold3d


def union_surface(layout: Layout) -> tuple[np.ndarray, np.ndarray, list[tuple]]:
    """Boolean union of all tubes and balls; returns vertices, faces and the open-end discs.

    The discs are (centre, outward normal, radius, vessel name, "start"|"end").
    """
    m3 = _import_manifold()
    parts, discs = [], []
    for v in layout.vessels:
        verts, faces, ends = sweep_tube(v)
        parts.append((verts, faces))
        for (c, n, r), which, kind in zip(ends, ("start", "end"), (v.start, v.end),
                                          strict=True):
            if kind == "port":
                discs.append((c, n, r, v.name, which))
    for centre, radius in layout.balls:
        parts.append(sphere(centre, radius))
    solids = []
    for verts, faces in parts:
        mesh = m3.Mesh64(vert_properties=np.ascontiguousarray(verts, dtype=np.float64),
                         tri_verts=np.ascontiguousarray(faces, dtype=np.uint32))
        solid = m3.Manifold(mesh)
        if solid.status() != m3.Error.NoError:
            raise RuntimeError(f"a tube is not a closed manifold: {solid.status()}")
        solids.append(solid)
    out = m3.Manifold.batch_boolean(solids, m3.OpType.Add).to_mesh64()
    return (np.asarray(out.vert_properties, dtype=float)[:, :3],
            np.asarray(out.tri_verts, dtype=np.int64), discs)


def open_ends(vertices: np.ndarray, faces: np.ndarray, discs: list[tuple],
              tol: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """Remove the cap triangles of every open-end disc, and unused vertices."""
    keep = np.ones(len(faces), dtype=bool)
    tri = vertices[faces]
    for c, n, r, _name, _which in discs:
        off = np.abs((tri - c) @ n)
        rad = np.linalg.norm(tri - c, axis=2)
        on_disc = (off < tol).all(axis=1) & (rad <= r * (1 + 1e-6) + tol).all(axis=1)
        keep &= ~on_disc
    f = faces[keep]
    used = np.unique(f)
    remap = np.full(len(vertices), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return vertices[used], remap[f]


def binary_stl(vertices: np.ndarray, faces: np.ndarray, header: bytes = STL_HEADER) -> bytes:
    """Binary STL bytes (float32, unit facet normals)."""
    tri = vertices[faces].astype(np.float64)
    nrm = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-300)
    rec = np.zeros(len(faces), dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
    rec["n"] = nrm
    rec["v"] = tri
    return header.ljust(80, b" ")[:80] + struct.pack("<I", len(faces)) + rec.tobytes()


def markups_json(landmarks: dict[str, np.ndarray], system: str = "RAS") -> str:
    """A 3D Slicer markups (.mrk.json) point list of the landmarks."""
    points = [{"id": str(i + 1), "label": name,
               "position": [round(float(x), 4) for x in p], "positionStatus": "defined"}
              for i, (name, p) in enumerate(landmarks.items())]
    doc = {"@schema": "https://raw.githubusercontent.com/slicer/slicer/master/Modules/"
                      "Loadable/Markups/Resources/Schema/markups-schema-v1.0.3.json#",
           "markups": [{"type": "Fiducial", "coordinateSystem": system,
                        "coordinateUnits": "mm", "controlPoints": points}]}
    return json.dumps(doc, indent=2) + "\n"


def exact_centerlines_csv(layout: Layout, spacing: float = EXACT_SPACING_MM) -> str:
    """The exact centerline of every vessel: line_id, vessel, x, y, z, radius (mm)."""
    rows = ["line_id,vessel,x,y,z,radius"]
    for i, v in enumerate(layout.vessels):
        n = max(int(np.ceil(v.curve.length / spacing)), 1)
        s = np.linspace(0, v.curve.length, n + 1)
        for (x, y, z), r in zip(v.curve.point(s), v.radius(s), strict=True):
            rows.append(f"{i},{v.name},{x:.5f},{y:.5f},{z:.5f},{r:.5f}")
    return "\n".join(rows) + "\n"


def build_phantom(out_dir: str | Path, layout: Layout | None = None) -> dict[str, Path]:
    """Write ``cow.stl``, ``cow.mrk.json`` and ``cow_centerlines_exact.csv`` to ``out_dir``."""
    layout = layout or cow_layout()
    verts, faces, discs = union_surface(layout)
    verts, faces = open_ends(verts, faces, discs)
    out = Path(out_dir)
    return {
        "stl": write_atomic(out / "cow.stl", binary_stl(verts, faces)),
        "landmarks": write_atomic(out / "cow.mrk.json", markups_json(layout.landmarks)),
        "exact": write_atomic(out / "cow_centerlines_exact.csv", exact_centerlines_csv(layout)),
    }

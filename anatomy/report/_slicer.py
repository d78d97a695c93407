"""3D Slicer files of a plan: markups curves (``.mrk.json``, the schema Slicer writes,
markups-schema-v1.0.3) and the shaped wire as a surface model (binary STL with Slicer's
``SPACE=`` header), all in the vessel's coordinate system as it was loaded, in mm."""

from __future__ import annotations

import json
import struct
from pathlib import Path

import numpy as np

from plancore.fileio import write_atomic

SCHEMA_URL = ("https://raw.githubusercontent.com/slicer/slicer/master/Modules/Loadable/"
              "Markups/Resources/Schema/markups-schema-v1.0.3.json#")


def markups_document(kind: str, name: str, points_mm: np.ndarray, coordinate_system: str, *,
                     labels: list[str] | None = None, color: tuple[float, float, float] = (
                         1.0, 0.5, 0.0), description: str = "") -> dict:
    """A markups JSON document with one markup.

    Parameters
    ----------
    kind : "Curve" or "Fiducial" (Slicer's markup types)
    points_mm : (m, 3) float, mm, in ``coordinate_system``
    coordinate_system : "RAS" or "LPS"
    labels : one label per point (default NAME-1, NAME-2, ...)
    """
    pts = np.asarray(points_mm, dtype=float).reshape(-1, 3)
    system = coordinate_system.upper()
    if system not in ("RAS", "LPS"):
        raise ValueError(f"coordinate system {coordinate_system!r}: 3D Slicer files need RAS "
                         "or LPS")
    labels = labels or [f"{name}-{k + 1}" for k in range(len(pts))]
    control = [{"id": str(k + 1), "label": labels[k], "description": description,
                "associatedNodeID": "", "position": [float(x) for x in p],
                "orientation": [-1.0, -0.0, -0.0, -0.0, -1.0, -0.0, 0.0, 0.0, 1.0],
                "selected": True, "locked": True, "visibility": True,
                "positionStatus": "defined"} for k, p in enumerate(pts)]
    markup = {"type": kind, "name": name, "coordinateSystem": system, "coordinateUnits": "mm",
              "locked": True, "fixedNumberOfControlPoints": True,
              "labelFormat": "%N-%d", "lastUsedControlPointNumber": len(pts),
              "controlPoints": control, "measurements": [],
              "display": {"visibility": True, "opacity": 1.0, "color": list(color),
                          "selectedColor": list(color), "activeColor": [0.4, 1.0, 0.0],
                          "propertiesLabelVisibility": kind != "Curve",
                          "pointLabelsVisibility": kind != "Curve", "textScale": 3.0,
                          "glyphType": "Sphere3D", "glyphScale": 1.0, "glyphSize": 1.0,
                          "useGlyphScale": True, "sliceProjection": False,
                          "lineThickness": 0.2, "lineColorFadingStart": 1.0,
                          "lineColorFadingEnd": 10.0, "lineColorFadingSaturation": 1.0,
                          "lineColorFadingHueOffset": 0.0, "handlesInteractive": False,
                          "snapMode": "toVisibleSurface"}}
    if kind == "Curve":
        markup["curveType"] = "Linear"  # the polyline as planned, no spline overshoot
    return {"@schema": SCHEMA_URL, "markups": [markup]}


def write_markups(path: str | Path, document: dict) -> Path:
    """Write a markups document as Slicer does (indented JSON); returns the path."""
    return write_atomic(path, json.dumps(document, indent=4) + "\n")


def write_stl_model(path: str | Path, vertices: np.ndarray, faces: np.ndarray,
                    coordinate_system: str, name: str = "model") -> Path:
    """Binary STL whose 80-byte header carries ``SPACE=RAS|LPS`` (read by 3D Slicer)."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    tri = v[f]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    header = f"SPACE={coordinate_system.upper()} tipplan {name}".encode("ascii")[:80]
    rec = np.zeros(len(f), dtype=np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)),
                                           ("a", "<u2")]))
    rec["n"], rec["v"] = n, tri
    data = header.ljust(80, b" ") + struct.pack("<I", len(f)) + rec.tobytes()
    return write_atomic(path, data)

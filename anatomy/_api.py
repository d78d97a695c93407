"""From a vessel mesh and a path name to the tip target: :func:`target_from_vessel`."""

from __future__ import annotations

import sys
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ._errors import CenterlineError, NoPathError
from .centerlines import (
    CenterlineNetwork,
    extract_centerlines,
    read_centerlines,
)
from .centerlines._smooth import resample
from .mesh import VesselMesh, load_vessel, mesh_stem
from .paths import (
    NAME_RE,
    SIDE_RULE,
    Landmarks,
    NamedPath,
    end_points,
    landmarks_beside,
    load_landmarks,
    locate_landmark,
    path_side,
    path_words,
    resolve_named_path,
)
from .target import (
    DEFAULT_INTO_BRANCH_MM,
    DEFAULT_TIP_LENGTH_MM,
    TipWindow,
    base_frame,
    shaft_direction,
    smooth_path,
    tip_window,
    to_base,
)

DEFAULT_PATH = "ica_pcom"
DEFAULT_TARGET_SPACING_MM = 0.5


@dataclass
class AnatomyTarget:
    """The tip target on a vessel, with everything that led to it.

    Attributes
    ----------
    base_frame_points : (m, 3) float, mm, the window in the planner's base frame: row 0
        is the base at the origin, +z the shaft, last row the window's distal end
    patient_points : (m, 3) float, mm, the same points in the mesh's axes
    transform : (4, 4) float, ``p_patient = transform @ [p_base, 1]``
    shaft_direction : (3,) unit, patient axes
    window : TipWindow (arc lengths along ``path``)
    path : NamedPath; centerlines : CenterlineNetwork; vessel : VesselMesh
    landmarks : Landmarks or None
    provenance : dict for the plan JSON's ``target`` field
    """

    base_frame_points: np.ndarray
    patient_points: np.ndarray
    transform: np.ndarray
    shaft_direction: np.ndarray
    window: TipWindow
    path: NamedPath
    centerlines: CenterlineNetwork
    vessel: VesselMesh
    landmarks: Landmarks | None
    provenance: dict = field(default_factory=dict)

    @property
    def base_from_patient(self) -> np.ndarray:
        """Inverse of :attr:`transform` (4, 4)."""
        inv = np.eye(4)
        R = self.transform[:3, :3]
        inv[:3, :3] = R.T
        inv[:3, 3] = -R.T @ self.transform[:3, 3]
        return inv

    @property
    def path_words(self) -> str:
        """The path in words with its side (``"left ICA to left PComm; a name without -r
        is the left side, with -r the right"``)."""
        words = path_words(self.path.name)
        if path_side(self.path.name) is None:
            return words
        return f"{words}; {SIDE_RULE}"

    def to_dict(self) -> dict:
        """The plan JSON's ``target`` field: points in both frames, transform, provenance."""
        rnd = lambda a: np.round(np.asarray(a, dtype=float), 5).tolist()  # noqa: E731
        return {"kind": "anatomy", "frame": "base", "points_mm": rnd(self.base_frame_points),
                "patient_points_mm": rnd(self.patient_points),
                "patient_from_base": rnd(self.transform),
                "shaft_direction_patient": rnd(self.shaft_direction),
                **self.provenance}

    def summary_lines(self) -> list[str]:
        """Human-readable lines for a CLI summary."""
        p, w = self.path, self.window
        lines = [f"vessel   {self.vessel.source} ({len(self.vessel.faces)} faces, "
                 f"{len(self.vessel.ports)} ports, {self.vessel.coordinate_system})",
                 f"centerlines {self.centerlines.backend}: "
                 f"{len(self.centerlines.branches)} branches, "
                 f"{len(self.centerlines.junction_ids())} junctions, "
                 f"{self.centerlines.n_rings()} ring(s)",
                 f"path     {p.name} ({self.path_words}): {p.path.length:.1f} mm from "
                 f"{p.start!r} to {p.end!r}",
                 f"window   {w.s_start:.1f}-{w.s_end:.1f} mm along the path ({w.rule})"]
        lines += [f"note     {n}" for n in self.vessel.report.notes]
        return lines


def _choose_landmarks(mesh_path: Path, landmarks, vessel: VesselMesh,
                      units: str) -> Landmarks | None:
    if isinstance(landmarks, Landmarks):
        return landmarks
    src = Path(landmarks) if landmarks is not None else landmarks_beside(mesh_path)
    if src is None:
        return None
    return load_landmarks(src, mesh_system=vessel.coordinate_system, units=units)


def _inlet_near(point: np.ndarray, vessel: VesselMesh) -> int | None:
    """The port at ``point`` (within three radii + 2 mm), where a named path starts."""
    best, best_d = None, np.inf
    for p in vessel.ports:
        d = float(np.linalg.norm(point - p.centre))
        if d < best_d and d <= 3.0 * p.radius + 2.0:
            best, best_d = p.index, d
    return best


def _arc_length_at(points: np.ndarray, s: np.ndarray, point: np.ndarray) -> float:
    """Arc length (mm) of the foot of ``point`` on the polyline (points (m, 3), s (m,))."""
    a, ab = points[:-1], np.diff(points, axis=0)
    t = np.clip(np.einsum("ij,ij->i", point - a, ab) / np.maximum(
        np.einsum("ij,ij->i", ab, ab), 1e-300), 0.0, 1.0)
    k = int(np.argmin(np.linalg.norm(a + t[:, None] * ab - point, axis=1)))
    return float(s[k] + t[k] * (s[k + 1] - s[k]))


def _progress(enabled: bool):
    from tqdm import tqdm  # noqa: PLC0415

    # disable=None: tqdm shows the bar only when stderr is a terminal (not in a pipe/log)
    return tqdm(total=4, desc="anatomy", unit="step", file=sys.stderr,
                disable=None if enabled else True, leave=False)


def _network(vessel: VesselMesh, marks: Landmarks | None, start: np.ndarray,
             start_port: int | None, mesh_path: Path, *, centerlines: str | Path | None,
             backend: str, units: str, progress: bool) -> CenterlineNetwork:
    """The centerlines planning uses: read, or extracted with the inlet at ``start``."""
    inlet = start_port if start_port is not None else _inlet_near(start, vessel)
    seeds = None
    if len(vessel.ports) < 2:
        if marks is None:
            raise CenterlineError(f"{mesh_path}: the mesh has {len(vessel.ports)} open end(s); "
                                  "give landmarks at the vessel ends (--landmarks) so the "
                                  "centerlines have end points")
        # the path's start first: the minimal paths grow from the first seed
        seeds = [start] + [q for q in marks.points.values() if not np.allclose(q, start)]
    if centerlines is not None:
        return read_centerlines(centerlines, units=units, ports=vessel.ports, inlet=inlet)
    return extract_centerlines(vessel, backend=backend, inlet=inlet, seeds=seeds,
                               progress=progress)


def _snap_note(vessel: VesselMesh, marks: Landmarks | None) -> str:
    """What may explain a landmark outside the vessel (dropped pieces, axes, units)."""
    note = ""
    if vessel.report.dropped_faces:
        note = (f" (the mesh had {vessel.report.components} disconnected pieces and only "
                "the largest is used)")
    return note + ("" if marks is None else marks.hint())


def landmark_problems(vessel: VesselMesh, marks: Landmarks,
                      network: CenterlineNetwork | None = None, *,
                      mesh_path: str | Path | None = None, backend: str = "voronoi",
                      units: str = "mm", progress: bool = False) -> dict[str, str]:
    """What planning would refuse of each landmark, as planning words it.

    A landmark a path cannot name (letters, digits and '-' only), or one outside the
    vessel (:func:`anatomy.paths.locate_landmark`, the check :func:`target_from_vessel`
    makes of a path's ends). ``network`` defaults to the centerlines planning would
    extract (inlet at ``ica``, else the first landmark).

    Returns
    -------
    dict of landmark name -> one-line reason (only the refused ones)
    """
    problems: dict[str, str] = {}
    for name in marks.points:
        if not NAME_RE.match(name):
            problems[name] = (f"landmark {name!r} of {marks.source}: a --path cannot name it "
                              "(names are letters, digits and '-'); rename it in the file")
    if network is None:
        start = marks.points.get("ica", next(iter(marks.points.values())))
        network = _network(vessel, marks, start, None, Path(mesh_path or vessel.source),
                           centerlines=None, backend=backend, units=units,
                           progress=progress)
    note = _snap_note(vessel, marks)
    for name, point in marks.points.items():
        try:
            locate_landmark(network, name, point, note=note)
        except NoPathError as exc:
            problems.setdefault(name, str(exc))
    return problems


def target_from_vessel(mesh_path: str | Path | None = None, path: str = DEFAULT_PATH,
                       landmarks: str | Path | Landmarks | None = None, units: str = "mm",
                       coords: str | None = None, window_end_mm: float | None = None,
                       tip_length_mm: float = DEFAULT_TIP_LENGTH_MM, progress: bool = True,
                       *, centerlines: str | Path | None = None, backend: str = "voronoi",
                       into_branch_mm: float = DEFAULT_INTO_BRANCH_MM,
                       spacing_mm: float = DEFAULT_TARGET_SPACING_MM,
                       keep: str = "largest", label: int | None = None) -> AnatomyTarget:
    """Mesh -> centerlines -> named path -> tip window -> target in the base frame.

    Parameters
    ----------
    mesh_path : vessel surface (STL/OBJ/PLY/OFF, VTP/VTK with vtk); None = the bundled
        Circle of Willis phantom
    path : ``FROM_TO``, landmark or port names (``ica_pcom``, ``port0_port3``)
    landmarks : .mrk.json or plain JSON; None = ``NAME.mrk.json``/``NAME.landmarks.json``
        beside the mesh, if any
    units : the mesh file's units: "mm", "cm" or "m"
    coords : "ras" or "lps" (the mesh's axes); None = what the file states, else LPS
    window_end_mm : distal end of the window, arc length from the path's start (mm;
        negative counts back from the path's end); None = the default rule
    tip_length_mm : shapeable tip length, mm (window length)
    progress : progress bar on stderr
    centerlines : a centerline file (VMTK/Slicer VTP, or CSV x,y,z,radius[,line_id]) to
        use instead of computing them (same units and axes as the mesh)
    backend : "voronoi" (built in) or "vmtk"
    into_branch_mm : default window end past the last bifurcation, mm
    spacing_mm : spacing of the returned target points, mm
    label : the label value to mesh when ``mesh_path`` is a label map (NIfTI, NRRD)

    Raises
    ------
    TipplanError subclasses (MeshFileError, UnitsError, LandmarkError, PathNameError,
    NoPathError, CenterlineError, TargetWindowError), each with a one-line message
    (the missing-landmarks message also lists the ports).
    """
    if mesh_path is None:
        from .phantom import bundled_mesh_path  # noqa: PLC0415

        mesh_path = bundled_mesh_path()
    mesh_path = Path(mesh_path)
    with _progress(progress) as bar:
        vessel = load_vessel(mesh_path, units=units, coords=coords, keep=keep, label=label)
        bar.update(1)
        marks = _choose_landmarks(mesh_path, landmarks, vessel, units)
        mesh_name = mesh_stem(mesh_path)
        # check the names before the long step
        ends = end_points(path, marks, vessel.ports, mesh_name)
        (_a, pa, ka) = ends[0]
        network = _network(vessel, marks, pa, ka, mesh_path, centerlines=centerlines,
                           backend=backend, units=units, progress=progress)
        bar.update(1)
        named = resolve_named_path(network, path, marks, vessel.ports, mesh_name=mesh_name,
                                   dropped_note=_snap_note(vessel, marks))
        raw_path = named.path
        named = replace(named, path=smooth_path(raw_path))
        win = tip_window(named.path, tip_length_mm=tip_length_mm, window_end_mm=window_end_mm,
                         into_branch_mm=into_branch_mm, network=network)
        bar.update(1)
        pts, s = named.path.points, named.path.s
        keep_mask = (s > win.s_start) & (s < win.s_end)
        window_pts = np.vstack([
            [np.interp(win.s_start, s, pts[:, k]) for k in range(3)], pts[keep_mask],
            [np.interp(win.s_end, s, pts[:, k]) for k in range(3)]])
        patient, _ = resample(window_pts, spacing_mm)
        # the shaft from the unsmoothed centerline: smoothing biases a 3 mm chord on a bend
        shaft = shaft_direction(raw_path.points, raw_path.s,
                                _arc_length_at(raw_path.points, raw_path.s, patient[0]))
        T = base_frame(patient[0], shaft, patient[-1])
        base = to_base(T, patient)
        base[0] = 0.0
        bar.update(1)
    prov = {"vessel": vessel.provenance(), "centerlines": network.summary(),
            "path": named.to_dict(), "window": win.to_dict(),
            "tip_length_mm": float(tip_length_mm), "into_branch_mm": float(into_branch_mm),
            "landmarks": None if marks is None else marks.to_dict(),
            "coordinate_system": vessel.coordinate_system,
            "frame_rule": "origin at the window's proximal end; +z the path tangent over the "
                          "3 mm proximal to the window; +y away from the tip's sideways "
                          "displacement"}
    return AnatomyTarget(base, patient, T, shaft, win, named, network, vessel, marks, prov)

"""Figures of one plan, from plain arrays (matplotlib imported lazily, Agg, PNG files).

Never imported by the core math. Every ``*_figure`` function takes arrays in mm and
returns the matplotlib Figure; its ``plot_*`` twin writes it as a PNG and returns the
path.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ._figures import new_figure, save_png

_VIEWS = (("x", "y", 0, 1), ("x", "z", 0, 2), ("y", "z", 1, 2))
# the wall's projection: one opaque tone, so that overlapping vessels (and a tube seen
# end-on) do not stack into darker rings
_WALL_COLOUR = (0.95, 0.86, 0.86)
_EDGE_POSITIONS = {"left": (0.012, 0.5, "left", "center"), "right": (0.988, 0.5, "right", "center"),
                   "bottom": (0.5, 0.012, "center", "bottom"), "top": (0.5, 0.988, "center", "top")}


def _wall(ax, triangles: np.ndarray, i: int, j: int, box: tuple | None) -> None:
    """The vessel wall as the silhouette of its triangles projected onto the view.

    Only triangles that reach into ``box`` (lo, hi) of the view are drawn: the rest
    lies outside the axes' limits.
    """
    from matplotlib.collections import PolyCollection

    tri = triangles[:, :, [i, j]]
    if box is not None:
        lo, hi = box
        inside = np.all(tri.max(axis=1) >= lo, axis=1) & np.all(tri.min(axis=1) <= hi, axis=1)
        tri = tri[inside]
    # the focused views set their limits: no need to measure 20 000 triangles for them
    ax.add_collection(PolyCollection(tri, facecolors=_WALL_COLOUR, edgecolors="none",
                                     antialiased=False, rasterized=True, zorder=0.5),
                      autolim=box is None)


def _edge_letters(ax, letters: tuple[str, str, str, str]) -> None:
    """Orientation letters (left, right, bottom, top) inside the view's edges."""
    for (where, letter) in zip(("left", "right", "bottom", "top"), letters, strict=True):
        x, y, ha, va = _EDGE_POSITIONS[where]
        ax.text(x, y, letter, transform=ax.transAxes, ha=ha, va=va, fontsize=11,
                fontweight="bold", color="#1d2330", zorder=10, gid=f"orientation-{where}",
                bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none",
                      "alpha": 0.8})


def _legend_below(fig, ax, ncol: int, fontsize: float = 8.0) -> None:
    """The legend of ``ax`` at the figure's foot, under the panels (never over the data,
    and no search for a free place)."""
    handles, labels = ax.get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", bbox_to_anchor=(0.5, 0.005), ncol=ncol,
               fontsize=fontsize, frameon=False)


def plot_vessel_placement(path_points: np.ndarray, window_points: np.ndarray,
                          tip_points: np.ndarray, out_png: str | Path, **options: Any) -> Path:
    """:func:`vessel_placement_figure` written to ``out_png``; returns the path."""
    return save_png(vessel_placement_figure(path_points, window_points, tip_points,
                                            **options), out_png)


def vessel_placement_figure(
    path_points: np.ndarray,
    window_points: np.ndarray,
    tip_points: np.ndarray,
    *,
    network_lines: list[np.ndarray] | None = None,
    wall_triangles: np.ndarray | None = None,
    narrowest_point: np.ndarray | None = None,
    narrowest_label: str = "narrowest point",
    coordinate_system: str = "RAS",
    focus_margin_mm: float | None = 10.0,
    title: str = "",
) -> Path:
    """Vessel wall, path, target window and the planned tip placed on it, in three views.

    The views are axial, coronal and sagittal in the radiological convention
    (:func:`plancore.orientation.radiological_views`): the same picture for a RAS and an
    LPS mesh of the same anatomy, with the orientation letters at every edge.

    Parameters
    ----------
    path_points : (p, 3) float, mm, patient coordinates, the named path
    window_points : (w, 3) float, mm, the target window on it
    tip_points : (n+1, 3) float, mm, the planned tip in patient coordinates, base first
    network_lines : list of (q, 3) float, mm, optional other centerlines for context
    wall_triangles : (f, 3, 3) float, mm, optional vessel surface (drawn as its projection)
    narrowest_point : (3,) float, mm, optional point of least wall clearance on the wire
    coordinate_system : "RAS" or "LPS", the axes of every array
    focus_margin_mm : show the window and tip with this margin (None: everything)
    """
    from .orientation import WORDS, radiological_views

    fig = new_figure((15, 6.2), layout=None)
    fig.subplots_adjust(left=0.05, right=0.99, bottom=0.16, top=0.89, wspace=0.3)
    axes = fig.subplots(1, 3)
    focus = np.vstack([window_points, tip_points])
    for ax, view in zip(axes, radiological_views(coordinate_system), strict=True):
        i, j = view.horizontal, view.vertical
        box = None
        if focus_margin_mm is not None:
            box = (focus[:, [i, j]].min(axis=0) - focus_margin_mm,
                   focus[:, [i, j]].max(axis=0) + focus_margin_mm)
        if wall_triangles is not None:
            _wall(ax, wall_triangles, i, j, box)
        for line in network_lines or []:
            ax.plot(line[:, i], line[:, j], color="0.7", lw=1, zorder=1)
        ax.plot(path_points[:, i], path_points[:, j], color="tab:blue", lw=1.5,
                label="vessel path (centerline)", zorder=2)
        ax.plot(window_points[:, i], window_points[:, j], color="tab:orange", lw=5, alpha=0.6,
                label="target window", zorder=3)
        ax.plot(tip_points[:, i], tip_points[:, j], "-o", color="tab:red", ms=3, lw=1.5,
                label="planned tip", zorder=4)
        ax.plot(*tip_points[0, [i, j]], "ks", ms=6, label="tip base (shaft side)", zorder=5)
        ax.plot(*tip_points[-1, [i, j]], "o", mfc="white", mec="purple", mew=2, ms=8,
                label="distal end", zorder=5)
        if narrowest_point is not None:
            ax.plot(*np.asarray(narrowest_point)[[i, j]], "D", color="crimson", mec="black",
                    ms=7, label=narrowest_label, zorder=6)
        if box is not None:
            ax.set_xlim(box[0][0], box[1][0])
            ax.set_ylim(box[0][1], box[1][1])
        if view.flip_horizontal:
            ax.invert_xaxis()
        if view.flip_vertical:
            ax.invert_yaxis()
        names = "xyz"
        ax.set_xlabel(f"{names[i]} [mm] ({WORDS[view.left]} to {WORDS[view.right]})")
        ax.set_ylabel(f"{names[j]} [mm] ({WORDS[view.bottom]} to {WORDS[view.top]})")
        # fixed (focused) limits: let the axes box take the aspect, not the data limits
        ax.set_aspect("equal", adjustable="box" if focus_margin_mm is not None else "datalim")
        ax.grid(alpha=0.3)
        ax.set_title(view.name, fontsize=10)
        _edge_letters(ax, (view.left, view.right, view.bottom, view.top))
    _legend_below(fig, axes[0], ncol=6)
    fig.suptitle(title or "Vessel path, target window and planned tip (patient coordinates)")
    return fig


def plot_target_vs_plan(target_points: np.ndarray, predicted_points: np.ndarray,
                        per_point_errors: np.ndarray, out_png: str | Path, **options: Any) -> Path:
    """:func:`target_vs_plan_figure` written to ``out_png``; returns the path."""
    return save_png(target_vs_plan_figure(target_points, predicted_points, per_point_errors,
                                          **options), out_png)


def target_vs_plan_figure(
    target_points: np.ndarray,
    predicted_points: np.ndarray,
    per_point_errors: np.ndarray,
    *,
    title: str = "",
    frame_note: str = ("tip frame: origin at the tip's base where the straight shaft ends, "
                       "shaft along +z; the tip bends towards -y at roll 0"),
    frame_to_patient: np.ndarray | None = None,
    coordinate_system: str | None = None,
) -> Path:
    """Target and planned tip, three views, joints coloured by error.

    The base is a black square, the distal end a ringed dot; ``frame_note`` explains the
    frame under the title (in words a clinician reads). With ``frame_to_patient`` (an
    anatomy target) every view carries the anatomical letters of its edges.

    Parameters
    ----------
    target_points, predicted_points : (n+1, 3) float, mm, one common frame, base first
    per_point_errors : (n,) float, mm, joints base to tip (base left out)
    frame_to_patient : (3, 3) float, optional, columns: the frame's axes in patient axes
    coordinate_system : "RAS" or "LPS", the patient axes of ``frame_to_patient``
    """
    from .orientation import frame_edges

    fig = new_figure((15, 6.0), layout=None)
    fig.subplots_adjust(left=0.05, right=0.9, bottom=0.16, top=0.84, wspace=0.3)
    axes = fig.subplots(1, 3)
    err = np.asarray(per_point_errors, dtype=float)
    vmax = max(float(err.max()), 1e-6)
    names = ("seen along the shaft (x-y)", "side view (x-z)", "side view (y-z)")
    from matplotlib.collections import LineCollection

    for v, (ax, (a, b, i, j)) in enumerate(zip(axes, _VIEWS, strict=True)):
        ax.plot(target_points[:, i], target_points[:, j], "-", color="0.3", lw=2,
                label="target")
        ax.plot(predicted_points[:, i], predicted_points[:, j], "--", color="tab:blue", lw=1.5,
                label="planned (model)")
        ax.add_collection(LineCollection(  # each joint's error, target to plan
            np.stack([target_points[1:, [i, j]], predicted_points[1:, [i, j]]], axis=1),
            colors="tab:red", linewidths=1))
        sc = ax.scatter(predicted_points[1:, i], predicted_points[1:, j], c=err, cmap="viridis",
                        vmin=0, vmax=vmax, s=22, zorder=3)
        ax.plot(target_points[0, i], target_points[0, j], "ks", ms=6, label="base (shaft end)")
        ax.plot(target_points[-1, i], target_points[-1, j], "o", mfc="white", mec="purple",
                mew=2, ms=9, zorder=4, label="distal end")
        ax.annotate("distal end", target_points[-1, [i, j]], textcoords="offset points",
                    xytext=(6, 6), fontsize=8, color="purple")
        ax.set_xlabel(f"{a} [mm]")
        ax.set_ylabel(f"{b} [mm]")
        ax.set_title(names[v], fontsize=10)
        ax.set_aspect("equal", adjustable="datalim")
        ax.margins(0.12)
        ax.grid(alpha=0.3)
        if frame_to_patient is not None and coordinate_system is not None:
            _edge_letters(ax, frame_edges(frame_to_patient, coordinate_system, i, j))
    fig.colorbar(sc, cax=fig.add_axes((0.925, 0.22, 0.012, 0.56)),
                 label="per-point error [mm]")
    _legend_below(fig, axes[0], ncol=4)
    fig.suptitle((title or "Target vs planned tip (red: per-point error)")
                 + (f"\n{frame_note}" if frame_note else ""), fontsize=11)
    return fig


# a joint label's room along the axis, as a fraction of its width: closer labels are
# put on the next row up
_LABEL_ROOM = 0.035
_LABEL_ROW_PT = 9


def label_rows(x: np.ndarray, span: float, room: float = _LABEL_ROOM) -> np.ndarray:
    """Row (0, 1, ...) of each label at ``x`` so that labels on one row keep ``room``.

    Greedy, left to right: the lowest row whose last label is at least ``room * span``
    away. (q,) float -> (q,) int.
    """
    order = np.argsort(np.asarray(x, dtype=float), kind="stable")
    last: list[float] = []
    rows = np.zeros(len(order), dtype=int)
    for k in order:
        xk = float(x[k])
        for r, xl in enumerate(last):
            if xk - xl >= room * span:
                rows[k], last[r] = r, xk
                break
        else:
            rows[k] = len(last)
            last.append(xk)
    return rows


def plot_error_along_wire(per_point_errors: np.ndarray, joint_arc_lengths_mm: np.ndarray,
                          shapeable_length_mm: float, out_png: str | Path, *,
                          title: str = "") -> Path:
    """:func:`error_along_wire_figure` written to ``out_png``; returns the path."""
    return save_png(error_along_wire_figure(per_point_errors, joint_arc_lengths_mm,
                                            shapeable_length_mm, title=title), out_png)


def error_along_wire_figure(
    per_point_errors: np.ndarray,
    joint_arc_lengths_mm: np.ndarray,
    shapeable_length_mm: float,
    *,
    title: str = "",
):
    """Per-point error along the wire in mm and in % of the shapeable length.

    With free feeds the joints are unevenly spaced: every bar is as wide as its closer
    neighbour allows, and labels that would touch go on rows above.

    Parameters
    ----------
    per_point_errors : (n,) float, mm, joints base to tip
    joint_arc_lengths_mm : (n,) float, mm, arc length of each joint from the base
    shapeable_length_mm : float, mm
    """
    err = np.asarray(per_point_errors, dtype=float)
    s = np.asarray(joint_arc_lengths_mm, dtype=float)
    fig = new_figure((7.5, 4.4), layout=None)
    fig.subplots_adjust(left=0.11, right=0.88, bottom=0.21, top=0.91)
    ax = fig.subplots()
    n = err.size
    labels = [str(k) for k in range(n, 0, -1)]  # joint p_n ... p_1
    # one width for every bar, narrower than the closest two joints (free feeds)
    gaps = np.diff(np.concatenate([[0.0], s]))
    width = float(min(0.6 * shapeable_length_mm / max(n, 1), 0.7 * gaps.min())) if n else 0.6
    ax.bar(s, err, width=width, color="tab:blue")
    ax.set_xlabel("arc length from the base [mm]   (joint k above each bar)")
    ax.set_ylabel("per-point error [mm]")
    span = max(float(shapeable_length_mm), float(s.max()) if n else 1.0)
    ax.set_xlim(0.0, span + width)
    rows = label_rows(s, span)
    for x, e, lab, r in zip(s, err, labels, rows, strict=True):
        ax.annotate(lab, (x, e), textcoords="offset points",
                    xytext=(0, 3 + _LABEL_ROW_PT * int(r)), ha="center", fontsize=7,
                    gid="joint-label")
    ax.set_ylim(0.0, max(float(err.max()) if n else 0.0, 1e-6) * (1.15 + 0.08 * int(rows.max()
                                                                                  if n else 0)))
    sec = ax.secondary_yaxis("right", functions=(lambda e: 100 * e / shapeable_length_mm,
                                                  lambda p: p * shapeable_length_mm / 100))
    sec.set_ylabel("% of shapeable length")
    rms = float(np.sqrt(np.mean(err**2)))
    ax.axhline(rms, color="tab:red", ls="--", lw=1, label=f"RMS {rms:.3f} mm")
    _legend_below(fig, ax, ncol=1)
    ax.grid(alpha=0.3, axis="y")
    ax.set_title(title or "Segment-wise error along the wire")
    return fig

"""Figures of one plan, from plain arrays (matplotlib imported lazily, Agg, PNG files).

Never imported by the core math. Every function takes arrays in mm and a path and
returns the path it wrote.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ._figures import new_figure, save_png

_VIEWS = (("x", "y", 0, 1), ("x", "z", 0, 2), ("y", "z", 1, 2))
# patient-axis views by their clinical names (RAS/LPS: x left-right, y front-back, z up)
_VIEW_NAMES = ("axial (from above)", "coronal (from the front)", "sagittal (from the side)")


def _wall(ax, triangles: np.ndarray, i: int, j: int) -> None:
    """The vessel wall as the shadow of its triangles projected onto the view."""
    from matplotlib.collections import PolyCollection

    ax.add_collection(PolyCollection(triangles[:, :, [i, j]], facecolors=(0.80, 0.45, 0.45, 0.08),
                                     edgecolors="none", zorder=0.5))


def plot_vessel_placement(
    path_points: np.ndarray,
    window_points: np.ndarray,
    tip_points: np.ndarray,
    out_png: str | Path,
    *,
    network_lines: list[np.ndarray] | None = None,
    wall_triangles: np.ndarray | None = None,
    narrowest_point: np.ndarray | None = None,
    narrowest_label: str = "narrowest point",
    axis_labels: tuple[str, str, str] = ("x (R)", "y (A)", "z (S)"),
    view_names: tuple[str, str, str] | None = _VIEW_NAMES,
    focus_margin_mm: float | None = 10.0,
    title: str = "",
) -> Path:
    """Vessel wall, path, target window and the planned tip placed on it, in three views.

    Parameters
    ----------
    path_points : (p, 3) float, mm, patient coordinates, the named path
    window_points : (w, 3) float, mm, the target window on it
    tip_points : (n+1, 3) float, mm, the planned tip in patient coordinates, base first
    network_lines : list of (q, 3) float, mm, optional other centerlines for context
    wall_triangles : (f, 3, 3) float, mm, optional vessel surface (drawn as its projection)
    narrowest_point : (3,) float, mm, optional point of least wall clearance on the wire
    view_names : titles of the x-y, x-z and y-z views (None: no titles)
    focus_margin_mm : show the window and tip with this margin (None: everything)
    """
    fig = new_figure((15, 5.6))
    axes = fig.subplots(1, 3)
    focus = np.vstack([window_points, tip_points])
    for v, (ax, (_, _, i, j)) in enumerate(zip(axes, _VIEWS, strict=True)):
        if wall_triangles is not None:
            _wall(ax, wall_triangles, i, j)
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
        if focus_margin_mm is not None:
            lo = focus[:, [i, j]].min(axis=0) - focus_margin_mm
            hi = focus[:, [i, j]].max(axis=0) + focus_margin_mm
            ax.set_xlim(lo[0], hi[0])
            ax.set_ylim(lo[1], hi[1])
        ax.set_xlabel(f"{axis_labels[i]} [mm]")
        ax.set_ylabel(f"{axis_labels[j]} [mm]")
        # fixed (focused) limits: let the axes box take the aspect, not the data limits
        ax.set_aspect("equal", adjustable="box" if focus_margin_mm is not None else "datalim")
        ax.grid(alpha=0.3)
        if view_names is not None:
            ax.set_title(view_names[v], fontsize=10)
    axes[0].legend(loc="best", fontsize=7.5)
    fig.suptitle(title or "Vessel path, target window and planned tip (patient coordinates)")
    return save_png(fig, out_png)


def plot_target_vs_plan(
    target_points: np.ndarray,
    predicted_points: np.ndarray,
    per_point_errors: np.ndarray,
    out_png: str | Path,
    *,
    title: str = "",
    frame_note: str = ("tip frame: origin at the tip's base where the straight shaft ends, "
                       "shaft along +z; the tip bends towards -y at roll 0"),
) -> Path:
    """Target and planned tip, three views, joints coloured by error.

    The base is a black square, the distal end a ringed dot; ``frame_note`` explains the
    frame under the title (in words a clinician reads).

    Parameters
    ----------
    target_points, predicted_points : (n+1, 3) float, mm, one common frame, base first
    per_point_errors : (n,) float, mm, joints base to tip (base left out)
    """
    fig = new_figure((15, 5.6))
    axes = fig.subplots(1, 3)
    err = np.asarray(per_point_errors, dtype=float)
    vmax = max(float(err.max()), 1e-6)
    names = ("seen along the shaft (x-y)", "side view (x-z)", "side view (y-z)")
    for v, (ax, (a, b, i, j)) in enumerate(zip(axes, _VIEWS, strict=True)):
        ax.plot(target_points[:, i], target_points[:, j], "-", color="0.3", lw=2,
                label="target")
        ax.plot(predicted_points[:, i], predicted_points[:, j], "--", color="tab:blue", lw=1.5,
                label="planned (model)")
        for k in range(1, target_points.shape[0]):
            ax.plot([target_points[k, i], predicted_points[k, i]],
                    [target_points[k, j], predicted_points[k, j]], color="tab:red", lw=1)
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
        ax.grid(alpha=0.3)
    fig.colorbar(sc, ax=axes, shrink=0.8, label="per-point error [mm]")
    axes[0].legend(loc="best", fontsize=8)
    fig.suptitle((title or "Target vs planned tip (red: per-point error)")
                 + (f"\n{frame_note}" if frame_note else ""), fontsize=11)
    return save_png(fig, out_png)


def plot_error_along_wire(
    per_point_errors: np.ndarray,
    joint_arc_lengths_mm: np.ndarray,
    shapeable_length_mm: float,
    out_png: str | Path,
    *,
    title: str = "",
) -> Path:
    """Per-point error along the wire in mm and in % of the shapeable length.

    Parameters
    ----------
    per_point_errors : (n,) float, mm, joints base to tip
    joint_arc_lengths_mm : (n,) float, mm, arc length of each joint from the base
    shapeable_length_mm : float, mm
    """
    err = np.asarray(per_point_errors, dtype=float)
    s = np.asarray(joint_arc_lengths_mm, dtype=float)
    fig = new_figure((7.5, 4.2))
    ax = fig.subplots()
    n = err.size
    labels = [str(k) for k in range(n, 0, -1)]  # joint p_n ... p_1
    ax.bar(s, err, width=0.6 * (s[1] - s[0] if n > 1 else 1.0), color="tab:blue")
    ax.set_xlabel("arc length from the base [mm]   (joint k above each bar)")
    ax.set_ylabel("per-point error [mm]")
    for x, e, lab in zip(s, err, labels, strict=True):
        ax.annotate(lab, (x, e), textcoords="offset points", xytext=(0, 3), ha="center",
                    fontsize=7)
    sec = ax.secondary_yaxis("right", functions=(lambda e: 100 * e / shapeable_length_mm,
                                                  lambda p: p * shapeable_length_mm / 100))
    sec.set_ylabel("% of shapeable length")
    rms = float(np.sqrt(np.mean(err**2)))
    ax.axhline(rms, color="tab:red", ls="--", lw=1, label=f"RMS {rms:.3f} mm")
    ax.legend(loc="upper left", fontsize=8)
    ax.grid(alpha=0.3, axis="y")
    ax.set_title(title or "Segment-wise error along the wire")
    return save_png(fig, out_png)

"""Figures of the paper benchmark (Table I by simulation), saved as PNG files.

matplotlib is imported inside the functions (never by the core math) and drawn on an
Agg canvas through the object-oriented API, so the caller's pyplot backend is left
alone. Every function takes a :class:`~plancore.paper_validation.SimulatedTable` (and
optionally the paper's :class:`~plancore.paper_validation.ErrorTable`), writes the PNG
atomically and returns its path.

- :func:`plot_centerlines`: the paper's "Predicted vs realized centerlines" (its
  Fig. "shapes"): per shape, the model's prediction against a few realised Monte Carlo
  wires, in the camera plane (the base frame's y-z plane).
- :func:`plot_segment_errors`: the paper's "Segment-wise errors": per shape, e_k at the
  joints along the wire (mm and % of the shapeable length), the Monte Carlo median and
  5-95 % band, with the paper's min, max and mean as markers.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ._figures import new_figure, save_png
from .paper_validation import ErrorTable, SimulatedTable


def _panels(fig: Any, count: int) -> list[Any]:
    rows = 1 if count <= 2 else 2
    cols = 1 if count == 1 else 2
    axes = fig.subplots(rows, cols, squeeze=False).ravel()
    for ax in axes[count:]:
        ax.set_visible(False)
    return list(axes[:count])


def _theta_note(table: SimulatedTable) -> str:
    noise = table.noise
    return (f"plan theta {np.degrees(table.plan_theta_rad):.3f} deg, wire mean "
            f"{np.degrees(table.true_theta_rad):.3f} deg; sigma wire "
            f"{np.degrees(noise.wire_theta_sigma_rad):.2f} deg, pinch "
            f"{np.degrees(noise.pinch_theta_sigma_rad):.2f} deg, roll "
            f"{np.degrees(noise.roll_sigma_rad):.1f} deg, feed {noise.feed_sigma_mm:.3f} mm"
            + (f", camera {table.measurement_sigma_mm:.2f} mm"
               if table.measurement_sigma_mm > 0 else ""))


def plot_centerlines(table: SimulatedTable, out_png: str | Path, *, n_show: int = 5,
                     title: str = "") -> Path:
    """Predicted vs realised centerlines per shape, in the camera plane.

    Parameters
    ----------
    table : SimulatedTable with ``examples`` kept (its realised wires, mm)
    out_png : output path
    n_show : realised wires drawn per shape (at most the kept examples)
    title : figure title (default names the noise model)

    Horizontal axis z (along the shaft), vertical y, both mm, equal scale; the base is
    at the origin. Blue: model prediction at the plan's theta; grey dashed: a wire that
    bends exactly the true mean theta (the calibration bias alone); red: realised
    wires; thin red connectors: the first wire's joint errors.
    """
    fig = new_figure((11, 9.5))
    shapes = table.shapes
    axes = _panels(fig, len(shapes))
    for ax, shape, letter in zip(axes, shapes, "abcdefgh", strict=False):
        st = table.stats[shape]
        pred, wires = st.predicted, st.examples[:n_show]
        for i, w in enumerate(wires):
            ax.plot(w[:, 2], w[:, 1], "-", color="tab:red", lw=1.0, alpha=0.55,
                    label="realised wires (MC)" if i == 0 else None, zorder=2)
        if len(wires):
            w = wires[0]
            for a, b in zip(pred[1:], w[1:], strict=True):
                ax.plot([a[2], b[2]], [a[1], b[1]], color="tab:red", lw=0.8, zorder=2)
        ax.plot(st.bias_only[:, 2], st.bias_only[:, 1], "--", color="0.45", lw=1.2,
                label="wire at mean theta, no noise", zorder=3)
        ax.plot(pred[:, 2], pred[:, 1], "-o", color="tab:blue", lw=2.0, ms=3.5,
                label="model prediction", zorder=4)
        ax.plot([0], [0], "ks", ms=6, label="base (Stabilizer)", zorder=5)
        ax.set_title(f"{letter}) {shape}: expected mean e {st.expected('mean'):.2f} mm, "
                     f"max {st.expected('max'):.2f} mm", fontsize=10)
        ax.set_xlabel("z along the shaft [mm]")
        ax.set_ylabel("y [mm] (camera plane)")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="lower left", fontsize=8)
    fig.suptitle(title or "Predicted (model) vs realised centerlines, camera plane\n"
                 + _theta_note(table), fontsize=10)
    return save_png(fig, out_png)


def plot_segment_errors(table: SimulatedTable, out_png: str | Path, *,
                        reference: ErrorTable | None = None,
                        bias_only: SimulatedTable | None = None, title: str = "") -> Path:
    """Per-joint camera-plane error along the wire, per shape.

    Parameters
    ----------
    table : SimulatedTable (its per-joint errors of all wires, mm)
    out_png : output path
    reference : the paper's Table I; its min, max (dotted) and mean (dash-dot) are drawn
        as horizontal markers
    bias_only : the deterministic bias-only table, drawn as a dashed line
    title : figure title

    Bottom axis: arc length from the base in mm (joint k = n at the left, tip k = 1 at
    the right); top axis: the same in % of the shapeable length.
    """
    fig = new_figure((11, 8.5))
    shapes = table.shapes
    axes = _panels(fig, len(shapes))
    top = max(float(np.quantile(st.joint_errors, 0.95, axis=0).max())
              for st in table.stats.values())
    if reference is not None:
        top = max(top, max(r[1] for r in reference.rows.values()))
    for ax, shape in zip(axes, shapes, strict=True):
        st = table.stats[shape]
        s = st.arc_length_mm
        length = float(s[-1])
        q05, q50, q95 = st.joint_quantiles((0.05, 0.5, 0.95))
        ax.fill_between(s, q05, q95, color="tab:red", alpha=0.2, lw=0,
                        label="simulated 5-95 %")
        ax.plot(s, q50, "-o", color="tab:red", ms=3.5, lw=1.5, label="simulated median")
        ax.plot(s, st.joint_errors.mean(axis=0), ":", color="tab:red", lw=1.2,
                label="simulated mean")
        if bias_only is not None and shape in bias_only.stats:
            ax.plot(s, bias_only.stats[shape].joint_errors[0], "--", color="0.35", lw=1.2,
                    label=f"bias only (plan {np.degrees(bias_only.plan_theta_rad):.2f} vs "
                          f"wire {np.degrees(bias_only.true_theta_rad):.3f} deg)")
        if reference is not None and shape in reference.rows:
            lo, hi, mean = reference.rows[shape]
            ax.axhline(lo, color="tab:blue", ls=":", lw=1.3, label="paper min / max")
            ax.axhline(hi, color="tab:blue", ls=":", lw=1.3)
            ax.axhline(mean, color="tab:blue", ls="-.", lw=1.3, label="paper mean")
        ax.set_xlim(0, length * 1.02)
        ax.set_ylim(0, top * 1.08)
        ax.set_xlabel("arc length from base [mm] (joint k = n ... 1)")
        ax.set_ylabel("camera-plane error e_k [mm]")
        sec = ax.secondary_xaxis("top", functions=(lambda x, L=length: 100 * x / L,
                                                   lambda p, L=length: p * L / 100))
        sec.set_xlabel("% of shapeable length", fontsize=8)
        ax.set_title(shape, fontsize=10, fontweight="bold")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper left", fontsize=7.5)
    fig.suptitle(title or f"Segment-wise errors, {table.n_wires} simulated wires per shape\n"
                 + _theta_note(table), fontsize=10)
    return save_png(fig, out_png)

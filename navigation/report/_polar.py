"""The torque windows of every tip on one polar plot (for reports)."""

from __future__ import annotations

import io

import numpy as np

from .._study import NavigationStudy

_COLOURS = {"success": "#2e9d4f", "wrong_branch": "#d1495b", "stalled": "#edae49",
            "buckled": "#8d5a97", "force_limit": "#00798c", "left_region": "#555555",
            "not_reached": "#bbbbbb", "timeout": "#000000"}


def torque_window_figure(study: NavigationStudy) -> bytes:
    """PNG bytes: one ring per tip, a wedge per roll coloured by its outcome."""
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    fig = plt.figure(figsize=(7.2, 6.4), dpi=130)
    ax = fig.add_subplot(projection="polar")
    ax.set_theta_zero_location("N")
    # rolls are clockwise seen from the proximal end (the operator's view along the wire)
    ax.set_theta_direction(-1)
    n_tips = len(study.sweeps)
    for i, sw in enumerate(study.sweeps):
        k = len(sw.runs)
        width = 2 * np.pi / max(k, 1)
        for run, roll in zip(sw.runs, sw.window.rolls_rad, strict=True):
            ax.bar(roll, 0.8, width=width * 0.95, bottom=n_tips - i - 0.4,
                   color=_COLOURS.get(run.outcome, "#999999"), edgecolor="white",
                   linewidth=0.5)
    ax.set_yticks([])
    ax.set_ylim(0, n_tips + 0.6)
    # each ring named on the 45 deg ray, on a white box (one ring per tip, outermost first)
    for i, sw in enumerate(study.sweeps):
        ax.text(np.deg2rad(45.0), n_tips - i, f"{sw.name}  {100 * sw.window.fraction:.0f}%",
                fontsize=7, ha="center", va="center",
                bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none",
                      "alpha": 0.85})
    ax.set_xticks(np.deg2rad(np.arange(0, 360, 30)))
    ax.set_xticklabels([f"{d}°" for d in range(0, 360, 30)], fontsize=8)
    handles = [plt.Rectangle((0, 0), 1, 1, color=c) for c in _COLOURS.values()]
    used = {r.outcome for sw in study.sweeps for r in sw.runs}
    keep = [(h, o.replace("_", " ")) for h, o in zip(handles, _COLOURS, strict=True)
            if o in used]
    ax.legend([h for h, _ in keep], [o for _, o in keep], loc="upper left",
              bbox_to_anchor=(1.02, 1.0), fontsize=8, frameon=False)
    sc = study.scene
    ax.set_title(f"Torque windows: {sc.name}, target {sc.route.target_name}\n"
                 "proximal roll, clockwise seen from the operator; 0° = the plan's orientation",
                 fontsize=9)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    return buf.getvalue()

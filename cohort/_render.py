"""Three patients of the study rendered in 3D (their surfaces, the studied paths' ends and
each case's result), for the report."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

# the target landmark of each path type, its colour in the figures
PATH_COLOURS = {"pcom": "tab:green", "mca": "tab:red", "a1": "tab:blue", "aca": "tab:blue"}
LIGHT = np.array([0.3, 0.5, 0.8])


def _shaded(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    tri = vertices[faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    shade = 0.35 + 0.6 * np.abs(n @ (LIGHT / np.linalg.norm(LIGHT)))
    rgba = np.ones((len(faces), 4))
    rgba[:, :3] = shade[:, None] * np.array([0.85, 0.75, 0.72])
    rgba[:, 3] = 0.35
    return rgba


def _result_text(rows: Any) -> list[str]:
    lines = []
    for _, r in rows.sort_values("path").iterrows():
        p = "+" if r["nav_planned_success"] >= 0.5 else "-"
        s = "+" if r["nav_std_success"] >= 0.5 else "-"
        lines.append(f"{r['path']}: planned {p} ({100 * r['nav_planned_window']:.0f} %), "
                     f"{r['nav_std_family']} {s} ({100 * r['nav_std_window']:.0f} %)")
    return lines


def render_patients(seed: int, cases: Any, path: Path, max_patients: int = 3) -> Path | None:
    """The first ``max_patients`` population patients of ``cases`` (result rows) with the
    target ends of their paths and, per case, planned and best standard tip: success at
    the chosen torque (+/-) and torque window. None when there is no population case."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: PLC0415

    from anatomy.population import sample_patient  # noqa: PLC0415
    from plancore._figures import new_figure, save_png  # noqa: PLC0415

    pop = cases[cases["source"] == "population"]
    ids = sorted(pop["patient_index"].unique())[:max_patients]
    if not ids:
        return None
    fig = new_figure((5.0 * len(ids), 5.6), layout=None)
    for k, idx in enumerate(ids):
        ax = fig.add_subplot(1, len(ids), k + 1, projection="3d")
        _patient, mesh = sample_patient(seed, int(idx))
        V, F = mesh.vertices, mesh.faces
        ax.add_collection3d(Poly3DCollection(V[F], facecolors=_shaded(V, F),
                                             edgecolor="none"))
        rows = pop[pop["patient_index"] == idx]
        for _, r in rows.iterrows():
            end = r["path"].split("_")[-1]
            colour = PATH_COLOURS.get(r["path_type"], "k")
            p = mesh.landmarks.get(end)
            if p is None:
                continue
            ok = r["nav_planned_success"] >= 0.5
            ax.scatter(*p, s=60, color=colour, marker="o" if ok else "x", depthshade=False)
            ax.text(*(p + np.array([0.0, 0.0, 2.0])), end, fontsize=7, color=colour)
        lo, hi = V.min(axis=0), V.max(axis=0)
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_zlim(lo[2], hi[2])
        ax.set_box_aspect(hi - lo)
        ax.view_init(elev=35, azim=-110)
        ax.set_axis_off()
        side = rows["side"].iloc[0] if len(rows) else "left"
        pre = f"{side}_"
        title = (f"{rows['patient_id'].iloc[0]} ({side}): siphon "
                 f"{_patient.row()[pre + 'siphon']}, PComm {_patient.row()[pre + 'pcom_variant']}")
        ax.set_title(title + "\n" + "\n".join(_result_text(rows)), fontsize=7)
    # the panel titles are five lines: keep them clear of the figure's own title
    fig.subplots_adjust(left=0.0, right=1.0, bottom=0.0, top=0.80, wspace=0.02)
    fig.suptitle("Three patients of the study (o: the planned tip enters at its torque, "
                 "x: it does not; % = torque window)", fontsize=9, y=0.995)
    return save_png(fig, path)

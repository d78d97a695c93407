"""``report.html``: the plan in 3D in a browser, one self-contained file (plotly.js
embedded, no network), with the summary numbers beside the scene."""

from __future__ import annotations

import html
from pathlib import Path

import numpy as np

from plancore.fileio import write_atomic

from ._geometry import decimated, tube_surface
from ._scene import PlanScene

# clearance colours: red at or below 0 (touching the wall), green from this on (mm)
CLEARANCE_GREEN_MM = 0.5

_PAGE = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{title}</title>
<style>
body {{ margin: 0; font-family: system-ui, -apple-system, "Segoe UI", sans-serif;
       color: #1d2330; background: #f6f7f9; }}
main {{ display: grid; grid-template-columns: minmax(0, 1fr) 340px; height: 100vh; }}
#scene {{ min-width: 0; overflow: hidden; background: #fff; }}
aside {{ padding: 16px 18px; overflow-y: auto; border-left: 1px solid #dde1e7; }}
h1 {{ font-size: 17px; margin: 0 0 4px 0; }}
p.sub {{ font-size: 12.5px; color: #566074; margin: 0 0 12px 0; }}
table {{ border-collapse: collapse; width: 100%; font-size: 13px; }}
td {{ padding: 4px 2px; border-bottom: 1px solid #e6e9ee; vertical-align: top; }}
td.k {{ color: #566074; width: 46%; }}
td.v {{ font-variant-numeric: tabular-nums; }}
.warn {{ color: #b3261e; font-weight: 600; }}
p.note {{ font-size: 12px; color: #566074; margin-top: 14px; line-height: 1.45; }}
</style></head>
<body><main>
<div id="scene">{figure}</div>
<aside>
<h1>{title}</h1>
<p class="sub">{subtitle}</p>
<table>{rows}</table>
<p class="note">{note}</p>
</aside>
</main></body></html>
"""


def _lines(lines: list[np.ndarray]) -> tuple[list, list, list]:
    xs: list = []
    ys: list = []
    zs: list = []
    for q in lines:
        xs += [*q[:, 0].tolist(), None]
        ys += [*q[:, 1].tolist(), None]
        zs += [*q[:, 2].tolist(), None]
    return xs, ys, zs


def _axis_titles(system: str) -> tuple[str, str, str]:
    if system == "LPS":
        return "x: right → left [mm]", "y: anterior → posterior [mm]", "z: inferior → superior [mm]"
    if system == "RAS":
        return "x: left → right [mm]", "y: posterior → anterior [mm]", "z: inferior → superior [mm]"
    return "x [mm]", "y [mm]", "z (shaft) [mm]"


def _camera(scene: PlanScene, view_mm: float = 28.0) -> dict:
    """Equal-scale axes over everything drawn, the camera aimed at the planned tip.

    plotly's camera lives in normalised scene units: each axis range maps onto its
    aspect ratio, centred on 0.
    """
    parts = [scene.planned_points, scene.window_points]
    if scene.vessel_vertices is not None:
        parts.append(scene.vessel_vertices)
    allp = np.vstack(parts)
    lo, hi = allp.min(axis=0) - 1.0, allp.max(axis=0) + 1.0
    span = hi - lo
    ratio = span / span.max()
    tip = 0.5 * (scene.planned_points.min(axis=0) + scene.planned_points.max(axis=0))
    centre = (tip - 0.5 * (lo + hi)) / span * ratio
    # look from anterior-superior-lateral, close enough that about view_mm fills the view
    direction = np.array([1.0, 1.2, 0.7]) if scene.coordinate_system != "LPS" else np.array(
        [-1.0, -1.2, 0.7])
    direction /= np.linalg.norm(direction)
    eye = centre + direction * (1.3 * view_mm / span.max())
    axes = {f"{a}axis": {"range": [float(lo[k]), float(hi[k])]} for k, a in enumerate("xyz")}
    return {"aspectmode": "manual",
            "aspectratio": dict(zip("xyz", (float(r) for r in ratio), strict=True)),
            "camera": {"center": dict(zip("xyz", (float(c) for c in centre), strict=True)),
                       "eye": dict(zip("xyz", (float(e) for e in eye), strict=True)),
                       "up": {"x": 0, "y": 0, "z": 1}}, **axes}


# the orientation cue: axes this long (mm) beside the tip, lettered at both ends
CUE_LENGTH_MM = 4.0
# the narrowest point's label sits this far (pixels) up and right of it, with an arrow
LABEL_OFFSET_PX = (70, -55)
# one background over the whole scene: no band where the view runs past the axis walls
SCENE_BACKGROUND = "#f3f5f8"


def orientation_cue(scene: PlanScene) -> tuple[np.ndarray, list[dict]]:
    """Short axes beside the planned tip and their anatomical letters.

    Returns the cue's line points ((9, 3) with NaN breaks, mm) and one scene annotation
    per axis end (``x, y, z, text``); none for a point target (no patient axes).
    """
    from plancore.orientation import OPPOSITE, axis_letters

    if scene.coordinate_system not in ("RAS", "LPS"):
        return np.empty((0, 3)), []
    p = scene.planned_points
    lo, hi = p.min(axis=0), p.max(axis=0)
    origin = lo - 0.25 * (hi - lo) - CUE_LENGTH_MM  # off the tip's box, on its low corner
    pts, notes = [], []
    for k, letter in enumerate(axis_letters(scene.coordinate_system)):
        e = np.zeros(3)
        e[k] = CUE_LENGTH_MM
        a, b = origin - e, origin + e
        pts += [a, b, np.full(3, np.nan)]
        for end, text in ((b, letter), (a, OPPOSITE[letter])):
            notes.append({"x": float(end[0]), "y": float(end[1]), "z": float(end[2]),
                          "text": f"<b>{text}</b>", "showarrow": False,
                          "font": {"size": 15, "color": "#1d2330"},
                          "bgcolor": "rgba(255,255,255,0.75)"})
    return np.array(pts), notes


def narrowest_annotation(scene: PlanScene) -> dict | None:
    """The narrowest point's label as a scene annotation: drawn over the 3D view (never
    behind the wire), offset from the point with an arrow to it."""
    q = scene.narrowest_point
    if q is None:
        return None
    return {"x": float(q[0]), "y": float(q[1]), "z": float(q[2]),
            "text": f"narrowest: {scene.narrowest_clearance_mm:.2f} mm to the wall",
            "showarrow": True, "arrowhead": 2, "arrowwidth": 1.5, "arrowcolor": "#d7191c",
            "ax": LABEL_OFFSET_PX[0], "ay": LABEL_OFFSET_PX[1],
            "font": {"size": 13, "color": "#b3261e"}, "bgcolor": "rgba(255,255,255,0.9)",
            "bordercolor": "#d7191c", "borderwidth": 1, "borderpad": 3}


def build_figure(scene: PlanScene):
    """The plotly Figure of a :class:`PlanScene`."""
    import plotly.graph_objects as go  # noqa: PLC0415 - only when a report is written

    fig = go.Figure()
    if scene.vessel_vertices is not None:
        v, f = decimated(scene.vessel_vertices, scene.vessel_faces)
        fig.add_trace(go.Mesh3d(x=v[:, 0], y=v[:, 1], z=v[:, 2], i=f[:, 0], j=f[:, 1], k=f[:, 2],
                                color="#c98b8b", opacity=0.22, name="vessel wall",
                                showlegend=True, hoverinfo="skip", flatshading=False,
                                lighting={"ambient": 0.6, "diffuse": 0.6, "specular": 0.1}))
    if scene.network_lines:
        x, y, z = _lines(scene.network_lines)
        fig.add_trace(go.Scatter3d(x=x, y=y, z=z, mode="lines", name="centerlines",
                                   line={"color": "#9aa3b2", "width": 2}, hoverinfo="skip"))
    if scene.path_points is not None:
        p = scene.path_points
        fig.add_trace(go.Scatter3d(x=p[:, 0], y=p[:, 1], z=p[:, 2], mode="lines",
                                   name=f"path {scene.path_name}",
                                   line={"color": "#1f6fd1", "width": 5}, hoverinfo="name"))
    w = scene.window_points
    fig.add_trace(go.Scatter3d(x=w[:, 0], y=w[:, 1], z=w[:, 2], mode="lines",
                               name="target window", opacity=0.55,
                               line={"color": "#f28e2b", "width": 12}, hoverinfo="name"))
    tv, tf = tube_surface(scene.wire_points, 0.5 * scene.wire_diameter_mm)
    n_around = (len(tv) - 2) // len(scene.wire_points)
    wire = {"x": tv[:, 0], "y": tv[:, 1], "z": tv[:, 2], "i": tf[:, 0], "j": tf[:, 1],
            "k": tf[:, 2], "name": f"planned wire (Ø {scene.wire_diameter_mm:g} mm)",
            "showlegend": True, "flatshading": False}
    if scene.wire_clearance_mm is not None:
        c = np.concatenate([np.repeat(scene.wire_clearance_mm, n_around),
                            scene.wire_clearance_mm[[0, -1]]])
        wire.update(intensity=c, cmin=0.0, cmax=CLEARANCE_GREEN_MM,
                    colorscale=[[0.0, "#d7191c"], [0.5, "#fdae61"], [1.0, "#1a9641"]],
                    colorbar={"title": {"text": "clearance to<br>the wall [mm]"}, "len": 0.55,
                              "x": 0.02, "xanchor": "left", "thickness": 14},
                    hovertemplate="clearance %{intensity:.3f} mm<extra>planned wire</extra>")
    else:
        wire.update(color="#d62728", hoverinfo="name")
    fig.add_trace(go.Mesh3d(**wire))
    p = scene.planned_points
    fig.add_trace(go.Scatter3d(x=p[:, 0], y=p[:, 1], z=p[:, 2], mode="markers",
                               name="segment joints", marker={"size": 2.5, "color": "#222"},
                               hovertemplate="joint %{pointNumber}<extra></extra>"))
    fig.add_trace(go.Scatter3d(x=[p[0, 0]], y=[p[0, 1]], z=[p[0, 2]], mode="markers+text",
                               name="tip base (shaft side)", text=["base"],
                               textposition="bottom center",
                               marker={"size": 5, "color": "#222", "symbol": "square"}))
    fig.add_trace(go.Scatter3d(x=[p[-1, 0]], y=[p[-1, 1]], z=[p[-1, 2]], mode="markers+text",
                               name="distal end", text=["distal end"],
                               textposition="top left",
                               marker={"size": 5, "color": "#6a3d9a", "symbol": "circle"}))
    q = scene.narrowest_point
    if q is not None:
        fig.add_trace(go.Scatter3d(
            x=[q[0]], y=[q[1]], z=[q[2]], mode="markers", name="narrowest point",
            hovertemplate=f"narrowest {scene.narrowest_clearance_mm:.3f} mm<extra></extra>",
            marker={"size": 7, "color": "#d7191c", "symbol": "diamond",
                    "line": {"color": "#000", "width": 1}}))
    cue, letters = orientation_cue(scene)
    if len(cue):
        fig.add_trace(go.Scatter3d(x=cue[:, 0], y=cue[:, 1], z=cue[:, 2], mode="lines",
                                   name="orientation (R/L, A/P, S/I)", hoverinfo="skip",
                                   line={"color": "#1d2330", "width": 4}))
    label = narrowest_annotation(scene)
    ax, ay, az = _axis_titles(scene.coordinate_system)
    axis_style = {"showbackground": False, "gridcolor": "#d5dae2", "zerolinecolor": "#c3c9d3"}
    scene_layout = {"xaxis_title": ax, "yaxis_title": ay, "zaxis_title": az,
                    "bgcolor": SCENE_BACKGROUND, **_camera(scene),
                    "annotations": letters + ([label] if label else [])}
    for a in "xyz":
        scene_layout[f"{a}axis"] = {**scene_layout[f"{a}axis"], **axis_style}
    fig.update_layout(
        scene=scene_layout,
        # bottom right: plotly's toolbar (the mode bar) is at the top right
        legend={"x": 0.99, "xanchor": "right", "y": 0.01, "yanchor": "bottom",
                "bgcolor": "rgba(255,255,255,0.8)"},
        margin={"l": 0, "r": 0, "t": 0, "b": 0}, paper_bgcolor=SCENE_BACKGROUND)
    return fig


def write_report_html(path: str | Path, scene: PlanScene, *, title: str, subtitle: str,
                      summary: list[tuple[str, str]], note: str = "") -> Path:
    """Write the self-contained 3D report; returns the path.

    ``summary`` rows (label, value) are shown beside the scene; a value starting with
    ``"!"`` is shown as a warning.
    """
    fig = build_figure(scene)
    div = fig.to_html(full_html=False, include_plotlyjs=True, default_height="100vh",
                      default_width="100%",
                      config={"displaylogo": False, "responsive": True,
                              "toImageButtonOptions": {"filename": "tipplan_report"}})
    rows = []
    for k, v in summary:
        warn = v.startswith("!")
        cls = "v warn" if warn else "v"
        rows.append(f'<tr><td class="k">{html.escape(k)}</td>'
                    f'<td class="{cls}">{html.escape(v[1:] if warn else v)}</td></tr>')
    page = _PAGE.format(title=html.escape(title), subtitle=html.escape(subtitle),
                        rows="".join(rows), note=html.escape(note), figure=div)
    return write_atomic(path, page.encode("utf-8"))

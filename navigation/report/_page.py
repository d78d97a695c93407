"""``navigation.html``: the wire moving through the vessel, one self-contained page.

plotly.js is embedded (no network). The vessel wall near the route is drawn
semi-transparent; a tip and a roll are picked from two lists, a slider (and a play button)
moves along the insertion, the wire is drawn at every saved step with its contact points
coloured by force (up to the wire's tip force limit).
"""

from __future__ import annotations

import html
import json

import numpy as np

from .._study import NavigationStudy

_MAX_FACES = 30_000

_PAGE = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{title}</title>
<style>
body {{ margin: 0; font-family: system-ui, -apple-system, "Segoe UI", sans-serif;
       color: #1d2330; background: #f6f7f9; }}
main {{ display: grid; grid-template-columns: minmax(0, 1fr) 360px; height: 100vh; }}
#scene {{ min-width: 0; overflow: hidden; background: #fff; }}
aside {{ padding: 14px 16px; overflow-y: auto; border-left: 1px solid #dde1e7; font-size: 13px; }}
h1 {{ font-size: 16px; margin: 0 0 4px 0; }}
p.sub {{ color: #566074; margin: 0 0 10px 0; }}
label {{ display: block; margin: 8px 0 2px 0; color: #566074; }}
select, input[type=range] {{ width: 100%; }}
button {{ margin-top: 8px; padding: 4px 12px; }}
#status {{ margin-top: 10px; font-variant-numeric: tabular-nums; line-height: 1.5; }}
table {{ border-collapse: collapse; width: 100%; margin-top: 12px; font-size: 12px; }}
td, th {{ padding: 3px 2px; border-bottom: 1px solid #e6e9ee; text-align: left; }}
.ok {{ color: #2e7d32; font-weight: 600; }} .bad {{ color: #b3261e; }}
p.note {{ font-size: 11.5px; color: #566074; margin-top: 12px; line-height: 1.45; }}
</style></head>
<body><main>
<div id="scene">{figure}</div>
<aside>
<h1>{title}</h1>
<p class="sub">{subtitle}</p>
<label for="tip">tip</label><select id="tip"></select>
<label for="roll">proximal roll</label><select id="roll"></select>
<label for="step">insertion</label><input id="step" type="range" min="0" max="0" value="0">
<button id="play" type="button">&#9654; play</button>
<div id="status"></div>
<table><tr><th>tip</th><th>window</th><th>per roll</th></tr>{rows}</table>
<p class="note">{note}</p>
</aside>
</main>
<script>
const RUNS = {runs};
const TIPS = {tips};
const FMAX = {fmax};
(function () {{
  const gd = document.querySelector('#scene .plotly-graph-div');
  const tipSel = document.getElementById('tip'), rollSel = document.getElementById('roll');
  const step = document.getElementById('step'), status = document.getElementById('status');
  const play = document.getElementById('play');
  TIPS.forEach((t, i) => tipSel.add(new Option(t, i)));
  let run = null, timer = null;
  function rolls() {{
    rollSel.innerHTML = '';
    RUNS.filter(r => r.tip === +tipSel.value).forEach(r =>
      rollSel.add(new Option(r.roll + '\\u00b0  ' + r.outcome.replace('_', ' '), r.id)));
  }}
  function pick() {{
    run = RUNS[+rollSel.value];
    step.max = run.frames.length - 1; step.value = step.max; draw();
  }}
  function split(a) {{
    const x = [], y = [], z = [];
    for (let i = 0; i < a.length; i += 3) {{ x.push(a[i]); y.push(a[i + 1]); z.push(a[i + 2]); }}
    return [x, y, z];
  }}
  function draw() {{
    const f = run.frames[+step.value];
    const w = split(f.w), c = split(f.c);
    Plotly.restyle(gd, {{x: [w[0], c[0]], y: [w[1], c[1]], z: [w[2], c[2]],
                         'marker.color': [null, f.f]}}, [{wire}, {contacts}]);
    const cls = run.outcome === 'success' ? 'ok' : 'bad';
    status.innerHTML = 'inserted ' + f.s.toFixed(1) + ' mm, roll ' + f.r.toFixed(0) +
      '\\u00b0<br>largest contact ' + (f.f.length ? Math.max(...f.f).toFixed(3) : '0') +
      ' N<br>outcome: <span class="' + cls + '">' + run.outcome.replace('_', ' ') +
      '</span> (' + run.detail + ')';
  }}
  tipSel.onchange = () => {{ rolls(); pick(); }};
  rollSel.onchange = pick;
  step.oninput = draw;
  play.onclick = () => {{
    if (timer) {{ clearInterval(timer); timer = null; play.innerHTML = '&#9654; play'; return; }}
    if (+step.value >= +step.max) step.value = 0;
    play.innerHTML = '&#10074;&#10074; pause';
    timer = setInterval(() => {{
      if (+step.value >= +step.max) {{ clearInterval(timer); timer = null;
        play.innerHTML = '&#9654; play'; return; }}
      step.value = +step.value + 1; draw();
    }}, 80);
  }};
  rolls(); pick();
}})();
</script>
</body></html>
"""


def _flat(a: np.ndarray) -> list[float]:
    return np.round(np.asarray(a, float).reshape(-1), 2).tolist()


def _vessel_near_route(study: NavigationStudy) -> tuple[np.ndarray, np.ndarray] | None:
    sc = study.scene
    if sc.vertices is None or sc.faces is None:
        return None
    from anatomy.report._geometry import decimated  # noqa: PLC0415

    V, F = np.asarray(sc.vertices, float), np.asarray(sc.faces, np.int64)
    cent = V[F].mean(axis=1)
    sample = sc.field.sample(cent, hessian=False)
    keep = sample.in_grid & (np.abs(sample.phi) < 0.75)
    if not keep.any():
        return None
    used, inv = np.unique(F[keep], return_inverse=True)
    return decimated(V[used], inv.reshape(-1, 3), _MAX_FACES)


def navigation_page(study: NavigationStudy, title: str = "Navigation",
                    subtitle: str = "", note: str = "") -> str:
    """The page's HTML text."""
    import plotly.graph_objects as go  # noqa: PLC0415

    sc = study.scene
    traces = []
    vessel = _vessel_near_route(study)
    if vessel is not None:
        V, F = vessel
        traces.append(go.Mesh3d(x=V[:, 0], y=V[:, 1], z=V[:, 2], i=F[:, 0], j=F[:, 1],
                                k=F[:, 2], color="#c9504f", opacity=0.18, hoverinfo="skip",
                                name="vessel wall", showlegend=True, flatshading=True))
    p = sc.route.path.points
    traces.append(go.Scatter3d(x=p[:, 0], y=p[:, 1], z=p[:, 2], mode="lines",
                               line={"color": "#3060c0", "width": 3, "dash": "dot"},
                               name=f"path to the {sc.route.target_name}"))
    wire_i = len(traces)
    traces.append(go.Scatter3d(x=[], y=[], z=[], mode="lines",
                               line={"color": "#202020", "width": 7}, name="wire"))
    fmax = float(study.mechanics.tip_force_limit_n)
    traces.append(go.Scatter3d(x=[], y=[], z=[], mode="markers", name="contact (N)",
                               marker={"size": 4, "color": [], "colorscale": "YlOrRd",
                                       "cmin": 0.0, "cmax": fmax,
                                       "colorbar": {"title": "N", "len": 0.5, "x": 0.02}}))
    c = sc.clamp_point
    traces.append(go.Scatter3d(x=[c[0]], y=[c[1]], z=[c[2]], mode="markers+text",
                               marker={"size": 5, "color": "#3060c0"}, text=["insertion"],
                               textposition="top center", name="catheter exit"))
    fig = go.Figure(traces)
    fig.update_layout(scene={"aspectmode": "data", "xaxis_title": "x (mm)",
                             "yaxis_title": "y (mm)", "zaxis_title": "z (mm)"},
                      legend={"x": 0.01, "y": 0.01, "yanchor": "bottom",
                              "bgcolor": "rgba(255,255,255,0.7)"},
                      margin={"l": 0, "r": 0, "t": 0, "b": 0})
    div = fig.to_html(full_html=False, include_plotlyjs=True, default_height="100vh",
                      default_width="100%", config={"displaylogo": False,
                                                    "responsive": True})
    runs, rows = [], []
    for ti, (tip, sw) in enumerate(zip(study.tips, study.sweeps, strict=True)):
        for run, roll in zip(sw.runs, sw.window.rolls_rad, strict=True):
            runs.append({"id": len(runs), "tip": ti, "roll": round(float(np.rad2deg(roll))),
                         "outcome": run.outcome, "detail": run.detail,
                         "frames": [{"s": round(f.s, 2),
                                     "r": round(float(np.rad2deg(f.roll_rad)) % 360, 1),
                                     "w": _flat(f.wire), "c": _flat(f.contact_points),
                                     "f": np.round(f.contact_forces, 4).tolist()}
                                    for f in run.frames]})
        marks = "".join("+" if r.success else "·" for r in sw.runs)
        rows.append(f"<tr><td>{html.escape(tip.name)}</td>"
                    f"<td>{100 * sw.window.fraction:.0f}%</td><td><code>{marks}</code></td></tr>")
    return _PAGE.format(title=html.escape(title), subtitle=html.escape(subtitle),
                        figure=div, rows="".join(rows), note=html.escape(note),
                        runs=json.dumps(runs, separators=(",", ":")),
                        tips=json.dumps([t.name for t in study.tips]), fmax=fmax,
                        wire=wire_i, contacts=wire_i + 1)

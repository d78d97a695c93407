"""report.html as a clinician reads it (issue 21, section 2): every feed in the sidebar,
the side and the turn of the shaft in words, the 3D orientation cue, the narrowest label
over the scene, the legend away from plotly's toolbar, one background."""

from __future__ import annotations

import html
import math
import re

import numpy as np
import pytest

pytest.importorskip("plotly")

from anatomy.report import build_figure, scene_from_target  # noqa: E402
from anatomy.report._scene import PlanScene  # noqa: E402


def _sidebar(out) -> dict[str, str]:
    page = (out / "report.html").read_text(encoding="utf-8")
    rows = re.findall(r'<tr><td class="k">(.*?)</td><td class="v[^"]*">(.*?)</td></tr>', page)
    return {html.unescape(k): html.unescape(v) for k, v in rows}


def test_sidebar_lists_every_feed_and_their_sum_is_the_tip(phantom_outputs):
    result, out = phantom_outputs
    text = _sidebar(out)["segments (feeds)"]
    feeds = [float(x) for x in re.findall(r"\d+\.\d+", text.split("mm")[0])]
    np.testing.assert_allclose(feeds, result.plan.feeds_mm, atol=5e-4)  # 3 decimals shown
    total = float(re.search(r"sum (\d+\.\d+) mm", text).group(1))
    assert total == pytest.approx(sum(result.plan.feeds_mm), abs=5e-4)
    # the feeds cover the target: their sum is the target's length on the stage grid
    length = result.plan.target["length_mm"]
    assert abs(total - length) <= result.plan.limits.feed_step_mm / 2 + 5e-4


def test_sidebar_names_the_side_and_the_way_to_turn(phantom_outputs):
    result, out = phantom_outputs
    rows = _sidebar(out)
    assert rows["path"].startswith("ica_pcom: left ICA to left PComm")
    assert "without -r is the left side" in rows["path"]
    g = result.plan.global_roll_deg
    turn = rows["after loading"]
    assert f"{abs(g):.1f} deg" in turn and "seen from the operator's end" in turn
    assert ("counterclockwise" in turn) == (g < 0)
    page = (out / "report.html").read_text(encoding="utf-8")
    assert "ica_pcom (left ICA to left PComm)" in page  # the title


def _scene(result) -> PlanScene:
    return scene_from_target(result.target, result.planned_patient,
                             result.plan.wire.diameter_mm)


def test_3d_orientation_cue_points_the_right_way(phantom_outputs):
    result, _ = phantom_outputs
    scene = _scene(result)
    for system in ("RAS", "LPS"):
        # the same anatomy in the other axes: x and y negated
        s = scene if system == scene.coordinate_system else PlanScene(
            system, scene.vessel_vertices * (-1, -1, 1), scene.vessel_faces,
            [q * (-1, -1, 1) for q in scene.network_lines], scene.path_points * (-1, -1, 1),
            scene.path_name, scene.window_points * (-1, -1, 1),
            scene.planned_points * (-1, -1, 1), scene.wire_points * (-1, -1, 1),
            scene.wire_clearance_mm, scene.wire_diameter_mm)
        fig = build_figure(s)
        notes = {a.text: a for a in fig.layout.scene.annotations}
        for a, b, k in (("R", "L", "x"), ("A", "P", "y"), ("S", "I", "z")):
            pa, pb = notes[f"<b>{a}</b>"], notes[f"<b>{b}</b>"]
            sign = 1.0 if k == "z" else (1.0 if system == "RAS" else -1.0)
            # R lies at larger x in RAS and at smaller x in LPS; S always up
            assert sign * (getattr(pa, k) - getattr(pb, k)) > 0


def test_3d_narrowest_label_legend_and_background(phantom_outputs):
    result, _ = phantom_outputs
    scene = _scene(result)
    fig = build_figure(scene)
    # the label is an annotation drawn over the WebGL scene, off the point, with an arrow
    label = [a for a in fig.layout.scene.annotations if a.text.startswith("narrowest")]
    assert len(label) == 1 and label[0].showarrow
    assert math.hypot(label[0].ax, label[0].ay) >= 40
    q = scene.narrowest_point
    assert (label[0].x, label[0].y, label[0].z) == pytest.approx(tuple(q))
    assert not any(getattr(t, "text", None) and "narrowest" in str(t.text) for t in fig.data)
    # plotly's toolbar sits at the top right: the legend at the bottom
    assert fig.layout.legend.yanchor == "bottom" and fig.layout.legend.y <= 0.05
    # one background: no band where the camera sees past the axis walls
    assert fig.layout.scene.bgcolor == fig.layout.paper_bgcolor
    for axis in (fig.layout.scene.xaxis, fig.layout.scene.yaxis, fig.layout.scene.zaxis):
        assert axis.showbackground is False

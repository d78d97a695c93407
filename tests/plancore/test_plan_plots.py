"""The plan's PNG figures as figure objects (issue 21, section 2): orientation letters,
radiological views whatever the mesh's axes, the legend off the data, one wall tone, and
joint labels that do not collide with free feeds. Text and geometry of the axes are
tested, not pixels."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from plancore.plan_plots import (  # noqa: E402
    error_along_wire_figure,
    label_rows,
    target_vs_plan_figure,
    vessel_placement_figure,
)


def _scene_ras():
    """A small made-up anatomy in RAS: a path rising along +z, the tip leaning to the
    patient's right (+x) and anterior (+y); a box-shaped 'wall' around it."""
    s = np.linspace(0, 1, 30)[:, None]
    path = np.hstack([0 * s, 0 * s, 30 * s - 10])
    tip = np.array([[0, 0, 0], [1, 0.5, 4], [3, 1, 8], [5, 2, 10.0]])
    window = tip.copy()
    corners = np.array([[-3, -3, -12], [8, -3, -12], [8, 5, 22], [-3, 5, 22.0]])
    wall = np.array([[corners[0], corners[1], corners[2]], [corners[0], corners[2], corners[3]]])
    return path, window, tip, wall


def _to_lps(a):
    return np.asarray(a, dtype=float) * np.array([-1.0, -1.0, 1.0])


def _letters(ax):
    return {t.get_gid().removeprefix("orientation-"): t.get_text() for t in ax.texts
            if (t.get_gid() or "").startswith("orientation-")}


def _screen_x(ax, point_2d):
    return ax.transData.transform(np.asarray(point_2d, dtype=float))[0]


def _screen_y(ax, point_2d):
    return ax.transData.transform(np.asarray(point_2d, dtype=float))[1]


@pytest.mark.parametrize("system", ["RAS", "LPS"])
def test_vessel_views_are_radiological_and_lettered(system):
    path, window, tip, wall = _scene_ras()
    conv = (lambda a: a) if system == "RAS" else _to_lps
    fig = vessel_placement_figure(conv(path), conv(window), conv(tip),
                                  wall_triangles=conv(wall), coordinate_system=system)
    fig.canvas.draw()
    axial, coronal, sagittal = fig.axes[:3]
    assert _letters(axial) == {"left": "R", "right": "L", "bottom": "P", "top": "A"}
    assert _letters(coronal) == {"left": "R", "right": "L", "bottom": "I", "top": "S"}
    assert _letters(sagittal) == {"left": "A", "right": "P", "bottom": "I", "top": "S"}
    base, distal = conv(tip)[0], conv(tip)[-1]  # the distal end lies right, anterior, up
    for ax, (i, j) in ((axial, (0, 1)), (coronal, (0, 2))):
        # the patient's right is on the viewer's left, in RAS and in LPS alike
        assert _screen_x(ax, distal[[i, j]]) < _screen_x(ax, base[[i, j]])
    assert _screen_y(axial, distal[[0, 1]]) > _screen_y(axial, base[[0, 1]])  # anterior up
    assert _screen_x(sagittal, distal[[1, 2]]) < _screen_x(sagittal, base[[1, 2]])  # A left
    assert _screen_y(coronal, distal[[0, 2]]) > _screen_y(coronal, base[[0, 2]])  # S up
    titles = [ax.get_title() for ax in fig.axes[:3]]
    assert titles == ["axial, seen from the feet", "coronal, seen from the front",
                      "sagittal, seen from the patient's left"]


def test_vessel_legend_is_off_the_data_and_the_wall_is_one_tone():
    path, window, tip, wall = _scene_ras()
    fig = vessel_placement_figure(path, window, tip, wall_triangles=wall,
                                  narrowest_point=tip[2])
    assert all(ax.get_legend() is None for ax in fig.axes)
    assert len(fig.legends) == 1
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    legend_box = fig.legends[0].get_window_extent(renderer)
    for ax in fig.axes[:3]:
        assert not legend_box.overlaps(ax.get_window_extent(renderer))
    # overlapping translucent triangles stack into darker rings (a tube seen end-on draws
    # a circle); one opaque tone without antialiasing cannot
    walls = [c for ax in fig.axes[:3] for c in ax.collections
             if type(c).__name__ == "PolyCollection"]
    assert len(walls) == 3
    for c in walls:
        face = c.get_facecolor()
        assert len(np.unique(face, axis=0)) == 1 and face[0][3] == 1.0
        assert not np.any(c.get_antialiased())


def test_target_view_letters_follow_the_tip_frame():
    # tip frame in RAS: x anterior, y superior, z (shaft) right
    rot = np.column_stack([[0, 1.0, 0], [0, 0, 1.0], [1.0, 0, 0]])
    pts = np.array([[0, 0, 0], [0, 0, 2.0], [0, 0.5, 4], [0.5, 1, 5.5]])
    fig = target_vs_plan_figure(pts, pts + 0.01, np.full(3, 0.01), frame_to_patient=rot,
                                coordinate_system="RAS")
    xy, xz, yz = fig.axes[:3]
    # x-y view: +x (anterior) to the right, +y (superior) up
    assert _letters(xy) == {"left": "P", "right": "A", "bottom": "I", "top": "S"}
    assert _letters(xz) == {"left": "P", "right": "A", "bottom": "L", "top": "R"}
    assert _letters(yz) == {"left": "I", "right": "S", "bottom": "L", "top": "R"}
    # a point target (no patient axes): no letters
    plain = target_vs_plan_figure(pts, pts + 0.01, np.full(3, 0.01))
    assert all(not _letters(ax) for ax in plain.axes[:3])


def _overlaps(boxes):
    return [(a, b) for k, a in enumerate(boxes) for b in boxes[k + 1:] if a.overlaps(b)]


@pytest.mark.parametrize("feeds", [
    [0.5, 0.5, 0.5, 4.0, 5.0, 5.0, 4.0, 0.5],  # --segments 8 with free feeds at the bounds
    [2.5] * 8,
    [0.5] * 10 + [5.0, 5.0],
])
def test_joint_labels_and_bars_do_not_collide(feeds):
    f = np.asarray(feeds, dtype=float)
    s = np.cumsum(f[::-1])  # joints from the base
    err = np.linspace(0.02, 0.05, f.size)
    fig = error_along_wire_figure(err, s, float(f.sum()))
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    ax = fig.axes[0]
    labels = [t for t in ax.texts if t.get_gid() == "joint-label"]
    assert sorted(int(t.get_text()) for t in labels) == list(range(1, f.size + 1))
    assert not _overlaps([t.get_window_extent(renderer) for t in labels])
    bars = [p.get_window_extent(renderer) for p in ax.patches]
    assert len(bars) == f.size and not _overlaps(bars)


def test_label_rows_keep_room():
    x = np.array([0.0, 0.2, 0.4, 3.0, 3.1])
    rows = label_rows(x, span=10.0, room=0.035)
    for r in set(rows.tolist()):
        xs = np.sort(x[rows == r])
        assert np.all(np.diff(xs) >= 0.35 - 1e-12)
    assert rows[3] == 0  # far from the others: the first row

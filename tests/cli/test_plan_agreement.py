"""A plan whose copies of a field disagree is refused by send, send --dry-run and export,
with exit 2 and one line naming the field (issue 22).

The plan is a real one (``plan-tip --path ica_mca`` on the phantom: free feeds, lumen,
fit check), edited the way a person would edit it and re-sealed with the README's
checksum recipe.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import re

import pytest

from tipplan_cli.main import main


def reseal(doc: dict) -> dict:
    """The README's checksum recipe."""
    body = {k: v for k, v in doc.items() if k != "sha256"}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), ensure_ascii=False)
    return {**body, "sha256": hashlib.sha256(text.encode()).hexdigest()}


@pytest.fixture(scope="module")
def mca_plan(tmp_path_factory) -> dict:
    out = tmp_path_factory.mktemp("mca")
    # --nominal: the best-fit plan, whose document holds every stage of its feeds (a robust
    # runner-up carries only its own feeds)
    assert main(["--path", "ica_mca", "--out", str(out), "--no-report", "--nominal"]) in (0, 3)
    doc = json.loads((out / "plan.json").read_text(encoding="utf-8"))
    # what the edits below rely on: the fields a planner writes twice are there
    assert "after_counts" in doc["feeds"] and "fit_check" in doc["anatomy"]
    assert doc["lumen"]["feasible"] and not doc["anatomy"]["fit_check"]["penetrates_wall"]
    return doc


def _refusals(tmp_path, capsys, doc: dict) -> list[str]:
    """send --dry-run, export csv and export json on ``doc``: the error line of each."""
    path = tmp_path / "edited.json"
    path.write_text(json.dumps(doc), encoding="utf-8")
    lines = []
    for args in (["send", str(path), "--dry-run"], ["export", str(path), "--format", "csv"],
                 ["export", str(path), "--format", "json", "--out", str(tmp_path / "x.json")]):
        assert main(args) == 2, args
        captured = capsys.readouterr()
        assert "Traceback" not in captured.err
        err = [ln for ln in captured.err.strip().splitlines() if ln]
        assert len(err) == 1, err
        lines.append(err[0])
    assert not (tmp_path / "x.json").exists()
    return lines


def _set(doc: dict, dotted: str, value) -> None:
    keys = [int(k) if k.isdigit() else k for k in dotted.split(".")]
    node = doc
    for k in keys[:-1]:
        node = node[k]
    node[keys[-1]] = value


EDITS = [
    # (field edited, new value or a function of the old one, field the refusal names)
    ("commands.rolls_deg.3", 7e18, r"commands\.rolls_deg\[3\] = 7e\+18 deg \(segment 4\)"),
    ("commands.rolls_deg.3", 14400.0, r"commands\.rolls_deg\[3\] = 14400\.0 deg"),
    ("commands.rolls_deg.3", lambda v: v + 0.01, r"commands\.rolls_deg\[3\]"),
    ("commands.rolls_deg", lambda v: v[:-1], r"commands\.rolls_deg must be 10 finite numbers"),
    ("commands.rolls_deg.0", "0", r"commands\.rolls_deg must be 10 finite numbers"),
    ("calibration.theta_per_pinch_deg", 8.0, r"calibration\.theta_per_pinch_deg = 8\.0"),
    ("global_roll_deg", lambda v: v + 90.0, r"global_roll_deg = "),
    ("alignment.global_roll_rad", lambda v: v + 0.1, r"alignment\.global_roll_"),
    ("alignment.global_roll_deg", 45.0, r"alignment\.global_roll_deg = 45\.0"),
    ("target.n_segments", 11, r"target\.n_segments = 11 but commands has 10 segment"),
    ("predicted_points_mm", lambda v: v[:-1], r"predicted_points_mm has 10 entries"),
    ("errors.per_point_mm", lambda v: v + [0.0], r"errors\.per_point_mm has 11 entries"),
    ("feeds.after_counts.grid_mm.0", lambda v: v + 0.003125,
     r"commands\.feeds_mm\[0\] = .* disagrees with feeds\.after_counts\.grid_mm\[0\]"),
    ("feeds.after_counts.continuous_mm.2", 4.0, r"feeds\.after_counts\.grid_mm\[2\] = .* is "
                                                r"not its continuous feed 4\.0"),
    ("feeds.grid_mm.1", lambda v: v + 0.001, r"feeds\.grid_mm\[1\] = .* not on the 0\.003125 mm"),
    ("feeds.after_counts.total_mm", 25.0, r"feeds\.after_counts\.total_mm = 25\.0"),
    ("commands.counts.9", 3, r"predicted_points_mm\[\d+\] is .* from the forward model"),
    ("predicted_points_mm.10.2", lambda v: v + 1.0, r"predicted_points_mm\[10\] is 1 mm"),
    ("errors.rms_mm", 0.001, r"errors\.rms_mm = 0\.001 but errors\.per_point_mm give"),
    ("errors.per_point_mm.0", 0.0, r"errors\.per_point_mm\[0\] = 0\.0 mm is not the distance"),
    ("anatomy.fit_check.min_clearance_mm", -0.6,
     r"anatomy\.fit_check\.min_clearance_mm = -0\.6 but anatomy\.fit_check\.clearance_mesh_mm"),
    ("lumen.min_clearance_mm", -1.0, r"lumen\.min_clearance_mm = -1\.0 but"),
    ("lumen.feasible", False, r"lumen\.feasible = false disagrees"),
]


@pytest.mark.parametrize(("field", "value", "names"), EDITS,
                         ids=[f"{f}={v if not callable(v) else 'edit'}" for f, v, _ in EDITS])
def test_an_edited_copy_is_refused_naming_the_field(mca_plan, tmp_path, capsys, field, value,
                                                    names):
    doc = copy.deepcopy(mca_plan)
    old = doc
    for k in field.split("."):
        old = old[int(k) if k.isdigit() else k]
    _set(doc, field, value(old) if callable(value) else value)
    for line in _refusals(tmp_path, capsys, reseal(doc)):
        assert re.search(names, line), line
        assert "stores this twice" in line


def test_the_verdicts_must_follow_their_clearances(mca_plan, tmp_path, capsys):
    # clearances edited to cross the wall, the verdicts left saying "inside": refused
    doc = copy.deepcopy(mca_plan)
    fit = doc["anatomy"]["fit_check"]
    fit["clearance_mesh_mm"] = [round(c - 2.0, 4) for c in fit["clearance_mesh_mm"]]
    fit["min_clearance_mm"] = min(fit["clearance_mesh_mm"])
    assert fit["min_clearance_mm"] < 0 and fit["penetrates_wall"] is False
    for line in _refusals(tmp_path, capsys, reseal(doc)):
        assert "anatomy.fit_check.penetrates_wall = false disagrees" in line
    doc = copy.deepcopy(mca_plan)
    lumen = doc["lumen"]
    along = lumen["clearance_along_wire"]
    along["clearance_mm"] = [round(c - 2.0, 5) for c in along["clearance_mm"]]
    lumen["min_clearance_mm"] = min(along["clearance_mm"])
    lumen["violation_mm"] = lumen["required_clearance_mm"] - lumen["min_clearance_mm"]
    assert lumen["feasible"] is True
    for line in _refusals(tmp_path, capsys, reseal(doc)):
        assert "lumen.feasible = true disagrees with its clearance" in line


def test_the_plan_as_written_and_resealed_is_accepted(mca_plan, tmp_path, capsys):
    # the control: the same plan, resealed, with degrees written to fewer digits (within
    # 1e-6 deg of the radians) passes; so does its JSON export, which adds 'compiled'
    doc = copy.deepcopy(mca_plan)
    doc["commands"]["rolls_deg"] = [round(math.degrees(r), 7) for r in
                                    doc["commands"]["rolls_rad"]]
    path = tmp_path / "plan.json"
    path.write_text(json.dumps(reseal(doc)), encoding="utf-8")
    assert main(["send", str(path), "--dry-run"]) == 0
    exported = tmp_path / "exported.json"
    assert main(["export", str(path), "--format", "json", "--out", str(exported)]) == 0
    capsys.readouterr()
    assert main(["send", str(exported), "--dry-run"]) == 0
    compiled = json.loads(exported.read_text(encoding="utf-8"))
    assert compiled["compiled"]["n_pinches"] == sum(doc["commands"]["counts"])
    compiled["compiled"]["n_pinches"] += 1
    for line in _refusals(tmp_path, capsys, reseal(compiled)):
        assert re.search(r"compiled\.n_pinches = \d+ but commands\.counts add up to", line)

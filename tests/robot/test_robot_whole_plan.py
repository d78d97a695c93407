"""send and export check a plan as a whole: plans edited and re-sealed with the README's
own checksum recipe, numbers given as text, deep nesting and a penetrating fit check
are refused with one line naming the field, before anything is sent."""

from __future__ import annotations

import copy
import hashlib
import json
import math

import pytest

import plancore
from robot import PlanRefusedError, check_plan, compile_plan, parse_profile
from robot._profile import default_profile_text
from tipplan_cli.main import main


def reseal(doc: dict) -> dict:
    """The README's checksum recipe, as a user editing a plan would apply it."""
    body = {k: v for k, v in doc.items() if k != "sha256"}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), ensure_ascii=False)
    return {**body, "sha256": hashlib.sha256(text.encode()).hexdigest()}


@pytest.fixture
def good(build):
    return build.doc(plancore.paper_shape("C"))  # 10 segments of 2 mm on a 20 mm tip


def _send_dry_run(tmp_path, doc, capsys, *extra):
    p = tmp_path / "plan.json"
    p.write_text(json.dumps(doc))
    rc = main(["send", str(p), "--dry-run", *extra])
    out = capsys.readouterr()
    return rc, out.out, out.err


def _edited(doc, edit):
    d = copy.deepcopy(doc)
    edit(d["commands"])
    d["commands"]["rolls_deg"] = [math.degrees(r) if isinstance(r, float) else r
                                  for r in d["commands"]["rolls_rad"]]
    return reseal(d)


def _segments(n):
    def edit(c):
        c["rolls_rad"] = [0.0] * n
        c["counts"] = [1] * n
        c["feeds_mm"] = [2.0] * n
    return edit


@pytest.mark.parametrize(("edit", "field"), [
    (_segments(1000), "commands has 1000 segment"),
    (_segments(1), "commands has 1 segment"),
    (_segments(3), "commands has 3 segment"),
    (lambda c: c.update(feeds_mm=[5.0] * 10), "feeds_mm add up to 50.0000 mm"),
    (lambda c: c["rolls_rad"].__setitem__(2, 1e20), r"rolls_rad\[2\] = 1e\+20"),
])
def test_resealed_plans_that_do_not_fit_the_wire_are_refused(good, tmp_path, capsys, edit,
                                                              field):
    rc, out, err = _send_dry_run(tmp_path, _edited(good, edit), capsys)
    assert rc == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err
    assert __import__("re").search(field, lines[0]), lines[0]


def test_a_resealed_plan_that_fits_still_runs(good, tmp_path, capsys):
    rc, out, _ = _send_dry_run(tmp_path, reseal(good), capsys)
    assert rc == 0 and "steps" in out


@pytest.mark.parametrize(("path", "value"), [
    (("commands", "counts", 0), "3"),
    (("commands", "feeds_mm", 1), "2.0"),
    (("commands", "rolls_rad", 0), "0.0"),
    (("calibration", "theta_per_pinch_rad"), "0.12"),
    (("limits", "max_pinches"), "4"),
    (("wire", "n_segments"), "10"),
    (("commands", "counts", 0), True),
])
def test_numbers_given_as_text_are_refused(good, tmp_path, capsys, path, value):
    d = copy.deepcopy(good)
    node = d
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    rc, _, err = _send_dry_run(tmp_path, reseal(d), capsys)
    assert rc == 2 and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert path[-2 if isinstance(path[-1], int) else -1] in err
    assert "not text" in err


def test_text_instead_of_an_array_is_refused(good):
    d = copy.deepcopy(good)
    d["commands"]["counts"] = "1111111111"  # tuple("1111") would be ten "1"s
    with pytest.raises(PlanRefusedError, match=r"commands.counts: expected a JSON array"):
        check_plan(reseal(d), __import__("robot").load_profile())


@pytest.mark.parametrize("command", ["send", "export"])
def test_deeply_nested_json_is_a_clean_error(tmp_path, capsys, command):
    p = tmp_path / "deep.json"
    p.write_text('{"format": "tipplan.plan", "x": ' + "[" * 3000 + "]" * 3000 + "}")
    args = ["send", str(p), "--dry-run"] if command == "send" else \
        ["export", str(p), "--format", "csv"]
    rc = main(args)
    err = capsys.readouterr().err
    assert rc == 2 and "nested too deeply" in err and "Traceback" not in err


def _penetrating(doc):
    d = copy.deepcopy(doc)
    d["anatomy"] = {"fit_check": {"penetrates_wall": True, "min_clearance_mm": -0.64,
                                  "worst_point": 7}}
    return reseal(d)


def test_a_penetrating_plan_is_refused_by_send_and_dry_run_unless_forced(good, tmp_path,
                                                                         capsys):
    doc = _penetrating(good)
    rc, out, err = _send_dry_run(tmp_path, doc, capsys)
    assert rc == 2 and out == ""
    assert "penetrates the vessel wall (clearance -0.640 mm at point 7" in err
    assert "--force" in err
    rc, out, err = _send_dry_run(tmp_path, doc, capsys, "--port", "socket://127.0.0.1:1",
                                 "--yes")
    assert rc == 2 and "penetrates" in err and "cannot open" not in err  # refused first
    rc, out, err = _send_dry_run(tmp_path, doc, capsys, "--force")
    assert rc == 0 and "steps" in out and "warning (--force)" in err and "penetrates" in err


def test_a_job_longer_or_larger_than_the_profile_allows_is_refused(build):
    text = default_profile_text().replace("[limits]\n", "[limits]\nmax_job_steps = 20\n")
    small = parse_profile(text)
    doc = build.doc(plancore.paper_shape("C"), small)
    with pytest.raises(Exception, match=r"\d+ steps, more than the 20 .*max_job_steps"):
        compile_plan(check_plan(doc, small), small)
    text = default_profile_text().replace("[limits]\n", "[limits]\nmax_job_minutes = 0.5\n")
    short = parse_profile(text)
    doc = build.doc(plancore.paper_shape("C"), short)
    with pytest.raises(Exception, match=r"take about \d+ min, more than the 0.5 min"):
        compile_plan(check_plan(doc, short), short)
    # the shipped profile's defaults run the paper's shapes
    helix = build.doc(plancore.paper_shape("Helix", pinches=4))
    assert compile_plan(check_plan(helix, build.profile), build.profile).steps

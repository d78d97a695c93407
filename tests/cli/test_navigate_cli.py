"""plan-tip navigate and plan-tip --navigate as a user runs them: the table, the files, and
one-line errors for options that cannot work."""

from __future__ import annotations

import json

import numpy as np
import pytest

import anatomy
from navigation import NavigationInputError, scene_from_target
from tipplan_cli import pipeline
from tipplan_cli.main import main

FAST = ["--field", "centerlines", "--from", "catheter", "--rolls", "2", "--jobs", "1"]


@pytest.fixture(scope="module")
def navigate_run(tmp_path_factory):
    import contextlib
    import io

    out = tmp_path_factory.mktemp("navigate")
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = main(["navigate", "--out", str(out), "--tips", "planned,straight", *FAST])
    return code, buf.getvalue(), out


def test_navigate_prints_the_table_and_writes_the_files(navigate_run):
    code, text, out = navigate_run
    assert code in (0, 3)  # 3: planned and written, but the tip is not inside the lumen
    assert "navigation  ica_pcom" in text and "planned" in text and "straight" in text
    for name in pipeline.NAVIGATION_FILES:
        assert (out / name).stat().st_size > 0, name
    doc = json.loads((out / "navigation.json").read_text(encoding="utf-8"))
    names = [t["name"] for t in doc["tips"]]
    assert names == ["planned", "straight"]
    for tip in doc["tips"]:
        w = tip["torque_window"]
        runs = tip["runs"]
        assert len(runs) == 2 and len(w["success"]) == 2
        # the window is the share of rolls whose run succeeded
        assert w["fraction"] == pytest.approx(np.mean([r["outcome"] == "success"
                                                      for r in runs]))
        for r in runs:
            assert r["max_penetration_mm"] <= 0.05
    # the page is self-contained: plotly inline, no network
    page = (out / "navigation.html").read_text(encoding="utf-8")
    assert "<script src=\"http" not in page and "const RUNS" in page
    # the plan files of the main job are there too
    assert (out / "plan.json").is_file()


def test_names_match_the_navigation_package():
    from navigation.report import NAVIGATION_FILES

    assert tuple(pipeline.NAVIGATION_FILES) == tuple(NAVIGATION_FILES)


@pytest.mark.parametrize("argv, words", [
    (["navigate", "--rolls", "0"], "--rolls"),
    (["navigate", "--jobs", "0"], "--jobs"),
    (["navigate", "--tips", "planned,banana"], "banana"),
    (["--navigate", "--target", "x.csv"], "vessel"),
])
def test_bad_navigation_options_are_one_line_errors(argv, words, tmp_path, capsys):
    code = main([*argv, "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2
    assert words in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


@pytest.fixture(scope="module")
def phantom_target():
    return anatomy.target_from_vessel(None, path="ica_pcom", progress=False)


@pytest.mark.parametrize("start", ["nowhere", "-3", "1000"])
def test_an_insertion_point_off_the_path_is_refused(phantom_target, start):
    with pytest.raises(NavigationInputError, match="--from"):
        scene_from_target(phantom_target, start=start, field_source="centerlines")

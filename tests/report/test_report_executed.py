"""The phantom plan's executed result: in plan.json, the summary and report.html."""

from __future__ import annotations

import html
import json

import numpy as np

from tipplan_cli import pipeline


def test_the_phantom_plan_carries_its_executed_result(phantom_outputs):
    result, out = phantom_outputs
    doc = json.loads((out / "plan.json").read_text(encoding="utf-8"))
    ex = doc["executed"]
    assert ex["samples"] == 200 and ex["choice"]["mode"] == "robust"
    p, p5 = ex["contact_probability"], ex["min_clearance_p5_mm"]
    lo, hi = ex["contact_probability_ci95"]
    assert 0.0 <= lo <= p <= hi <= 1.0
    # the 5th percentile of each wire's smallest clearance is below the 5th percentile
    # at every point along the wire (each wire's minimum is below its value there)
    profile = np.array(ex["clearance_p5_along_wire"]["clearance_mm"])
    assert p5 <= profile.min() + 1e-4
    assert len(profile) == len(ex["clearance_p5_along_wire"]["s_mm"])
    # more than 5 % of wires touching puts the 5th percentile below zero, and back
    if p >= 0.06:
        assert p5 < 0
    if p <= 0.04:
        assert p5 >= 0
    assert ex["min_clearance_median_mm"] >= p5
    if "nominal_plan" in ex:  # a robust plan that is not the best fit names the other
        assert ex["nominal_plan"]["commands"]["counts"] != doc["commands"]["counts"]
    text = pipeline.summary_text(result)
    assert "executed open loop" in text and "plan-tip send" in text and "--closed-loop" in text


def test_report_html_sidebar_shows_the_executed_result(phantom_outputs):
    _, out = phantom_outputs
    page = html.unescape((out / "report.html").read_text(encoding="utf-8"))
    for label in ("executed (open loop): RMS", "executed: touches the wall",
                  "executed: clearance p5", "--closed-loop"):
        assert label in page, label

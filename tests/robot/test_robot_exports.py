"""compile -> export -> parse round trips for every format, over random plans; the schema."""

from __future__ import annotations

import copy
import json
import math

import jsonschema
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import plancore
from plancore.plandoc import PlanFormatError, loads_plan
from robot import FORMATS, ExportParseError, decompile_steps, export_program, plan_schema

STEP_DEG = 1.8 / 16 / 3
SPM = 320.0


@st.composite
def commands(draw):
    n = draw(st.integers(1, 12))
    rolls = draw(st.lists(st.floats(-4 * math.pi, 4 * math.pi, allow_nan=False),
                          min_size=n, max_size=n))
    counts = draw(st.lists(st.integers(0, 4), min_size=n, max_size=n))
    feeds = draw(st.lists(st.floats(0.5, 5.0, allow_nan=False), min_size=n, max_size=n))
    return plancore.CommandSequence(tuple(rolls), tuple(counts), tuple(feeds))


def _wrapped_deg_close(a, b, tol):
    d = (np.asarray(a) - np.asarray(b) + 180.0) % 360.0 - 180.0
    return np.all(np.abs(d) <= tol)


def _robot_values(cmds):
    """What the robot executes, from the grid definitions alone (deg, mm)."""
    rolls = [round(math.degrees(r) / STEP_DEG) * STEP_DEG for r in cmds.rolls_rad]
    feeds = [round(f * SPM) / SPM for f in cmds.feeds_mm]
    return rolls, feeds


# Human exports print degrees and mm to 6 decimals (robot._exports.DEG_DECIMALS,
# MM_DECIMALS): a printed value is at most 5e-7 off the executed one, plus float round-off.
PRINT_TOL = 0.5e-6 + 1e-9
STEPS_PER_REV = round(360.0 / STEP_DEG)  # 9600 nozzle microsteps per turn


def _grid_index(value_deg):
    """Nozzle microstep of a printed roll (deg), modulo one turn."""
    return round(value_deg / STEP_DEG) % STEPS_PER_REV


@settings(max_examples=60, deadline=None)
@given(commands())
def test_csv_round_trip(build, cmds):
    prog = build.program(cmds)
    table = FORMATS["csv"].read(export_program(prog, "csv"))
    rolls, feeds = _robot_values(cmds)
    assert table.counts == cmds.counts
    # tolerance: grid ties may round the other way (half a step), else the printed precision
    assert _wrapped_deg_close(table.rolls_deg, rolls, STEP_DEG / 2 + PRINT_TOL)
    assert all(-180 < r <= 180 for r in table.rolls_deg)
    # the grids (0.0375 deg, 1/320 mm) are exact in 6 decimals, so the feeds parse to the
    # same doubles as the grid values computed here
    np.testing.assert_allclose(table.feeds_mm, feeds, rtol=0, atol=1e-12)
    # exact against the motor units the robot executes: the nozzle microstep of every
    # printed roll and the stage microsteps of every printed feed
    assert [_grid_index(r) for r in table.rolls_deg] == [
        p % STEPS_PER_REV for p in prog.nozzle_positions]
    assert [round(f * SPM) for f in table.feeds_mm] == list(prog.feed_steps)
    # and within the printed precision of the executed angle
    assert _wrapped_deg_close(table.rolls_deg, [math.degrees(plancore_wrap(r))
                                                for r in prog.roll_executed_rad], PRINT_TOL)


def test_human_exports_have_no_float_noise(build):
    """-12.45 deg and 14.526466789343822-style values print as short fixed decimals."""
    cmds = plancore.CommandSequence((math.radians(-12.45), math.pi, math.radians(33.3)),
                                    (1, 2, 0), (4.526466789343822, 2.0, 1.1))
    prog = build.program(cmds)
    text = export_program(prog, "csv")
    # -12.45 deg = -332 microsteps of 0.0375 deg = -12.45 exactly; pi = 4800 steps = 180;
    # 33.3 deg is 888 steps exactly; feeds on the 1/320 mm grid: 1448.47 -> 1448 steps
    # = 4.525 mm, 2 mm, 1.1 mm -> 352 steps = 1.1 mm
    assert text.splitlines()[1:] == ["1,-12.45,1,4.525", "2,180,2,2", "3,33.3,0,1.1"]
    for style in ("lra", "ybc"):
        rows = [ln for ln in export_program(prog, style).splitlines()
                if ln and not ln.startswith("#")][1:]
        theta = build.profile.calibration().theta_per_pinch_deg
        # rotations since the previous bend: -12.45, 192.45 -> -167.55, 213.3 -> -146.7
        assert [r.split(",")[:3] for r in rows] == [["1", "4.525", "-12.45"],
                                                    ["2", "2", "-167.55"],
                                                    ["3", "1.1", "-146.7"]]
        for r, count in zip(rows, cmds.counts, strict=True):
            a = r.split(",")[3]
            assert len(a.partition(".")[2]) <= 6
            assert abs(float(a) - count * theta) <= PRINT_TOL


def plancore_wrap(angle):
    w = math.remainder(angle, 2 * math.pi)
    return math.pi if w == -math.pi else w


@settings(max_examples=60, deadline=None)
@given(commands(), st.sampled_from(["lra", "ybc"]))
def test_bend_table_round_trip_matches_csv(build, cmds, style):
    prog = build.program(cmds)
    bends = FORMATS[style].read(export_program(prog, style))
    csv_table = FORMATS["csv"].read(export_program(prog, "csv"))
    seg = bends.to_segments()
    assert seg.counts == cmds.counts
    assert seg.feeds_mm == csv_table.feeds_mm
    # the rotations are printed to 6 decimals; on this grid (0.0375 deg) that is exact,
    # so the cumulative sums only carry float round-off (n additions)
    assert _wrapped_deg_close(seg.rolls_deg, csv_table.rolls_deg, 1e-9)
    assert [_grid_index(r) for r in seg.rolls_deg] == [
        p % STEPS_PER_REV for p in prog.nozzle_positions]
    theta = build.profile.calibration().theta_per_pinch_deg
    # A = pinches x theta*, printed to 6 decimals
    np.testing.assert_allclose(bends.bends_deg, np.asarray(cmds.counts) * theta, rtol=0,
                               atol=PRINT_TOL)
    assert all(-180 < r <= 180 for r in bends.rotations_deg)


@settings(max_examples=60, deadline=None)
@given(commands())
def test_firmware_text_round_trip_and_decompile(build, cmds):
    prog = build.program(cmds)
    parsed = FORMATS["firmware"].read(export_program(prog, "firmware"))
    assert parsed.steps == prog.steps
    assert parsed.settings == prog.settings
    assert parsed.meta["plan_sha256"] == prog.plan.sha256
    seg = decompile_steps(parsed.steps, build.profile)
    rolls, feeds = _robot_values(cmds)
    assert seg.counts == cmds.counts
    assert _wrapped_deg_close(seg.rolls_deg, rolls, STEP_DEG / 2 + 1e-9)
    np.testing.assert_allclose(seg.feeds_mm, feeds, rtol=0, atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(commands())
def test_json_round_trip_keeps_everything_and_validates(build, cmds):
    target = {"file": "target.csv", "sha256": "ab" * 32, "frame": "base"}
    prog = build.program(cmds, target=target, solver={"name": "x", "unknown_extra": [1, 2]})
    text = export_program(prog, "json")
    doc = FORMATS["json"].read(text)
    original = prog.plan.document
    for key, value in original.items():
        if key != "sha256":
            assert doc[key] == value  # every field kept, unknown ones included
    assert doc["target"] == target
    assert doc["profile"]["sha256"] == build.profile.sha256
    assert doc["calibration"] == original["calibration"]
    assert doc["compiled"]["n_pinches"] == sum(cmds.counts)
    jsonschema.validate(doc, plan_schema())
    jsonschema.validate(original, plan_schema())


def test_tampered_json_fails_its_checksum(build):
    text = export_program(build.program(plancore.paper_shape("C")), "json")
    doc = json.loads(text)
    doc["commands"]["counts"][3] = 2  # a hand edit
    with pytest.raises(PlanFormatError, match="checksum mismatch"):
        loads_plan(json.dumps(doc))
    flipped = text.replace('"version": 1', '"version": 1 ', 1).replace("7.26", "7.27", 1)
    with pytest.raises(PlanFormatError):
        loads_plan(flipped)


@pytest.mark.parametrize("mutate", [
    lambda d: d.pop("commands"),
    lambda d: d.__setitem__("sha256", "not-a-hash"),
    lambda d: d["commands"].__setitem__("counts", [-1] * len(d["commands"]["counts"])),
    lambda d: d["limits"].__setitem__("max_pinches", 0),
    lambda d: d.__setitem__("format", "something.else"),
    lambda d: d["commands"].__setitem__("rolls_rad", "0,0,0"),
])
def test_schema_rejects_broken_plans(build, mutate):
    doc = copy.deepcopy(build.doc(plancore.paper_shape("S")))
    jsonschema.validate(doc, plan_schema())
    mutate(doc)
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(doc, plan_schema())


def test_schema_is_a_valid_draft_2020_12_schema():
    jsonschema.Draft202012Validator.check_schema(plan_schema())


@pytest.mark.parametrize(("fmt", "text", "message"), [
    ("csv", "k,roll,pinches,feed_mm\n1,0,1,2\n", "header"),
    ("csv", "k,roll_deg,pinches,feed_mm\n1,0,x,2\n", "not an integer"),
    ("csv", "k,roll_deg,pinches,feed_mm\n2,0,1,2\n", "k must count"),
    ("csv", "k,roll_deg,pinches,feed_mm\n", "no rows"),
    ("firmware", "; nothing\n", "no STEP"),
    ("firmware", "STEP 0 1.0.0 Q=3\n", "AXIS"),
    ("firmware", "STEP 1 1.0.0 X=3\n", "ordinals"),
])
def test_parsers_name_the_problem(fmt, text, message):
    with pytest.raises(ExportParseError, match=message):
        FORMATS[fmt].read(text)


def test_bend_table_needs_whole_pinches(build):
    text = export_program(build.program(plancore.paper_shape("C")), "lra")
    broken = text.replace("theta_per_pinch_deg=", "theta_per_pinch_deg=1", 1)
    with pytest.raises(ExportParseError, match="whole number of pinches"):
        FORMATS["lra"].read(broken).to_segments()


def test_unknown_format_is_refused(build):
    with pytest.raises(ExportParseError, match="unknown"):
        export_program(build.program(plancore.paper_shape("C")), "gcode")

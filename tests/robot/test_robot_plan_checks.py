"""Refusals before any motion: other profile or calibration, bad checksum, outside limits."""

from __future__ import annotations

import json

import pytest

import plancore
from plancore.plandoc import PlanFormatError, seal
from robot import PlanRefusedError, check_plan, default_profile_text, parse_profile, read_plan


def test_a_matching_plan_passes_and_keeps_extra_fields(build, profile):
    doc = build.doc(plancore.paper_shape("S"), solver={"x": 1}, target={"file": "t.csv"})
    checked = check_plan(doc, profile)
    assert checked.warnings == ()
    assert checked.document["solver"] == {"x": 1} and checked.document["target"]["file"] == "t.csv"
    assert checked.pinch_level.beta_deg == profile.pinch_levels[0].beta_deg


def test_plan_for_another_profile_is_refused(build, profile):
    other = parse_profile(default_profile_text().replace('name = "paper-bench"',
                                                         'name = "other-bench"'))
    # same limits and calibration, but recorded as made for another profile
    doc = build.doc(plancore.paper_shape("C"), profile=other.identity())
    with pytest.raises(PlanRefusedError, match="made for profile 'other-bench'.*--force"):
        check_plan(doc, profile)
    assert check_plan(doc, profile, force=True).warnings  # forced: a warning remains


def test_plan_with_other_hardware_limits_is_refused(build, profile):
    finer = parse_profile(default_profile_text().replace("microsteps = 16", "microsteps = 32"))
    doc = build.doc(plancore.paper_shape("C"), finer)
    with pytest.raises(PlanRefusedError, match="roll_step_rad"):
        check_plan(doc, profile)


def test_plan_with_another_calibration_is_refused(build, profile):
    doc = build.doc(plancore.paper_shape("C"),
                    calibration=plancore.Calibration.from_degrees(6.89))
    with pytest.raises(PlanRefusedError, match=r"calibration \(theta\* = 6.8900 deg"):
        check_plan(doc, profile)
    forced = check_plan(doc, profile, force=True)
    assert forced.pinch_level is profile.default_pinch_level


def test_bad_checksum_is_refused_even_with_force(build, profile, tmp_path):
    doc = build.doc(plancore.paper_shape("C"))
    doc["commands"]["counts"][0] = 3
    with pytest.raises(PlanFormatError, match="checksum mismatch"):
        check_plan(doc, profile, force=True)
    path = tmp_path / "plan.json"
    path.write_text(json.dumps(doc), encoding="utf-8")
    with pytest.raises(PlanFormatError, match="edited by hand"):
        read_plan(path)


@pytest.mark.parametrize(("counts", "feeds", "message"), [
    ((5, 1, 1), (2.0, 2.0, 2.0), r"counts\[0\] \(segment 1\) = 5"),
    ((1, 1, 1), (2.0, 6.0, 2.0), r"feeds_mm\[1\] \(segment 2\) = 6.0"),
])
def test_plan_outside_the_profile_limits_is_refused_even_with_force(build, profile, counts,
                                                                    feeds, message):
    cmds = plancore.CommandSequence((0.0, 0.0, 0.0), counts, feeds)
    cal = profile.calibration()
    doc = seal({"wire": plancore.Wire().to_dict(), "calibration": cal.to_dict(),
                "limits": profile.hardware_limits().to_dict(), "commands": cmds.to_dict()})
    with pytest.raises(PlanRefusedError, match=f"outside the limits.*{message}"):
        check_plan(doc, profile, force=True)


def test_unreadable_plan(tmp_path, profile):
    with pytest.raises(PlanRefusedError, match="cannot read"):
        read_plan(tmp_path / "missing.json")

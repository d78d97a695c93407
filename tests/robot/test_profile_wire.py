"""The robot profile's [wire] section: diameter, tip length and clearance margin."""

from __future__ import annotations

import pytest

import robot
from robot import ProfileError
from robot._profile import default_profile_text, parse_profile


def test_default_profile_has_the_papers_wire():
    p = robot.load_profile()
    assert (p.wire_diameter_mm, p.tip_length_mm, p.clearance_margin_mm) == (0.64, 20.0, 0.05)


def test_wire_section_is_optional_and_validated():
    text = default_profile_text()
    start = text.index("[wire]")
    end = text.index("[limits]")
    bare = parse_profile(text[:start] + text[end:])
    assert bare.wire_diameter_mm == 0.64 and bare.clearance_margin_mm == 0.05
    custom = parse_profile(text.replace("clearance_margin_mm = 0.05",
                                        "clearance_margin_mm = 0.1"))
    assert custom.clearance_margin_mm == 0.1
    assert custom.sha256 != robot.load_profile().sha256
    with pytest.raises(ProfileError, match="diameter_mm"):
        parse_profile(text.replace("diameter_mm = 0.64", "diameter_mm = -1"))
    with pytest.raises(ProfileError, match="unknown key"):
        parse_profile(text.replace("diameter_mm = 0.64", "diameter_mm = 0.64\ncolour = 1"))

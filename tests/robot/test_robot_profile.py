"""The robot profile: the shipped default matches the paper's hardware; validation refuses."""

from __future__ import annotations

import math

import pytest

from robot import ProfileError, default_profile_text, parse_profile


def _bisect_chord(chord: float, n: int, l: float) -> float:
    """theta with l sin(n theta/2)/sin(theta/2) = chord on (0, 2 pi / n), by bisection."""
    lo, hi = 1e-12, 2 * math.pi / n - 1e-12
    f = lambda t: l * math.sin(n * t / 2) / math.sin(t / 2) - chord  # noqa: E731
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if f(lo) * f(mid) <= 0:
            hi = mid
        else:
            lo = mid
    return 0.5 * (lo + hi)


def _edit(old: str, new: str) -> str:
    text = default_profile_text()
    assert old in text, old
    return text.replace(old, new, 1)


def test_default_profile_is_the_papers_hardware(profile):
    s = profile.settings
    assert s["nozzle"]["full_step_deg"] == 1.8  # NEMA-17
    assert s["nozzle"]["gear_teeth"] == 60 and s["nozzle"]["gear_module_mm"] == 0.5
    assert s["stage"]["lead_mm"] == 5.0  # CBX-1605
    # 200 full steps x 8 microsteps over a 5 mm lead
    assert profile.stage_steps_per_mm == pytest.approx(200 * 8 / 5.0, rel=1e-15)
    # stage resolution 1/320 mm is finer than the stage's +/-0.003 mm accuracy figure
    assert 1 / profile.stage_steps_per_mm < 2 * 0.003


def test_hardware_limits_roll_grid_from_motor_gear_and_microsteps(profile):
    lim = profile.hardware_limits()
    # 1.8 deg / 16 microsteps / (60 / 20 gear ratio) = 0.0375 deg per microstep
    assert math.degrees(lim.roll_step_rad) == pytest.approx(0.0375, rel=1e-12)
    assert lim.max_pinches == 4
    assert (lim.feed_min_mm, lim.feed_max_mm) == (0.5, 5.0)
    assert lim.roll_travel_rad is None
    # the paper's 45 deg helix step is on the grid: 1200 microsteps
    assert math.radians(45) / lim.roll_step_rad == pytest.approx(1200, abs=1e-9)


def test_pinion_is_a_setting(profile):
    p = parse_profile(_edit("pinion_teeth = 20", "pinion_teeth = 12"))
    assert math.degrees(p.roll_step_rad) == pytest.approx(1.8 / 16 / (60 / 12), rel=1e-12)
    assert p.sha256 != profile.sha256


def test_calibration_is_solved_from_the_chord_measurement(profile):
    cal = profile.calibration()
    theta = _bisect_chord(18.7, 10, 2.0)
    assert cal.theta_per_pinch_rad == pytest.approx(theta, abs=1e-10)
    assert math.degrees(theta) == pytest.approx(7.263, abs=5e-4)  # model.md's figure
    assert cal.beta_deg == profile.pinch_levels[0].beta_deg


def test_identity_ignores_comments_but_not_values(profile):
    commented = default_profile_text().replace("[stage]", "# a comment\n[stage]")
    assert parse_profile(commented).sha256 == profile.sha256
    assert parse_profile(_edit("speed_mm_per_s = 5.0", "speed_mm_per_s = 4.0")).sha256 \
        != profile.sha256


@pytest.mark.parametrize(("old", "new", "message"), [
    ("microsteps = 16", "microstepz = 16", "unknown key"),
    ("[timing]", "[timingg]", "unknown section"),
    ("direction = 1", "direction = 0", "direction"),
    ("direction = 1", 'direction = "cw"', "integer"),
    ("lead_mm = 5.0", "lead_mm = -5.0", "out of range"),
    ("feed_max_mm = 5.0", "feed_max_mm = 500.0", "travel"),
    ("roll_travel_deg = 0.0", "roll_travel_deg = 180.0", "at least 360"),
    ("jaw_grip_deg = 70.0", "jaw_grip_deg = 120.0", "beta_deg"),
    ("chord_mm = 18.7", "chord_mm = 18.7\ntheta_per_pinch_deg = 7.0", "not both"),
    ("chord_mm = 18.7", "chord_mm = 25.0", "chord"),
    ("max_pinches = 4", "max_pinches = 0", "max_pinches"),
    ("trim_pinch_level = 1", "trim_pinch_level = 0", "must bend less than the default"),
    ("trim_pinch_level = 1", "trim_pinch_level = 2", "trim_pinch_level 2 does not exist"),
    ("theta_per_pinch_deg = 1.5", "theta_per_pinch_deg = 9.0", "must bend less"),
])
def test_invalid_profiles_are_refused_with_the_key_named(old, new, message):
    with pytest.raises(ProfileError, match=message):
        parse_profile(_edit(old, new), source="bad.toml")


def test_missing_section_and_bad_toml():
    text = default_profile_text()
    start = text.index("[timing]")
    end = text.index("[limits]")
    with pytest.raises(ProfileError, match=r"missing section \[timing\]"):
        parse_profile(text[:start] + text[end:])
    with pytest.raises(ProfileError, match="not valid TOML"):
        parse_profile("[nozzle\n")


def test_direct_theta_pinch_level():
    lines = [ln for ln in default_profile_text().splitlines()
             if not ln.startswith(("chord_", "calibration_"))]
    text = "\n".join(lines).replace("beta_deg = 110.0", "beta_deg = 110.0\n"
                                     "theta_per_pinch_deg = 6.89")
    p = parse_profile(text)
    assert p.calibration().theta_per_pinch_deg == pytest.approx(6.89, rel=1e-12)


def test_trim_level_is_a_light_calibrated_level(profile):
    trim = profile.trim_pinch_level
    assert trim is not None and trim.beta_deg == 95.0
    assert trim.calibration.theta_per_pinch_deg == pytest.approx(1.5, rel=1e-12)
    assert trim.beta_deg not in (profile.default_pinch_level.beta_deg,)
    no_trim = parse_profile(_edit("trim_pinch_level = 1 ", "# no trim level "))
    assert no_trim.trim_pinch_level is None


def test_the_virtual_bench_bends_a_light_level_by_its_share():
    import numpy as np

    from plancore.execution import ExecutionNoise
    from robot import Move, StepId, VirtualBenchHardware

    profile = parse_profile(default_profile_text())
    sid = StepId(1, 4, 1)
    for sigma in (0.0, math.radians(2.0)):
        hw = VirtualBenchHardware(profile, ExecutionNoise(pinch_theta_sigma_rad=sigma),
                                  np.random.default_rng(5))
        ref = np.random.default_rng(5)
        hw.load_wire("job")
        wire_theta = hw.wire.wire_theta_rad
        s = profile.settings
        for mv in (Move("S", s["stabilizer"]["closed_deg"]), Move("J", 95.0),
                   Move("X", profile.pinch_stroke_steps)):
            hw.apply(mv, 0, sid)
        share = 1.5 / profile.calibration().theta_per_pinch_deg
        # the same standard normal as the bench's generator draws, scaled by the share
        ref.standard_normal()  # the wire's own draw (wire sigma 0 here)
        expected = share * (wire_theta + sigma * ref.standard_normal())
        assert hw.pinches[-1].theta_rad == pytest.approx(expected, rel=1e-12)
        assert hw.pinches[-1].beta_deg == 95.0

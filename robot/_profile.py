"""The robot profile: hardware facts of one bench, read from TOML and validated on load.

A profile holds what the code must not hard-code (model.md): the Drive Nozzle stepper
and gear train, the Carriage stage, the servo angles of the nozzle clamp, Stabilizer
and Carriage jaws, the calibrated pinch levels beta, speeds, dwell times and limits.
It produces plancore's :class:`~plancore.HardwareLimits` so that planner and robot
share one roll grid, and a :class:`~plancore.Calibration` per pinch level.

Its identity (``sha256``) is the SHA-256 of its parsed content in canonical JSON, so
comments and whitespace do not change it but any value does.
"""

from __future__ import annotations

import hashlib
import json
import math
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from plancore import Calibration, HardwareLimits
from plancore.calibration import calibrate_from_chord
from plancore.execution import TABLE_I_NOISE, ExecutionNoise
from plancore.mechanics import WireMechanics

from ._errors import ProfileError

PROFILE_VERSION = 1
SERVO_RANGE_DEG = (0.0, 270.0)  # DS3218 servos exist in 180 and 270 deg versions

# (type, low, high, required); None bounds are open
_NUM = (float, int)
_SPEC: dict[str, dict[str, tuple[Any, float | None, float | None, bool]]] = {
    "profile": {
        "name": (str, None, None, True),
        "version": (int, 1, 1, True),
        "description": (str, None, None, False),
    },
    "nozzle": {
        "full_step_deg": (_NUM, 0.01, 90.0, True),
        "microsteps": (int, 1, 256, True),
        "gear_teeth": (int, 1, 10000, True),
        "pinion_teeth": (int, 1, 10000, True),
        "gear_module_mm": (_NUM, 0.0, 10.0, False),
        "direction": (int, -1, 1, True),
        "speed_deg_per_s": (_NUM, 0.1, 10000.0, True),
        "roll_travel_deg": (_NUM, 0.0, 1e6, True),
        "clamp_open_deg": (_NUM, *SERVO_RANGE_DEG, True),
        "clamp_closed_deg": (_NUM, *SERVO_RANGE_DEG, True),
    },
    "stage": {
        "lead_mm": (_NUM, 0.01, 100.0, True),
        "full_steps_per_rev": (int, 1, 100000, True),
        "microsteps": (int, 1, 256, True),
        "travel_mm": (_NUM, 0.1, 2000.0, True),
        "speed_mm_per_s": (_NUM, 0.01, 1000.0, True),
        "pinch_stroke_mm": (_NUM, 0.01, 100.0, True),
    },
    "stabilizer": {
        "open_deg": (_NUM, *SERVO_RANGE_DEG, True),
        "closed_deg": (_NUM, *SERVO_RANGE_DEG, True),
    },
    "carriage": {
        "jaw_open_deg": (_NUM, *SERVO_RANGE_DEG, True),
        "jaw_grip_deg": (_NUM, *SERVO_RANGE_DEG, True),
        "default_pinch_level": (int, 0, 1000, False),
        # the light level the closed loop trims with (docs/closed_loop.md); optional
        "trim_pinch_level": (int, 0, 1000, False),
        "pinch_levels": (list, None, None, True),
    },
    "timing": {
        "servo_settle_ms": (int, 0, 60000, True),
        "pinch_dwell_ms": (int, 0, 60000, True),
    },
    "limits": {
        "max_pinches": (int, 1, 50, True),
        "feed_min_mm": (_NUM, 0.0, None, True),
        "feed_max_mm": (_NUM, 0.0, None, True),
        # whole-job bounds the robot refuses to exceed (defaults below)
        "max_job_steps": (int, 1, 100_000, False),
        "max_job_minutes": (_NUM, 0.1, 10_000.0, False),
    },
}
DEFAULT_MAX_JOB_STEPS = 2000
DEFAULT_MAX_JOB_MINUTES = 120.0
# optional sections: their keys may be left out (defaults below)
_OPTIONAL_SPEC: dict[str, dict[str, tuple[Any, float | None, float | None, bool]]] = {
    "wire": {
        "name": (str, None, None, False),
        "diameter_mm": (_NUM, 0.05, 5.0, False),
        "tip_length_mm": (_NUM, 0.5, 500.0, False),
        "clearance_margin_mm": (_NUM, 0.0, 5.0, False),
        # mechanics for simulated navigation (navigation/): stiffness, friction, force limit
        "ei_shaft_n_mm2": (_NUM, 1e-3, 1e5, False),
        "ei_tip_n_mm2": (_NUM, 1e-3, 1e5, False),
        "gj_shaft_n_mm2": (_NUM, 1e-3, 1e5, False),
        "gj_tip_n_mm2": (_NUM, 1e-3, 1e5, False),
        "stiffness_source": (str, None, None, False),
        "friction": (_NUM, 0.0, 2.0, False),
        "friction_source": (str, None, None, False),
        "tip_force_limit_n": (_NUM, 1e-3, 100.0, False),
        "force_limit_source": (str, None, None, False),
    },
    # open-loop execution noise (1 sigma) the plans' executed result is predicted with;
    # a key left out keeps plancore's Table I fit (plancore.execution.TABLE_I_NOISE)
    "execution": {
        "wire_theta_sigma_deg": (_NUM, 0.0, 30.0, False),
        "pinch_theta_sigma_deg": (_NUM, 0.0, 30.0, False),
        "roll_sigma_deg": (_NUM, 0.0, 180.0, False),
        "feed_sigma_mm": (_NUM, 0.0, 5.0, False),
    },
}
# the paper's wire (ARROW Marked Spring, 0.64 mm, 20 mm tip) and the planner's margin
WIRE_DEFAULTS = {"name": "ARROW Marked Spring guidewire", "diameter_mm": 0.64,
                 "tip_length_mm": 20.0, "clearance_margin_mm": 0.05,
                 # ESTIMATED mechanics of the paper's spring wire (the profile's [wire]
                 # section says how; bench-measure before trusting navigation numbers)
                 "ei_shaft_n_mm2": 80.0, "ei_tip_n_mm2": 5.0,
                 "gj_shaft_n_mm2": 61.5, "gj_tip_n_mm2": 3.85,
                 "stiffness_source": "ESTIMATED, not measured: shaft = a 0.30 mm stainless "
                 "core (E = 200 GPa, EI = E pi d^4 / 64), the coil neglected; tip = a core "
                 "ground to about 0.13 mm; GJ = EI / (1 + nu), nu = 0.3",
                 "friction": 0.05,
                 "friction_source": "ASSUMED: wetted coil on a smooth silicone/resin phantom "
                 "(docs/navigation.md: 0.02-0.1 changes no outcome of the Y case)",
                 "tip_force_limit_n": 0.5,
                 "force_limit_source": "ASSUMED: below the lowest mean puncture force of "
                 "0.61 N measured for fresh occlusions (Thind et al., EuroIntervention "
                 "2011); no perforation threshold of healthy intracranial arteries is "
                 "established"}
_LEVEL_SPEC: dict[str, tuple[Any, float | None, float | None, bool]] = {
    "beta_deg": (_NUM, *SERVO_RANGE_DEG, True),
    "theta_per_pinch_deg": (_NUM, 0.0, 180.0, False),
    "theta_std_deg": (_NUM, 0.0, 180.0, False),
    "chord_mm": (_NUM, 0.0, None, False),
    "chord_std_mm": (_NUM, 0.0, None, False),
    "calibration_segments": (int, 2, 1000, False),
    "calibration_segment_length_mm": (_NUM, 0.0, None, False),
}


@dataclass(frozen=True)
class PinchLevel:
    """One calibrated jaw setting: servo angle ``beta_deg`` and its bend per pinch."""

    beta_deg: float
    calibration: Calibration


@dataclass(frozen=True)
class RobotProfile:
    """A validated robot profile. Build it with :func:`load_profile` or :func:`parse_profile`.

    Attributes
    ----------
    settings : dict
        The parsed TOML tables (section -> key -> value), validated.
    source : str
        Where it was read from (a path or ``"<default>"``), for messages.
    pinch_levels : tuple of PinchLevel
    """

    settings: dict[str, Any]
    source: str
    pinch_levels: tuple[PinchLevel, ...]

    # -- identity ---------------------------------------------------------------------
    @property
    def name(self) -> str:
        return str(self.settings["profile"]["name"])

    @property
    def max_job_steps(self) -> int:
        """Most steps one job may have (``[limits] max_job_steps``, default 2000)."""
        return int(self.settings["limits"].get("max_job_steps", DEFAULT_MAX_JOB_STEPS))

    @property
    def max_job_minutes(self) -> float:
        """Longest estimated job, minutes (``[limits] max_job_minutes``, default 120)."""
        return float(self.settings["limits"].get("max_job_minutes", DEFAULT_MAX_JOB_MINUTES))

    @property
    def sha256(self) -> str:
        """SHA-256 of the canonical JSON of :attr:`settings` (comments do not count)."""
        text = json.dumps(self.settings, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode("utf-8")).hexdigest()

    def identity(self) -> dict[str, Any]:
        """What a plan records about the profile it was made for (JSON-ready)."""
        return {"name": self.name, "version": self.settings["profile"]["version"],
                "sha256": self.sha256, "settings": self.settings}

    # -- Drive Nozzle -----------------------------------------------------------------
    @property
    def nozzle_gear_ratio(self) -> float:
        """Motor turns per nozzle turn (gear teeth / pinion teeth)."""
        nz = self.settings["nozzle"]
        return nz["gear_teeth"] / nz["pinion_teeth"]

    @property
    def roll_step_rad(self) -> float:
        """Nozzle angle of one motor microstep, rad."""
        nz = self.settings["nozzle"]
        return math.radians(nz["full_step_deg"]) / nz["microsteps"] / self.nozzle_gear_ratio

    @property
    def roll_direction(self) -> int:
        return int(self.settings["nozzle"]["direction"])

    @property
    def roll_travel_rad(self) -> float | None:
        travel = float(self.settings["nozzle"]["roll_travel_deg"])
        return None if travel == 0 else math.radians(travel)

    @property
    def roll_speed_steps_per_s(self) -> int:
        return max(1, round(math.radians(self.settings["nozzle"]["speed_deg_per_s"])
                            / self.roll_step_rad))

    # -- stage ------------------------------------------------------------------------
    @property
    def stage_steps_per_mm(self) -> float:
        st = self.settings["stage"]
        return st["full_steps_per_rev"] * st["microsteps"] / st["lead_mm"]

    @property
    def stage_travel_steps(self) -> int:
        return math.floor(self.settings["stage"]["travel_mm"] * self.stage_steps_per_mm)

    @property
    def stage_speed_steps_per_s(self) -> int:
        return max(1, round(self.settings["stage"]["speed_mm_per_s"] * self.stage_steps_per_mm))

    @property
    def pinch_stroke_steps(self) -> int:
        return round(self.settings["stage"]["pinch_stroke_mm"] * self.stage_steps_per_mm)

    def mm_to_stage_steps(self, mm: float) -> int:
        return round(mm * self.stage_steps_per_mm)

    # -- servos -----------------------------------------------------------------------
    def servo(self, section: str, key: str) -> float:
        return float(self.settings[section][key])

    @property
    def default_pinch_level(self) -> PinchLevel:
        return self.pinch_levels[int(self.settings["carriage"].get("default_pinch_level", 0))]

    @property
    def trim_pinch_level(self) -> PinchLevel | None:
        """The light level closed-loop trims use (``[carriage] trim_pinch_level``), or None."""
        i = self.settings["carriage"].get("trim_pinch_level")
        return None if i is None else self.pinch_levels[int(i)]

    # -- the wire it shapes -----------------------------------------------------------
    def wire_setting(self, key: str) -> Any:
        """A ``[wire]`` value (diameter_mm, tip_length_mm, clearance_margin_mm, name),
        the paper's wire where the profile leaves it out."""
        return self.settings.get("wire", {}).get(key, WIRE_DEFAULTS[key])

    @property
    def wire_diameter_mm(self) -> float:
        return float(self.wire_setting("diameter_mm"))

    @property
    def tip_length_mm(self) -> float:
        """Shapeable tip length of the wire, mm."""
        return float(self.wire_setting("tip_length_mm"))

    @property
    def clearance_margin_mm(self) -> float:
        """Clearance the planned tip keeps from the vessel wall beyond the wire radius, mm."""
        return float(self.wire_setting("clearance_margin_mm"))

    def wire_mechanics(self) -> WireMechanics:
        """Stiffness, friction and the tip force limit of the wire (``[wire]`` section;
        the paper wire's labelled estimates where the profile leaves them out)."""
        w = self.wire_setting
        return WireMechanics(
            diameter_mm=self.wire_diameter_mm, tip_length_mm=self.tip_length_mm,
            ei_shaft_n_mm2=float(w("ei_shaft_n_mm2")), ei_tip_n_mm2=float(w("ei_tip_n_mm2")),
            gj_shaft_n_mm2=float(w("gj_shaft_n_mm2")), gj_tip_n_mm2=float(w("gj_tip_n_mm2")),
            friction=float(w("friction")), tip_force_limit_n=float(w("tip_force_limit_n")),
            stiffness_source=str(w("stiffness_source")),
            friction_source=str(w("friction_source")),
            force_limit_source=str(w("force_limit_source")), name=str(w("name")))

    # -- how the robot executes ------------------------------------------------------
    def execution_noise(self) -> ExecutionNoise:
        """Open-loop execution noise (rad, mm): the ``[execution]`` sigmas where the
        profile gives them, else the Table I fit (:data:`plancore.execution.TABLE_I_NOISE`)."""
        ex = self.settings.get("execution", {})
        base = TABLE_I_NOISE
        return ExecutionNoise(
            wire_theta_sigma_rad=_deg_or(ex, "wire_theta_sigma_deg", base.wire_theta_sigma_rad),
            pinch_theta_sigma_rad=_deg_or(ex, "pinch_theta_sigma_deg",
                                          base.pinch_theta_sigma_rad),
            roll_sigma_rad=_deg_or(ex, "roll_sigma_deg", base.roll_sigma_rad),
            feed_sigma_mm=float(ex.get("feed_sigma_mm", base.feed_sigma_mm)))

    @property
    def execution_noise_source(self) -> str:
        """Where :meth:`execution_noise` comes from, for the plan document."""
        given = sorted(self.settings.get("execution", {}))
        if not given:
            return "Table I fit (plancore.execution.TABLE_I_NOISE)"
        return f"profile [execution] {', '.join(given)}; the rest the Table I fit"

    # -- what the planner sees --------------------------------------------------------
    def hardware_limits(self) -> HardwareLimits:
        """plancore's limits value: max pinches, roll grid, feed range, roll travel."""
        lim = self.settings["limits"]
        return HardwareLimits(max_pinches=lim["max_pinches"], roll_step_rad=self.roll_step_rad,
                              feed_min_mm=float(lim["feed_min_mm"]),
                              feed_max_mm=float(lim["feed_max_mm"]),
                              roll_travel_rad=self.roll_travel_rad,
                              feed_step_mm=1.0 / self.stage_steps_per_mm)

    def calibration(self, level: int | None = None) -> Calibration:
        """Calibration of pinch level ``level`` (default: the profile's default level)."""
        if level is None:
            return self.default_pinch_level.calibration
        if not 0 <= level < len(self.pinch_levels):
            raise ProfileError(f"profile {self.name}: pinch level {level} does not exist; "
                               f"it has {len(self.pinch_levels)}")
        return self.pinch_levels[level].calibration


def _deg_or(table: dict[str, Any], key: str, default_rad: float) -> float:
    return math.radians(table[key]) if key in table else float(default_rad)


def default_profile_text() -> str:
    """The shipped default profile (the paper's hardware), as TOML text."""
    return resources.files("robot").joinpath("data/default_profile.toml").read_text("utf-8")


def load_profile(path: str | Path | None = None) -> RobotProfile:
    """Read and validate a profile file; ``None`` loads the shipped default."""
    if path is None:
        return parse_profile(default_profile_text(), source="<default profile>")
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ProfileError(f"profile {p}: cannot read ({exc.strerror}); give an existing "
                           "TOML file with --profile") from None
    return parse_profile(text, source=str(p))


def parse_profile(text: str, source: str = "<text>") -> RobotProfile:
    """Validate TOML text into a :class:`RobotProfile`.

    Raises
    ------
    ProfileError
        Naming the file, the key, the value and what is allowed.
    """
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ProfileError(f"profile {source}: not valid TOML ({exc})") from None
    unknown = sorted(set(raw) - set(_SPEC) - set(_OPTIONAL_SPEC))
    if unknown:
        raise ProfileError(f"profile {source}: unknown section(s) {unknown}; "
                           f"allowed: {sorted(set(_SPEC) | set(_OPTIONAL_SPEC))}")
    settings: dict[str, Any] = {}
    for section, spec in _SPEC.items():
        table = raw.get(section)
        if not isinstance(table, dict):
            raise ProfileError(f"profile {source}: missing section [{section}]")
        settings[section] = _check_table(source, section, table, spec)
    for section, spec in _OPTIONAL_SPEC.items():
        if section in raw:
            if not isinstance(raw[section], dict):
                raise ProfileError(f"profile {source}: [{section}] must be a table")
            settings[section] = _check_table(source, section, raw[section], spec)
    levels_raw = settings["carriage"]["pinch_levels"]
    if not levels_raw:
        raise ProfileError(f"profile {source}: [[carriage.pinch_levels]] needs at least one "
                           "calibrated jaw setting")
    settings["carriage"]["pinch_levels"] = [
        _check_table(source, f"carriage.pinch_levels[{i}]", lv if isinstance(lv, dict) else {},
                     _LEVEL_SPEC) for i, lv in enumerate(levels_raw)]
    levels = tuple(_pinch_level(source, i, lv)
                   for i, lv in enumerate(settings["carriage"]["pinch_levels"]))
    profile = RobotProfile(settings=settings, source=source, pinch_levels=levels)
    _check_consistency(profile)
    return profile


def _check_table(source: str, section: str, table: dict[str, Any],
                 spec: dict[str, tuple[Any, float | None, float | None, bool]]
                 ) -> dict[str, Any]:
    unknown = sorted(set(table) - set(spec))
    if unknown:
        raise ProfileError(f"profile {source}: unknown key(s) {unknown} in [{section}]; "
                           f"allowed: {sorted(spec)}")
    out: dict[str, Any] = {}
    for key, (kind, low, high, required) in spec.items():
        where = f"profile {source}: [{section}] {key}"
        if key not in table:
            if required:
                raise ProfileError(f"{where} is missing")
            continue
        value = table[key]
        if kind is _NUM:
            if isinstance(value, bool) or not isinstance(value, _NUM) or not math.isfinite(value):
                raise ProfileError(f"{where} = {value!r}: expected a finite number")
            value = float(value)
        elif kind is int:
            if isinstance(value, bool) or not isinstance(value, int):
                raise ProfileError(f"{where} = {value!r}: expected an integer")
        elif not isinstance(value, kind):
            raise ProfileError(f"{where} = {value!r}: expected {kind.__name__}")
        if (low is not None and value < low) or (high is not None and value > high):
            raise ProfileError(f"{where} = {value!r} is out of range; allowed "
                               f"[{'-inf' if low is None else low}, "
                               f"{'inf' if high is None else high}]")
        out[key] = value
    return out


def _pinch_level(source: str, i: int, lv: dict[str, Any]) -> PinchLevel:
    where = f"profile {source}: [[carriage.pinch_levels]] #{i}"
    direct = "theta_per_pinch_deg" in lv
    chord_keys = {"chord_mm", "calibration_segments", "calibration_segment_length_mm"}
    has_chord = chord_keys & set(lv)
    if direct == bool(has_chord):
        raise ProfileError(f"{where}: give either theta_per_pinch_deg or the chord "
                           f"measurement ({', '.join(sorted(chord_keys))}), not both or neither")
    beta = float(lv["beta_deg"])
    try:
        if direct:
            theta = math.radians(lv["theta_per_pinch_deg"])
            std = math.radians(lv.get("theta_std_deg", 0.0))
            cal = Calibration(theta_per_pinch_rad=theta, theta_std_rad=std, method="manual",
                              beta_deg=beta, details={"source": "robot profile"})
        else:
            missing = sorted(chord_keys - set(lv))
            if missing:
                raise ProfileError(f"{where}: chord calibration needs {missing}")
            cal = calibrate_from_chord(lv["chord_mm"], lv["calibration_segments"],
                                       lv["calibration_segment_length_mm"],
                                       lv.get("chord_std_mm", 0.0)).to_calibration(beta)
    except ProfileError:
        raise
    except ValueError as exc:  # plancore's InvalidValueError is a ValueError
        raise ProfileError(f"{where}: {exc}") from None
    return PinchLevel(beta_deg=beta, calibration=cal)


def _check_consistency(p: RobotProfile) -> None:
    s, src = p.settings, p.source
    where = f"profile {src}"
    lim, st, car = s["limits"], s["stage"], s["carriage"]
    if s["nozzle"]["direction"] == 0:
        raise ProfileError(f"{where}: [nozzle] direction must be +1 or -1, not 0")
    if lim["feed_min_mm"] <= 0 or lim["feed_max_mm"] < lim["feed_min_mm"]:
        raise ProfileError(f"{where}: [limits] needs 0 < feed_min_mm <= feed_max_mm, got "
                           f"{lim['feed_min_mm']} and {lim['feed_max_mm']}")
    if lim["feed_min_mm"] * p.stage_steps_per_mm < 1:
        raise ProfileError(f"{where}: [limits] feed_min_mm = {lim['feed_min_mm']} is below "
                           f"one stage step ({1 / p.stage_steps_per_mm:g} mm)")
    for key in ("feed_max_mm",):
        if lim[key] > st["travel_mm"]:
            raise ProfileError(f"{where}: [limits] {key} = {lim[key]} exceeds the stage "
                               f"travel [stage] travel_mm = {st['travel_mm']}")
    if st["pinch_stroke_mm"] > st["travel_mm"]:
        raise ProfileError(f"{where}: [stage] pinch_stroke_mm exceeds travel_mm")
    if p.pinch_stroke_steps < 1:
        raise ProfileError(f"{where}: [stage] pinch_stroke_mm is below one stage step")
    travel = s["nozzle"]["roll_travel_deg"]
    if travel != 0 and travel < 360:
        raise ProfileError(f"{where}: [nozzle] roll_travel_deg = {travel} must be 0 "
                           "(unlimited) or at least 360 so that every roll is reachable")
    if not car["jaw_open_deg"] < car["jaw_grip_deg"]:
        raise ProfileError(f"{where}: [carriage] needs jaw_open_deg < jaw_grip_deg")
    betas = [lv.beta_deg for lv in p.pinch_levels]
    if min(betas) <= car["jaw_grip_deg"]:
        raise ProfileError(f"{where}: every pinch level beta_deg must close the jaws further "
                           f"than jaw_grip_deg = {car['jaw_grip_deg']}, got {betas}")
    if len(set(betas)) != len(betas):
        raise ProfileError(f"{where}: pinch levels repeat a beta_deg: {betas}")
    if int(car.get("default_pinch_level", 0)) >= len(p.pinch_levels):
        raise ProfileError(f"{where}: [carriage] default_pinch_level "
                           f"{car['default_pinch_level']} does not exist "
                           f"({len(p.pinch_levels)} level(s))")
    trim = car.get("trim_pinch_level")
    if trim is not None:
        if int(trim) >= len(p.pinch_levels):
            raise ProfileError(f"{where}: [carriage] trim_pinch_level {trim} does not exist "
                               f"({len(p.pinch_levels)} level(s))")
        t_cal = p.pinch_levels[int(trim)].calibration
        d_cal = p.default_pinch_level.calibration
        if not 0 < t_cal.theta_per_pinch_rad < d_cal.theta_per_pinch_rad:
            raise ProfileError(f"{where}: [carriage] trim_pinch_level {trim} must bend less "
                               f"than the default level and more than 0 (it bends "
                               f"{t_cal.theta_per_pinch_deg:.3f} deg, the default "
                               f"{d_cal.theta_per_pinch_deg:.3f} deg)")
    for sec, a, b in (("nozzle", "clamp_open_deg", "clamp_closed_deg"),
                      ("stabilizer", "open_deg", "closed_deg")):
        if s[sec][a] == s[sec][b]:
            raise ProfileError(f"{where}: [{sec}] {a} and {b} must differ")
    try:
        p.hardware_limits()
    except ValueError as exc:
        raise ProfileError(f"{where}: {exc}") from None

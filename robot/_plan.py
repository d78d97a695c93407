"""Reading a sealed plan and deciding, before any motion, whether this robot may run it.

Refusals, each with a message naming the reason and the fix:

- the plan's checksum fails (corrupted or hand-edited): never overridable;
- the plan was made for another profile, other hardware limits or another calibration
  than the loaded profile's pinch levels: overridable with ``force=True`` (``--force``),
  which turns the refusal into a warning;
- the commands are outside what the loaded profile can execute (pinch count, feed
  range): never overridable, the hardware cannot do it;
- fields the plan stores twice disagree (degrees and radians, continuous and on-grid
  feeds, counts in two places, the predicted shape and its errors, ...:
  :func:`plancore.plandoc.check_agreement`): never overridable;
- the plan as a whole does not fit its wire or the robot: a segment count other than
  the wire's, feeds adding up to more than the shapeable tip, a roll beyond
  :data:`MAX_ABS_ROLL_TURNS` turns (float precision would then decide the executed
  angle), and, after compiling, more steps or a longer job than the profile allows
  (``robot.compile_plan``): never overridable;
- the plan's own fit check says the tip penetrates the vessel wall: overridable with
  ``force`` (``penetration_ok=True`` for a caller that reports it itself).

Unknown extra fields of the plan are kept untouched (they are covered by its checksum).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from plancore import Calibration, CommandSequence, HardwareLimits, Wire
from plancore.plandoc import check_agreement, loads_plan, verify

from ._errors import PlanRefusedError
from ._profile import PinchLevel, RobotProfile

_REL_TOL = 1e-9
MAX_ABS_ROLL_TURNS = 32  # |phi_k| <= 32 turns; a helix of 45 deg steps over 40 segments is 5


@dataclass(frozen=True)
class CheckedPlan:
    """A plan that passed the checks for one profile.

    Attributes
    ----------
    document : dict, the sealed plan as read (extra fields kept)
    wire, calibration, limits, commands : the plan's plancore values
    pinch_level : the profile's jaw setting that executes the plan's pinches
    warnings : mismatches accepted with ``force``
    """

    document: dict[str, Any]
    wire: Wire
    calibration: Calibration
    limits: HardwareLimits
    commands: CommandSequence
    pinch_level: PinchLevel
    warnings: tuple[str, ...] = ()

    @property
    def sha256(self) -> str:
        return str(self.document["sha256"])


def read_plan(path: str | Path) -> dict[str, Any]:
    """Read and verify a plan file (checksum included); returns the document."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise PlanRefusedError(f"plan {p}: cannot read ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise PlanRefusedError(f"plan {p}: not UTF-8 text; is this a plan JSON?") from None
    return loads_plan(text)


def check_plan(document: dict[str, Any], profile: RobotProfile, *,
               force: bool = False, penetration_ok: bool = False) -> CheckedPlan:
    """Verify ``document`` and check it against ``profile``.

    Parameters
    ----------
    force : accept another profile or calibration and a penetrating fit check, as
        warnings
    penetration_ok : do not refuse a plan whose fit check penetrates the wall (the
        planning pipeline, which reports it itself)

    Raises
    ------
    plancore.PlanFormatError
        Bad structure, version or checksum.
    PlanRefusedError
        Another profile or calibration, a penetrating tip or a plan marked as not
        staying inside the vessel (its ``lumen`` not feasible) (unless ``force``), or
        commands outside the limits or not fitting the wire.
    plancore.PlanFormatError
        Also when fields stored twice disagree (:func:`plancore.plandoc.check_agreement`).
    """
    verify(document)
    try:
        wire = Wire.from_dict(document["wire"])
        calibration = Calibration.from_dict(document["calibration"])
        limits = HardwareLimits.from_dict(document["limits"])
        commands = CommandSequence.from_dict(document["commands"])
    except (ValueError, TypeError) as exc:
        raise PlanRefusedError(f"plan refused: {exc}") from None
    mismatches: list[str] = []
    mismatches += _profile_mismatch(document, profile)
    mismatches += _limits_mismatch(limits, profile)
    level, cal_msg = _match_pinch_level(calibration, profile)
    if cal_msg:
        mismatches.append(cal_msg)
    # never overridable, first: the hardware, the plan as a whole, its copies agreeing
    robot_limits = profile.hardware_limits()
    try:
        commands.check_limits(robot_limits)
    except ValueError as exc:
        raise PlanRefusedError(f"plan refused: outside the limits of profile "
                               f"{profile.name!r}: {exc}") from None
    whole = _whole_plan_refusal(wire, commands)
    if whole:
        raise PlanRefusedError(f"plan refused: {whole}; re-plan it (a plan edited by hand "
                               "and re-sealed is still checked as a whole)")
    check_agreement(document)  # the verdicts below are read from a consistent plan
    penetration = None if penetration_ok else _penetration(document)
    if penetration and not force:
        raise PlanRefusedError(f"plan refused: {penetration}; nothing was sent. Re-plan "
                               "(another path, window or tip length), or pass --force to run "
                               "it anyway")
    if penetration:
        mismatches.append(penetration)
    if mismatches and not force:
        raise PlanRefusedError(
            "plan refused: " + "; ".join(mismatches)
            + ". Re-plan with this profile (or load the plan's profile with --profile); "
            "--force runs it anyway")
    return CheckedPlan(document=document, wire=wire, calibration=calibration,
                       limits=limits, commands=commands, pinch_level=level,
                       warnings=tuple(mismatches))


def _whole_plan_refusal(wire: Wire, commands: CommandSequence) -> str:
    """Why the commands as a whole do not fit the plan's wire, or ''."""
    n = commands.n
    if n != wire.n_segments:
        return (f"commands has {n} segment(s) but its wire has wire.n_segments = "
                f"{wire.n_segments}")
    total = math.fsum(commands.feeds_mm)
    if total > wire.tip_length_mm + 1e-6:
        return (f"commands.feeds_mm add up to {total:.4f} mm, more than the shapeable tip "
                f"wire.tip_length_mm = {wire.tip_length_mm:g} mm")
    bound = MAX_ABS_ROLL_TURNS * 2 * math.pi
    for i, r in enumerate(commands.rolls_rad):
        if abs(r) > bound:
            return (f"commands.rolls_rad[{i}] = {r!r} rad (segment {i + 1}) is beyond "
                    f"+/-{MAX_ABS_ROLL_TURNS} turns ({bound:.2f} rad)")
    return ""


def _penetration(document: dict[str, Any]) -> str | None:
    """The plan's own fit check, if it says the tip penetrates the wall."""
    anatomy = document.get("anatomy")
    fit = anatomy.get("fit_check") if isinstance(anatomy, dict) else None
    if not isinstance(fit, dict) or fit.get("penetrates_wall") is not True:
        return _lumen_mismatch(document)
    where = ""
    if isinstance(fit.get("min_clearance_mm"), int | float):
        where = f" (clearance {fit['min_clearance_mm']:.3f} mm"
        if isinstance(fit.get("worst_point"), int):
            where += f" at point {fit['worst_point']} of the planned tip, 0 = base"
        where += ")"
    return f"its fit check says the planned tip penetrates the vessel wall{where}"


def _lumen_mismatch(document: dict[str, Any]) -> str | None:
    """A plan whose planner found no shape inside the vessel (field ``lumen``)."""
    lumen = document.get("lumen")
    if not isinstance(lumen, dict) or lumen.get("feasible", True) is not False:
        return None
    narrow = lumen.get("narrowest") or {}
    return (f"no plan stays inside the vessel: the planned tip comes within "
            f"{lumen.get('min_clearance_mm', float('nan')):.3f} mm of the wall (required "
            f"{lumen.get('required_clearance_mm', float('nan')):.3f} mm) at "
            f"{narrow.get('s_mm', float('nan')):.1f} mm along the tip (segment "
            f"{narrow.get('segment', '?')})")


def _profile_mismatch(document: dict[str, Any], profile: RobotProfile) -> list[str]:
    recorded = document.get("profile")
    if recorded is None:
        return []
    if not isinstance(recorded, dict) or "sha256" not in recorded:
        return ["its 'profile' field has no sha256"]
    if recorded["sha256"] != profile.sha256:
        return [f"it was made for profile {recorded.get('name', '?')!r} "
                f"(sha256 {str(recorded['sha256'])[:12]}...), the loaded profile is "
                f"{profile.name!r} (sha256 {profile.sha256[:12]}...) from {profile.source}"]
    return []


def _close(a: float | None, b: float | None) -> bool:
    if a is None or b is None:
        return a is b
    return math.isclose(a, b, rel_tol=_REL_TOL, abs_tol=1e-15)


def _limits_mismatch(plan_limits: HardwareLimits, profile: RobotProfile) -> list[str]:
    robot = profile.hardware_limits()
    diffs = []
    for name in ("max_pinches", "roll_step_rad", "feed_min_mm", "feed_max_mm",
                 "roll_travel_rad", "feed_step_mm"):
        a, b = getattr(plan_limits, name), getattr(robot, name)
        if not _close(a, b):
            diffs.append(f"{name} {a!r} vs {b!r}")
    if diffs:
        return [f"its hardware limits differ from profile {profile.name!r} "
                f"(plan vs profile: {', '.join(diffs)})"]
    return []


def _match_pinch_level(cal: Calibration, profile: RobotProfile) -> tuple[PinchLevel, str]:
    for level in profile.pinch_levels:
        same_theta = _close(cal.theta_per_pinch_rad, level.calibration.theta_per_pinch_rad)
        same_beta = cal.beta_deg is None or _close(cal.beta_deg, level.beta_deg)
        if same_theta and same_beta:
            return level, ""
    by_beta = [lv for lv in profile.pinch_levels
               if cal.beta_deg is not None and _close(cal.beta_deg, lv.beta_deg)]
    level = by_beta[0] if by_beta else profile.default_pinch_level
    have = ", ".join(f"beta {lv.beta_deg:g} deg -> {lv.calibration.theta_per_pinch_deg:.4f} deg"
                     for lv in profile.pinch_levels)
    beta = "" if cal.beta_deg is None else f" at beta {cal.beta_deg:g} deg"
    return level, (f"its calibration (theta* = {cal.theta_per_pinch_deg:.4f} deg per pinch"
                   f"{beta}) matches no pinch level of profile {profile.name!r} ({have})")

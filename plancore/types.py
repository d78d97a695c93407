"""Frozen, validated value types: the wire, its calibration, commands and hardware limits.

All lengths in mm, all angles in rad. Construction validates every field and raises
:class:`~plancore.InvalidValueError` naming the field, the value and the allowed range.
Each type converts to and from a plain dict (``to_dict`` / ``from_dict``) for JSON.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from ._errors import InvalidValueError, check_finite_scalar, check_int, fail

# lengths may exceed a nominal value by this much (mm) to absorb float round-off
LENGTH_TOLERANCE_MM = 1e-6


@dataclass(frozen=True)
class Wire:
    """A shapeable guidewire and how its tip is divided into segments.

    Parameters
    ----------
    tip_length_mm : float, mm
        Shapeable tip length (paper: 20 mm).
    diameter_mm : float, mm
        Wire outer diameter (paper: 0.64 mm).
    segment_length_mm : float, mm
        Nominal segment length l (paper: 2.0 mm).
    n_segments : int
        Number of segments n, with ``n * l <= tip_length_mm``.
    name : str
        Free-text product name.
    """

    tip_length_mm: float = 20.0
    diameter_mm: float = 0.64
    segment_length_mm: float = 2.0
    n_segments: int = 10
    name: str = "ARROW Marked Spring guidewire"

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "tip_length_mm",
            check_finite_scalar("wire.tip_length_mm", self.tip_length_mm, low=0, low_open=True),
        )
        object.__setattr__(
            self, "diameter_mm",
            check_finite_scalar("wire.diameter_mm", self.diameter_mm, low=0, high=5,
                                low_open=True),
        )
        object.__setattr__(
            self, "segment_length_mm",
            check_finite_scalar("wire.segment_length_mm", self.segment_length_mm, low=0,
                                high=self.tip_length_mm, low_open=True),
        )
        object.__setattr__(
            self, "n_segments", check_int("wire.n_segments", self.n_segments, low=1)
        )
        if self.n_segments * self.segment_length_mm > self.tip_length_mm + LENGTH_TOLERANCE_MM:
            raise fail(
                "wire.n_segments", self.n_segments,
                f"n * segment_length_mm <= tip_length_mm, i.e. n <= "
                f"{math.floor(self.tip_length_mm / self.segment_length_mm + 1e-9)}",
            )

    @property
    def shaped_length_mm(self) -> float:
        """n * l, mm."""
        return self.n_segments * self.segment_length_mm

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Wire:
        return cls(**_known_fields(cls, d, "wire"))


@dataclass(frozen=True)
class Calibration:
    """Bend per pinch of one wire at one servo setting.

    Parameters
    ----------
    theta_per_pinch_rad : float, rad, in (0, pi)
    theta_std_rad : float, rad, >= 0
        One-sigma uncertainty of ``theta_per_pinch_rad``.
    method : str
        How it was obtained: ``"chord"``, ``"chord-trials"``, ``"servo-curve"`` or
        ``"manual"``.
    beta_deg : float or None, servo degrees
        The Carriage servo setting the value belongs to, if known.
    details : dict
        Inputs of the method (chord, segment count, ...), for provenance.
    """

    theta_per_pinch_rad: float
    theta_std_rad: float = 0.0
    method: str = "manual"
    beta_deg: float | None = None
    details: dict[str, Any] = field(default_factory=dict, compare=False)

    METHODS = ("chord", "chord-trials", "servo-curve", "manual")

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "theta_per_pinch_rad",
            check_finite_scalar("calibration.theta_per_pinch_rad", self.theta_per_pinch_rad,
                                low=0, high=math.pi, low_open=True, high_open=True),
        )
        object.__setattr__(
            self, "theta_std_rad",
            check_finite_scalar("calibration.theta_std_rad", self.theta_std_rad, low=0),
        )
        if self.method not in self.METHODS:
            raise fail("calibration.method", self.method, f"one of {self.METHODS}")
        if self.beta_deg is not None:
            object.__setattr__(
                self, "beta_deg",
                check_finite_scalar("calibration.beta_deg", self.beta_deg, low=0, high=360),
            )
        object.__setattr__(self, "details", dict(self.details))

    @property
    def theta_per_pinch_deg(self) -> float:
        return math.degrees(self.theta_per_pinch_rad)

    @classmethod
    def from_degrees(cls, theta_deg: float, **kwargs: Any) -> Calibration:
        """Build from a bend per pinch given in degrees (an edge-of-system convenience)."""
        theta = check_finite_scalar("theta_deg", theta_deg, low=0, high=180, low_open=True,
                                    high_open=True)
        return cls(theta_per_pinch_rad=math.radians(theta), **kwargs)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["theta_per_pinch_deg"] = self.theta_per_pinch_deg
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Calibration:
        return cls(**_known_fields(cls, d, "calibration", extra_ok={"theta_per_pinch_deg"}))


@dataclass(frozen=True)
class HardwareLimits:
    """What the robot can execute; produced by a robot profile, consumed by the planner.

    Parameters
    ----------
    max_pinches : int
        Largest bend count M per segment.
    roll_step_rad : float, rad
        Nozzle roll resolution (stepper step / microsteps / gear ratio); 0 = continuous.
    feed_min_mm, feed_max_mm : float, mm
        Allowed segment feed range.
    roll_travel_rad : float or None, rad
        Total nozzle travel if the hardware limits it (cables), else None.
    feed_step_mm : float, mm
        Feed resolution of the linear stage (1 / steps per mm); 0 = continuous.
    """

    max_pinches: int = 4
    roll_step_rad: float = 0.0
    feed_min_mm: float = 0.5
    feed_max_mm: float = 5.0
    roll_travel_rad: float | None = None
    feed_step_mm: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "max_pinches", check_int("limits.max_pinches", self.max_pinches, low=1, high=50)
        )
        object.__setattr__(
            self, "roll_step_rad",
            check_finite_scalar("limits.roll_step_rad", self.roll_step_rad, low=0, high=math.pi),
        )
        object.__setattr__(
            self, "feed_min_mm",
            check_finite_scalar("limits.feed_min_mm", self.feed_min_mm, low=0, low_open=True),
        )
        object.__setattr__(
            self, "feed_max_mm",
            check_finite_scalar("limits.feed_max_mm", self.feed_max_mm, low=self.feed_min_mm),
        )
        object.__setattr__(
            self, "feed_step_mm",
            check_finite_scalar("limits.feed_step_mm", self.feed_step_mm, low=0,
                                high=self.feed_min_mm),
        )
        if self.roll_travel_rad is not None:
            object.__setattr__(
                self, "roll_travel_rad",
                check_finite_scalar("limits.roll_travel_rad", self.roll_travel_rad,
                                    low=2 * math.pi),
            )

    def quantize_roll(self, roll_rad: np.ndarray | float) -> np.ndarray:
        """Nearest roll on the hardware grid, rad (identity when ``roll_step_rad == 0``)."""
        roll = np.asarray(roll_rad, dtype=float)
        if self.roll_step_rad == 0:
            return roll.copy()
        return np.round(roll / self.roll_step_rad) * self.roll_step_rad

    def feed_on_grid(self, feed_mm: float) -> float:
        """The largest feed on the stage's grid not above ``feed_mm`` (mm)."""
        if self.feed_step_mm == 0:
            return float(feed_mm)
        return math.floor(feed_mm / self.feed_step_mm + 1e-9) * self.feed_step_mm

    def feed_nearest_grid(self, feed_mm: float) -> float:
        """The feed on the stage's grid nearest to ``feed_mm`` (mm); halves round up."""
        if self.feed_step_mm == 0:
            return float(feed_mm)
        return math.floor(feed_mm / self.feed_step_mm + 0.5) * self.feed_step_mm

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> HardwareLimits:
        return cls(**_known_fields(cls, d, "limits"))


@dataclass(frozen=True)
class CommandSequence:
    """The robot's command sequence {phi_k, m_k, delta_k}, k = 1..n (segment 1 first).

    Parameters
    ----------
    rolls_rad : tuple of n floats, rad
        Absolute nozzle rolls phi_k in the wire's material frame.
    counts : tuple of n ints >= 0
        Bend counts m_k (pinches at the calibrated setting).
    feeds_mm : tuple of n floats > 0, mm
        Segment lengths delta_k.
    """

    rolls_rad: tuple[float, ...]
    counts: tuple[int, ...]
    feeds_mm: tuple[float, ...]

    def __post_init__(self) -> None:
        rolls = _float_tuple("commands.rolls_rad", self.rolls_rad)
        n = len(rolls)
        if n < 1:
            raise fail("commands.rolls_rad", self.rolls_rad, "at least one segment")
        counts = tuple(
            check_int(f"commands.counts[{i}]", c, low=0) for i, c in enumerate(self.counts)
        )
        feeds = tuple(
            check_finite_scalar(f"commands.feeds_mm[{i}]", f, low=0, low_open=True)
            for i, f in enumerate(self.feeds_mm)
        )
        if len(counts) != n or len(feeds) != n:
            raise InvalidValueError(
                f"commands: rolls_rad, counts and feeds_mm must have equal lengths, got "
                f"{n}, {len(counts)}, {len(feeds)}"
            )
        object.__setattr__(self, "rolls_rad", rolls)
        object.__setattr__(self, "counts", counts)
        object.__setattr__(self, "feeds_mm", feeds)

    @classmethod
    def uniform(cls, rolls_rad: Any, counts: Any, segment_length_mm: float) -> CommandSequence:
        """Commands with every feed equal to ``segment_length_mm``."""
        rolls = tuple(float(r) for r in np.asarray(rolls_rad, dtype=float).reshape(-1))
        return cls(rolls, tuple(int(c) for c in np.asarray(counts).reshape(-1)),
                   (float(segment_length_mm),) * len(rolls))

    @property
    def n(self) -> int:
        return len(self.rolls_rad)

    @property
    def rolls_deg(self) -> tuple[float, ...]:
        return tuple(math.degrees(r) for r in self.rolls_rad)

    def bend_angles(self, calibration: Calibration) -> np.ndarray:
        """theta_k = m_k theta_star, (n,) rad."""
        return np.asarray(self.counts, dtype=float) * calibration.theta_per_pinch_rad

    def check_limits(self, limits: HardwareLimits) -> None:
        """Raise InvalidValueError if any count or feed is outside ``limits``."""
        for i, c in enumerate(self.counts):
            if c > limits.max_pinches:
                raise fail(f"commands.counts[{i}] (segment {i + 1})", c,
                           f"0..{limits.max_pinches} pinches (limits.max_pinches)")
        tol = LENGTH_TOLERANCE_MM
        for i, f in enumerate(self.feeds_mm):
            if not limits.feed_min_mm - tol <= f <= limits.feed_max_mm + tol:
                raise fail(f"commands.feeds_mm[{i}] (segment {i + 1})", f,
                           f"[{limits.feed_min_mm}, {limits.feed_max_mm}] mm")

    def to_dict(self) -> dict[str, Any]:
        return {
            "rolls_rad": list(self.rolls_rad),
            "rolls_deg": list(self.rolls_deg),
            "counts": list(self.counts),
            "feeds_mm": list(self.feeds_mm),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> CommandSequence:
        if not isinstance(d, dict):
            raise InvalidValueError(f"commands: expected a JSON object, got {type(d).__name__}")
        missing = {"rolls_rad", "counts", "feeds_mm"} - set(d)
        if missing:
            raise InvalidValueError(f"commands: missing field(s) {sorted(missing)}")
        for key in ("rolls_rad", "counts", "feeds_mm"):
            if not isinstance(d[key], list | tuple):
                raise InvalidValueError(f"commands.{key}: expected a JSON array of numbers, "
                                        f"got {type(d[key]).__name__}")
        return cls(tuple(d["rolls_rad"]), tuple(d["counts"]), tuple(d["feeds_mm"]))


def _float_tuple(field_name: str, values: Any) -> tuple[float, ...]:
    if isinstance(values, (str, bytes)) or any(
            isinstance(v, (str, bytes, bool)) for v in np.ravel(np.asarray(values, dtype=object))):
        raise fail(field_name, values, "a sequence of finite numbers (not text)")
    try:
        seq = list(np.asarray(values, dtype=float).reshape(-1))
    except (TypeError, ValueError):
        raise fail(field_name, values, "a sequence of finite numbers") from None
    return tuple(
        check_finite_scalar(f"{field_name}[{i}]", v) for i, v in enumerate(seq)
    )


def _known_fields(cls: type, d: dict[str, Any], name: str,
                  extra_ok: set[str] | None = None) -> dict[str, Any]:
    if not isinstance(d, dict):
        raise InvalidValueError(f"{name}: expected a JSON object, got {type(d).__name__}")
    allowed = set(cls.__dataclass_fields__)
    unknown = set(d) - allowed - (extra_ok or set())
    if unknown:
        raise InvalidValueError(f"{name}: unknown field(s) {sorted(unknown)}; "
                                f"allowed: {sorted(allowed)}")
    return {k: v for k, v in d.items() if k in allowed}

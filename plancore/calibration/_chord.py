"""The paper's chord equation (section "Model Tuning") and its uncertainty.

``l sin(n theta / 2) / sin(theta / 2) - C_bar = 0`` on ``0 < theta < 2 pi / n``: the
end-to-end chord of n straight segments of length l, each turned by theta in one plane.
The left side falls monotonically from n l (theta -> 0) to 0 (theta = 2 pi / n), so the
root is unique there; it is bracketed and found by bisection to 1e-15 rad (about 50
halvings, no solver library to import).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._errors import InvalidValueError, check_finite_scalar, check_int, fail
from ..types import Calibration


def polygon_chord(theta: float | np.ndarray, n: int, segment_length_mm: float) -> np.ndarray:
    """Chord of n segments of length l, each turned by theta (rad) in one plane, mm."""
    theta = np.asarray(theta, dtype=float)
    half = theta / 2
    with np.errstate(invalid="ignore", divide="ignore"):
        c = segment_length_mm * np.sin(n * half) / np.sin(half)
    return np.where(np.abs(half) < 1e-12, n * segment_length_mm, c)


def _check_chord_inputs(chord_mm: float, n: int, segment_length_mm: float,
                        name: str = "chord_mm") -> tuple:
    n = check_int("segments (n)", n, low=2)
    # a wire segment is millimetres long: 1e300 mm is a typo, and overflows the equation
    l = check_finite_scalar("segment_length_mm", segment_length_mm, low=0, high=1000.0,
                            low_open=True)
    domain = (f"0 < chord < n * l = {n * l:g} mm (open interval: a straight wire or a closed "
              "loop has no unique bend)")
    try:
        c = check_finite_scalar(name, chord_mm)
    except InvalidValueError:
        raise fail(name, chord_mm, domain) from None
    if not 0 < c < n * l:
        raise fail(name, c, domain)
    if c < 1e-6 * n * l:  # below float resolution of the equation: no measurable chord
        raise fail(name, c, f"a measurable chord, at least {1e-6 * n * l:.3g} mm "
                            f"(1e-6 of n * l = {n * l:g} mm)")
    return c, n, l


# bisection stops when the bracket is narrower than this (rad)
_XTOL, _RTOL = 1e-15, 1e-14


def solve_chord(chord_mm: float, n: int, segment_length_mm: float) -> float:
    """theta_star (rad) with ``polygon_chord(theta_star, n, l) == chord_mm``.

    Parameters
    ----------
    chord_mm : float, mm, in (0, n l)
    n : int, >= 2
    segment_length_mm : float, mm, > 0

    Raises
    ------
    InvalidValueError
        Outside the validity domain.
    """
    c, n, l = _check_chord_inputs(chord_mm, n, segment_length_mm)
    upper = 2 * math.pi / n

    def residual(theta: float) -> float:
        return float(polygon_chord(theta, n, l)) - c

    lo, hi = 0.0, upper
    f_lo, f_hi = residual(lo), residual(hi)
    if f_lo == 0.0:
        return lo
    if f_hi == 0.0:
        return hi
    if (f_lo > 0) == (f_hi > 0):  # no sign change: the chord cannot be resolved in floats
        raise fail("chord_mm", c, f"a chord the equation can resolve for n = {n}, l = {l:g} mm")
    while hi - lo > _XTOL + _RTOL * hi:
        mid = 0.5 * (lo + hi)
        f_mid = residual(mid)
        if f_mid == 0.0:
            return mid
        if (f_mid > 0) == (f_lo > 0):
            lo, f_lo = mid, f_mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


@dataclass(frozen=True)
class ChordCalibration:
    """Result of a chord calibration.

    Attributes
    ----------
    theta_rad : float, rad
        theta_star at the (mean) chord.
    theta_low_rad, theta_high_rad : float, rad
        The interval that the chord's spread maps to (the larger chord gives the
        smaller angle, so ``theta_low`` comes from ``chord + spread``).
    interval_kind : str
        ``"chord +/- sigma"`` or ``"95% CI of the mean (Student t)"`` or ``"none"``.
    chord_mm, chord_std_mm : float, mm
    n_segments : int
    segment_length_mm : float, mm
    n_trials : int
    chord_ci_mm : tuple or None, mm
        The chord interval used for the 95% CI, if computed.
    """

    theta_rad: float
    theta_low_rad: float
    theta_high_rad: float
    interval_kind: str
    chord_mm: float
    chord_std_mm: float
    n_segments: int
    segment_length_mm: float
    n_trials: int = 1
    chord_ci_mm: tuple[float, float] | None = None
    sigma_interval_rad: tuple[float, float] | None = None

    @property
    def theta_deg(self) -> float:
        return math.degrees(self.theta_rad)

    def to_calibration(self, beta_deg: float | None = None) -> Calibration:
        """The plain value the planner uses; the std is half the interval width."""
        std = 0.5 * (self.theta_high_rad - self.theta_low_rad)
        return Calibration(
            theta_per_pinch_rad=self.theta_rad, theta_std_rad=max(std, 0.0),
            method="chord-trials" if self.n_trials > 1 else "chord", beta_deg=beta_deg,
            details={"chord_mm": self.chord_mm, "chord_std_mm": self.chord_std_mm,
                     "n_segments": self.n_segments,
                     "segment_length_mm": self.segment_length_mm,
                     "n_trials": self.n_trials, "interval": self.interval_kind},
        )

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {
            "theta_star_deg": self.theta_deg,
            "theta_star_rad": self.theta_rad,
            "interval_deg": [math.degrees(self.theta_low_rad), math.degrees(self.theta_high_rad)],
            "interval_kind": self.interval_kind,
            "chord_mm": self.chord_mm,
            "chord_std_mm": self.chord_std_mm,
            "n_segments": self.n_segments,
            "segment_length_mm": self.segment_length_mm,
            "n_trials": self.n_trials,
        }
        if self.chord_ci_mm is not None:
            d["chord_ci95_mm"] = list(self.chord_ci_mm)
        if self.sigma_interval_rad is not None:
            d["sigma_interval_deg"] = [math.degrees(a) for a in self.sigma_interval_rad]
        return d


def _interval(c_low: float, c_high: float, n: int, l: float) -> tuple[float, float]:
    """theta interval for a chord interval, each end clipped into the open domain."""
    eps = 1e-9 * n * l
    lo = solve_chord(min(c_high, n * l - eps), n, l)
    hi = solve_chord(max(c_low, eps), n, l)
    return lo, hi


def calibrate_from_chord(chord_mm: float, n: int, segment_length_mm: float,
                         chord_std_mm: float = 0.0) -> ChordCalibration:
    """theta_star at ``chord_mm`` and the interval that chord -/+ sigma maps to."""
    c, n, l = _check_chord_inputs(chord_mm, n, segment_length_mm)
    # a spread as large as the whole arc n l is not a measurement of one chord
    sd = check_finite_scalar("chord_std_mm", chord_std_mm, low=0, high=n * l)
    theta = solve_chord(c, n, l)
    if sd == 0:
        return ChordCalibration(theta, theta, theta, "none", c, 0.0, n, l)
    lo, hi = _interval(c - sd, c + sd, n, l)
    kind = "chord +/- sigma" + _clip_note(c - sd, c + sd, n, l)
    return ChordCalibration(theta, lo, hi, kind, c, sd, n, l, sigma_interval_rad=(lo, hi))


def _clip_note(c_low: float, c_high: float, n: int, l: float) -> str:
    """Say so when the chord interval leaves the equation's domain (0, n l)."""
    notes = []
    if c_high >= n * l:
        notes.append(f"chord + spread = {c_high:.3g} mm >= n l = {n * l:g} mm")
    if c_low <= 0:
        notes.append(f"chord - spread = {c_low:.3g} mm <= 0")
    return f"; clipped at the domain edge: {', '.join(notes)}" if notes else ""


def calibrate_from_trials(chords_mm: Any, n: int, segment_length_mm: float,
                          confidence: float = 0.95) -> ChordCalibration:
    """The paper's procedure: solve at the mean of the trial chords.

    Also reports the theta interval of the ``confidence`` CI of the mean chord
    (Student t with N - 1 degrees of freedom) as the main interval, and the chord
    -/+ sample-sigma interval beside it.
    """
    chords = np.asarray(chords_mm, dtype=float).reshape(-1)
    if chords.size < 2:
        raise InvalidValueError(f"chords_mm: need at least 2 trials for a spread, "
                                f"got {chords.size}")
    if not np.all(np.isfinite(chords)):
        raise InvalidValueError("chords_mm: every trial chord must be a finite number")
    check_finite_scalar("confidence", confidence, low=0, high=1, low_open=True, high_open=True)
    for i, trial in enumerate(chords):  # each trial first: a typo must not become the mean
        _check_chord_inputs(trial, n, segment_length_mm, name=f"chords_mm[{i}]")
    mean, sd = float(chords.mean()), float(chords.std(ddof=1))
    c, n, l = _check_chord_inputs(mean, n, segment_length_mm)
    from scipy import stats  # noqa: PLC0415 - scipy.stats is slow to import

    half = float(stats.t.ppf(0.5 + confidence / 2, df=chords.size - 1)) * sd / math.sqrt(
        chords.size)
    theta = solve_chord(c, n, l)
    lo, hi = _interval(c - half, c + half, n, l)
    sig = _interval(c - sd, c + sd, n, l) if sd > 0 else (theta, theta)
    kind = f"{confidence:.0%} CI of the mean (Student t)" + _clip_note(c - half, c + half, n, l)
    return ChordCalibration(theta, lo, hi, kind,
                            c, sd, n, l, n_trials=int(chords.size),
                            chord_ci_mm=(c - half, c + half), sigma_interval_rad=sig)

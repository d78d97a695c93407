"""Wire-to-wire spread of the bend per pinch, fixed by the paper's calibration chord.

The paper measured the calibration arc's chord on three fresh wires: 18.7 +/- 0.21 mm.
We read 0.21 mm as the sample standard deviation (ddof = 1) of the three chords, the
usual meaning of "mean +/- sd" (the paper does not say; if it were the standard error
of the mean, the wire spread would be sqrt(3) times larger). To first order a wire whose
bend per pinch is theta has chord C(theta) = l sin(n theta / 2) / sin(theta / 2), so

    sigma_theta = |d theta / d C| * sigma_C = sigma_C / |C'(theta_star)|,

    C'(theta) = l [ (n/2) cos(n theta/2) sin(theta/2) - (1/2) sin(n theta/2) cos(theta/2) ]
                / sin^2(theta/2).

With three wires the sample sd has 2 degrees of freedom: the chi-square interval of
sigma is wide (about 0.52 to 6.3 times the estimate at 95 %), which is reported beside it.
The chord's spread also contains the pinch-to-pinch scatter of each wire's ten pinches;
reading all of it as wire-to-wire spread (as done here) is an upper bound for that part.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from .._errors import check_finite_scalar, check_int
from ..calibration import solve_chord
from ._reference import (
    PAPER_CHORD_MM,
    PAPER_CHORD_SD_MM,
    PAPER_CHORD_TRIALS,
    PAPER_N_SEGMENTS,
    PAPER_SEGMENT_LENGTH_MM,
)


def chord_derivative(theta_rad: float, n: int, segment_length_mm: float) -> float:
    """dC/dtheta of the polygon chord at ``theta_rad``, mm per rad (negative on the domain)."""
    h = theta_rad / 2
    s, c = math.sin(h), math.cos(h)
    return segment_length_mm * (0.5 * n * math.cos(n * h) * s - 0.5 * math.sin(n * h) * c) / (
        s * s)


@dataclass(frozen=True)
class WireSigma:
    """The chord-implied wire-to-wire sigma of the bend per pinch.

    Attributes
    ----------
    theta_rad : float, rad, chord root at the mean chord
    dtheta_dchord_rad_per_mm : float, rad/mm
    sigma_rad : float, rad, ``|dtheta/dC| * chord_sd_mm``
    sigma_ci95_rad : (float, float), rad, chi-square 95 % interval (n_trials - 1 dof)
    chord_mm, chord_sd_mm : float, mm
    n_trials, n_segments : int
    segment_length_mm : float, mm
    """

    theta_rad: float
    dtheta_dchord_rad_per_mm: float
    sigma_rad: float
    sigma_ci95_rad: tuple[float, float]
    chord_mm: float
    chord_sd_mm: float
    n_trials: int
    n_segments: int
    segment_length_mm: float

    def to_dict(self) -> dict[str, Any]:
        return {
            "theta_star_deg": math.degrees(self.theta_rad),
            "dtheta_dchord_deg_per_mm": math.degrees(self.dtheta_dchord_rad_per_mm),
            "sigma_rad": self.sigma_rad,
            "sigma_deg": math.degrees(self.sigma_rad),
            "sigma_ci95_deg": [math.degrees(v) for v in self.sigma_ci95_rad],
            "chord_mm": self.chord_mm,
            "chord_sd_mm": self.chord_sd_mm,
            "chord_sd_reading": "sample standard deviation (ddof=1) over the trials",
            "n_trials": self.n_trials,
            "n_segments": self.n_segments,
            "segment_length_mm": self.segment_length_mm,
        }


def chord_implied_wire_sigma(chord_mm: float = PAPER_CHORD_MM,
                             chord_sd_mm: float = PAPER_CHORD_SD_MM, *,
                             n_trials: int = PAPER_CHORD_TRIALS,
                             n: int = PAPER_N_SEGMENTS,
                             segment_length_mm: float = PAPER_SEGMENT_LENGTH_MM) -> WireSigma:
    """sigma of theta per wire from the chord's spread (defaults: the paper's figures)."""
    sd = check_finite_scalar("chord_sd_mm", chord_sd_mm, low=0)
    trials = check_int("n_trials", n_trials, low=2)
    theta = solve_chord(chord_mm, n, segment_length_mm)  # validates chord, n, l
    slope = 1.0 / chord_derivative(theta, n, segment_length_mm)
    sigma = abs(slope) * sd
    dof = trials - 1
    from scipy import stats  # noqa: PLC0415 - scipy on first use, not at import

    lo = sigma * math.sqrt(dof / stats.chi2.ppf(0.975, dof))
    hi = sigma * math.sqrt(dof / stats.chi2.ppf(0.025, dof))
    return WireSigma(theta, slope, sigma, (lo, hi), float(chord_mm), sd, trials, int(n),
                     float(segment_length_mm))

"""What the wire will do: Monte Carlo of a plan's open-loop execution under the noise model.

A plan's RMS is the model's fit to the target. The executed wire differs: each wire bends
a little more or less per pinch, each pinch scatters, each roll and feed has its error
(:class:`plancore.execution.ExecutionNoise`). Here N wires are executed at once with the
vectorised chain of :func:`plancore.execution.execute_batch` (the same model as
:func:`plancore.execution.execute`, checked against it), from standard-normal draws
made once (:func:`standard_draws`), so that several plans of the same run can be compared
on the same wires (common random numbers).

Per wire: the joint errors against the plan's target (RMS, max, tip) and, with a lumen,
the clearance (wall distance - wire radius) along the whole wire, every
:data:`MC_SPACING_MM` of every straight segment (:func:`plancore.planner._lumen.along_wire`,
the plan's own clearance profile at a coarser spacing: between samples 0.25 mm apart a
straight chord in a vessel of radius >= 1 mm dips by at most ~0.01 mm). The wire touches
the wall where its clearance is < 0. Units mm and rad; percentages only in text.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._errors import InvalidValueError, check_int
from ..execution import ExecutionNoise, StandardDraws, execute_batch
from ..planner import Alignment, Lumen
from ..planner._constrained import joint_arc_lengths
from ..planner._lumen import along_wire
from ..types import CommandSequence

#: Monte Carlo wires per plan by default
DEFAULT_SAMPLES = 200
#: spacing of the clearance samples along each executed wire, mm
MC_SPACING_MM = 0.4
#: the executed wire touches the wall below this clearance, mm
CONTACT_CLEARANCE_MM = 0.0
#: the most wires one Monte Carlo run may draw
MAX_SAMPLES = 100_000
# z of the two-sided 95 % Wilson interval
_Z95 = 1.959963984540054


def standard_draws(n: int, max_pinches: int, samples: int,
                   rng: np.random.Generator) -> StandardDraws:
    """Standard normals for ``samples`` wires of any n-segment plan with counts <= M.

    The same draws serve every plan of the run (common random numbers): a plan with
    fewer pinches uses the first ones of each segment.

    Parameters
    ----------
    n : int, segments
    max_pinches : int, M
    samples : int, wires
    rng : numpy.random.Generator

    Returns
    -------
    StandardDraws (no camera noise: zeros)
    """
    samples = check_samples(samples)
    m = max(int(max_pinches), 1)
    return StandardDraws(rng.standard_normal(samples), rng.standard_normal((samples, n, m)),
                         rng.standard_normal((samples, n)), rng.standard_normal((samples, n)),
                         np.zeros((samples, n, 3)))


def check_samples(samples: Any) -> int:
    """Monte Carlo wires as an int in [1, MAX_SAMPLES]."""
    return check_int("samples (Monte Carlo wires)", samples, low=1, high=MAX_SAMPLES)


def lumen_in_plan_frame(lumen: Lumen, alignment: Alignment) -> Lumen:
    """The lumen (in the plan's input frame) moved into the plan frame."""
    rot = np.asarray(alignment.rotation, dtype=float)
    origin = -rot.T @ np.asarray(alignment.translation_mm, dtype=float)
    return lumen.transformed(rot, origin)


def _quantile(x: np.ndarray, q: float) -> float:
    return float(np.quantile(x, q))


def wilson_interval(hits: int, total: int) -> tuple[float, float]:
    """Two-sided 95 % Wilson score interval of a binomial proportion."""
    if total <= 0:
        raise InvalidValueError("wilson_interval: total must be >= 1")
    p = hits / total
    z2 = _Z95 * _Z95
    centre = (p + z2 / (2 * total)) / (1 + z2 / total)
    half = _Z95 * math.sqrt(p * (1 - p) / total + z2 / (4 * total * total)) / (1 + z2 / total)
    lo = 0.0 if hits == 0 else max(0.0, centre - half)
    hi = 1.0 if hits == total else min(1.0, centre + half)
    return lo, hi


@dataclass(frozen=True)
class ExecutedStats:
    """Monte Carlo of one plan's execution.

    Attributes
    ----------
    rms_mm : (N,) float, mm, RMS joint error of each executed wire (base left out)
    max_mm : (N,) float, mm, largest joint error of each wire
    tip_mm : (N,) float, mm, tip (p_1) error of each wire
    min_clearance_mm : (N,) float, mm, or None: smallest clearance along each wire
    clearance_s_mm : (m,) float, mm, or None: arc length of the clearance samples
    clearance_p5_mm : (m,) float, mm, or None: 5th percentile over wires at each sample
    required_clearance_mm : float, mm, or None: the plan's clearance margin
    """

    rms_mm: np.ndarray
    max_mm: np.ndarray
    tip_mm: np.ndarray
    min_clearance_mm: np.ndarray | None = None
    clearance_s_mm: np.ndarray | None = None
    clearance_p5_mm: np.ndarray | None = None
    required_clearance_mm: float | None = None

    @property
    def samples(self) -> int:
        return int(self.rms_mm.size)

    @property
    def rms_mean_mm(self) -> float:
        return float(np.mean(self.rms_mm))

    @property
    def rms_p95_mm(self) -> float:
        return _quantile(self.rms_mm, 0.95)

    @property
    def has_lumen(self) -> bool:
        return self.min_clearance_mm is not None

    @property
    def min_clearance_p5_mm(self) -> float:
        """5th percentile over wires of the smallest clearance along the wire, mm."""
        return _quantile(self._clear(), 0.05)

    @property
    def contacts(self) -> int:
        """Wires that touch the wall (clearance < 0 somewhere)."""
        return int(np.count_nonzero(self._clear() < CONTACT_CLEARANCE_MM))

    @property
    def contact_probability(self) -> float:
        return self.contacts / self.samples

    @property
    def shortfall_mm(self) -> float:
        """How far the 5th-percentile clearance falls short of the margin (0: keeps it)."""
        if not self.has_lumen:
            return 0.0
        return max(0.0, float(self.required_clearance_mm or 0.0) - self.min_clearance_p5_mm)

    def _clear(self) -> np.ndarray:
        if self.min_clearance_mm is None:
            raise InvalidValueError("executed stats: no lumen was given, so no clearance")
        return self.min_clearance_mm

    def to_dict(self, *, profile: bool = True) -> dict[str, Any]:
        """Plain JSON: means, percentiles, contact probability with its 95 % interval."""
        out: dict[str, Any] = {
            "samples": self.samples,
            "rms_mean_mm": self.rms_mean_mm, "rms_p95_mm": self.rms_p95_mm,
            "rms_median_mm": _quantile(self.rms_mm, 0.5),
            "max_error_mean_mm": float(np.mean(self.max_mm)),
            "max_error_p95_mm": _quantile(self.max_mm, 0.95),
            "tip_error_mean_mm": float(np.mean(self.tip_mm)),
        }
        if self.has_lumen:
            lo, hi = wilson_interval(self.contacts, self.samples)
            out.update({
                "min_clearance_p5_mm": self.min_clearance_p5_mm,
                "min_clearance_median_mm": _quantile(self._clear(), 0.5),
                "contact_probability": self.contact_probability,
                "contact_probability_ci95": [lo, hi],
                "required_clearance_mm": self.required_clearance_mm,
                "keeps_margin_p5": self.shortfall_mm == 0.0,
            })
            if profile and self.clearance_s_mm is not None:
                out["clearance_p5_along_wire"] = {
                    "spacing_mm": MC_SPACING_MM,
                    "s_mm": np.round(self.clearance_s_mm, 4).tolist(),
                    "clearance_mm": np.round(self.clearance_p5_mm, 4).tolist()}
        return out


def simulate_executed(commands: CommandSequence, theta_per_pinch_rad: float,
                      noise: ExecutionNoise, draws: StandardDraws,
                      target_plan_mm: np.ndarray, *, lumen_plan: Lumen | None = None
                      ) -> ExecutedStats:
    """Execute ``commands`` on the drawn wires and score them.

    Parameters
    ----------
    commands : the plan (segment 1 first; rolls in the plan frame)
    theta_per_pinch_rad : float, rad, the calibration's bend per pinch (the wires' mean)
    noise : ExecutionNoise
    draws : StandardDraws for N wires (:func:`standard_draws`)
    target_plan_mm : (n+1, 3) float, mm, the plan's target in its plan frame, base first
    lumen_plan : Lumen in the plan frame, optional (clearance statistics)

    Returns
    -------
    ExecutedStats
    """
    target = np.asarray(target_plan_mm, dtype=float)
    pts = execute_batch(commands, theta_per_pinch_rad, noise, draws)  # (N, n+1, 3)
    err = np.linalg.norm(pts[:, 1:] - target[None, 1:], axis=2)  # (N, n), base to tip
    rms = np.sqrt(np.mean(err ** 2, axis=1))
    if lumen_plan is None:
        return ExecutedStats(rms, err.max(axis=1), err[:, -1])
    feeds = np.asarray(commands.feeds_mm, dtype=float)
    a, chord, frac = along_wire(feeds[::-1], MC_SPACING_MM)  # base-first chords
    samples = np.einsum("mj,njk->nmk", a, pts)  # (N, m, 3)
    clear = lumen_plan.wall_clearance(samples.reshape(-1, 3)).reshape(samples.shape[:2])
    s_joint = joint_arc_lengths(feeds)
    s = s_joint[chord] + frac * (s_joint[chord + 1] - s_joint[chord])
    return ExecutedStats(rms, err.max(axis=1), err[:, -1], clear.min(axis=1), s,
                         np.quantile(clear, 0.05, axis=0), lumen_plan.margin_mm)

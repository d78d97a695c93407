"""Tip length, segment count and segment length: two give the third; or the planner
picks the segment count.

``resolve_segments`` turns what a user gave (any of tip length T, count n, length l)
into one consistent layout, with the defaults filling what is left:

- T and n: l = T / n;  T and l: n = ceil(T / l - 0.05) (feeds T / n);  n and l: T = n l;
- all three: they must agree (n l = T);
- one or none: the missing ones from the defaults (the profile's tip length, the
  nominal segment length), T kept when given.

With ``n = "auto"`` the count is left to :func:`choose_segments`: it plans every count
in a range and keeps the smallest whose RMS is within ``AUTO_RTOL`` (5 %) plus
``AUTO_ATOL_MM`` (0.01 mm) of the best one (plans that keep the lumen clearance first):
fewer bends are faster to shape and more repeatable.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from .._errors import InvalidValueError, check_finite_scalar, check_int
from ..types import LENGTH_TOLERANCE_MM, HardwareLimits
from ._target import SEGMENT_COUNT_TOLERANCE

AUTO_RTOL = 0.05
AUTO_ATOL_MM = 0.01
# automatic counts: from the fewest the feed range allows up to this many more than the
# nominal segment length gives, and at most AUTO_SPAN counts in all
AUTO_ABOVE_NOMINAL = 2
AUTO_SPAN = 7


@dataclass(frozen=True)
class SegmentLayout:
    """A consistent tip layout.

    Attributes
    ----------
    tip_length_mm : float, mm
    n_segments : int or None (None: the planner picks it, see ``candidates``)
    segment_length_mm : float, mm, nominal l (T / n when n is known)
    candidates : tuple of int, the counts an automatic choice tries
    """

    tip_length_mm: float
    n_segments: int | None
    segment_length_mm: float
    candidates: tuple[int, ...] = ()

    @property
    def auto(self) -> bool:
        return self.n_segments is None

    def to_dict(self) -> dict[str, Any]:
        return {"tip_length_mm": self.tip_length_mm, "n_segments": self.n_segments,
                "segment_length_mm": self.segment_length_mm,
                "candidates": list(self.candidates)}


def _count_for(tip: float, length: float) -> int:
    return max(1, math.ceil(tip / length - SEGMENT_COUNT_TOLERANCE))


def resolve_segments(*, tip_length_mm: float | None = None,
                     segments: int | str | None = None,
                     segment_length_mm: float | None = None,
                     default_tip_mm: float = 20.0, default_segment_mm: float = 2.0,
                     limits: HardwareLimits | None = None) -> SegmentLayout:
    """Resolve tip length, segment count and segment length (see the module docstring).

    Parameters
    ----------
    tip_length_mm, segment_length_mm : float, mm, or None
    segments : int, "auto" or None
    default_tip_mm, default_segment_mm : float, mm, used for what is left free
    limits : HardwareLimits, optional; the feed T / n must lie in its feed range

    Raises
    ------
    InvalidValueError
        Inconsistent or impossible values; the message names the fix.
    """
    lim = HardwareLimits() if limits is None else limits
    tip = None if tip_length_mm is None else check_finite_scalar(
        "--tip-length (mm)", tip_length_mm, low=0, low_open=True)
    seg = None if segment_length_mm is None else check_finite_scalar(
        "--segment-length (mm)", segment_length_mm, low=0, low_open=True)
    auto = isinstance(segments, str)
    if auto and segments != "auto":
        raise InvalidValueError(f"--segments {segments!r} is invalid; allowed: a whole "
                                "number >= 1, or auto")
    n = None if (segments is None or auto) else check_int("--segments", segments, low=1)
    if auto:
        if seg is not None:
            raise InvalidValueError("--segments auto picks the segment count: leave "
                                    "--segment-length out (the feeds follow from the count)")
        t = default_tip_mm if tip is None else tip
        lo = max(2, math.ceil(t / lim.feed_max_mm - 1e-9))
        hi = min(math.floor(t / lim.feed_min_mm + 1e-9),
                 _count_for(t, default_segment_mm) + AUTO_ABOVE_NOMINAL)
        if hi < lo:
            raise InvalidValueError(f"--segments auto: no segment count fits a {t:g} mm tip "
                                    f"with feeds in [{lim.feed_min_mm:g}, "
                                    f"{lim.feed_max_mm:g}] mm; change --tip-length")
        cands = tuple(range(max(lo, hi - AUTO_SPAN + 1), hi + 1))
        return SegmentLayout(t, None, t / cands[-1], cands)
    if tip is not None and n is not None and seg is not None:
        if abs(n * seg - tip) > 1e-6 * max(1.0, tip):
            raise InvalidValueError(
                f"--tip-length {tip:g}, --segments {n} and --segment-length {seg:g} disagree "
                f"({n} x {seg:g} = {n * seg:g} mm); give two of them, the third follows")
        t, count = tip, n
    elif n is not None and seg is not None:
        t, count = n * seg, n
    elif tip is not None and n is not None:
        t, count = tip, n
    else:
        t = default_tip_mm if tip is None else tip
        length = default_segment_mm if seg is None else seg
        if n is not None:
            count = n
        else:
            if length > t + LENGTH_TOLERANCE_MM:
                raise InvalidValueError(f"--segment-length {length:g} mm is longer than the "
                                        f"{t:g} mm tip; shorten it or give --segments")
            count = _count_for(t, length)
    feed = t / count
    if not lim.feed_min_mm - LENGTH_TOLERANCE_MM <= feed <= lim.feed_max_mm + LENGTH_TOLERANCE_MM:
        lo = max(1, math.ceil(t / lim.feed_max_mm - 1e-9))
        hi = max(lo, math.floor(t / lim.feed_min_mm + 1e-9))
        raise InvalidValueError(
            f"{count} segment(s) on a {t:g} mm tip need feeds of {feed:.4g} mm, outside the "
            f"profile's feed range [{lim.feed_min_mm:g}, {lim.feed_max_mm:g}] mm; use "
            f"--segments {lo}..{hi} for this tip length")
    return SegmentLayout(t, count, feed, (count,))


def choose_segments(plan_for: Callable[[int], Any], candidates: tuple[int, ...], *,
                    rtol: float = AUTO_RTOL, atol_mm: float = AUTO_ATOL_MM,
                    progress: Callable[[int], Any] | None = None
                    ) -> tuple[Any, list[dict[str, Any]]]:
    """Plan every candidate count; keep the smallest within tolerance of the best.

    Parameters
    ----------
    plan_for : callable, n -> PlanResult
    candidates : counts to try, increasing
    rtol, atol_mm : the tolerance: RMS <= best (1 + rtol) + atol_mm
    progress : callable, optional, called with 1 after each count

    Returns
    -------
    (PlanResult, rows): the chosen plan and one row per count (n, rms_mm, feasible,
    plan_time_s, chosen).
    """
    plans = []
    for n in candidates:
        plans.append((n, plan_for(n)))
        if progress is not None:
            progress(1)
    feasible = [(n, p) for n, p in plans if p.feasible]
    pool = feasible or plans
    best = min(p.rms_mm for _, p in pool)
    chosen_n, chosen = next((n, p) for n, p in pool
                            if p.rms_mm <= best * (1 + rtol) + atol_mm)
    rows = [{"n": n, "rms_mm": p.rms_mm, "feasible": p.feasible,
             "plan_time_s": p.wall_time_s, "chosen": n == chosen_n} for n, p in plans]
    return chosen, rows

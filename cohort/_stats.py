"""The study's statistics: intervals for rates, paired tests, the "as good" rule.

- :func:`wilson`: the Wilson score interval of a binomial rate (95 % by default);
- :func:`mcnemar_exact`: McNemar's exact test of paired binary outcomes (two-sided, the
  binomial test of the discordant pairs at 1/2);
- :func:`sign_test`: the exact sign test of paired differences (ties dropped);
- :func:`as_good`: the rule under which the best standard tip is "as good" as the planned
  one in a case: it enters the target at its chosen torque whenever the planned tip does,
  and its torque window is at most one roll step narrower;
- :func:`paired_rows`: the planned-vs-comparator table per group.

Plain functions of numbers and pandas frames; tested against hand-computed values.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import stats

Z95 = 1.959963984540054


def wilson(k: int, n: int, z: float = Z95) -> tuple[float, float, float]:
    """(rate, low, high) of ``k`` successes in ``n`` (Wilson score interval); NaNs for
    n = 0."""
    if n <= 0:
        return math.nan, math.nan, math.nan
    p = k / n
    z2 = z * z
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = z * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / (1 + z2 / n)
    # exactly 0 / 1 at the ends (the closed form, without rounding)
    lo = 0.0 if k == 0 else min(p, centre - half)
    hi = 1.0 if k == n else max(p, centre + half)
    return p, lo, hi


def _two_sided_binomial(k: int, n: int) -> float:
    if n == 0:
        return 1.0
    return float(min(1.0, 2.0 * stats.binom.cdf(min(k, n - k), n, 0.5)))


def mcnemar_exact(b: int, c: int) -> float:
    """Two-sided exact McNemar p of ``b`` pairs (first succeeds, second fails) against
    ``c`` (the reverse)."""
    return _two_sided_binomial(int(b), int(b) + int(c))


@dataclass(frozen=True)
class SignTest:
    """Paired differences: how many favour the first, the second, ties; exact p."""

    plus: int
    minus: int
    ties: int
    p: float


def sign_test(first: Any, second: Any) -> SignTest:
    """The exact two-sided sign test of ``first - second`` (pairs with a NaN dropped)."""
    a, b = np.asarray(first, dtype=float), np.asarray(second, dtype=float)
    keep = ~(np.isnan(a) | np.isnan(b))
    d = a[keep] - b[keep]
    plus, minus = int((d > 0).sum()), int((d < 0).sum())
    return SignTest(plus, minus, int((d == 0).sum()), _two_sided_binomial(plus, plus + minus))


def as_good(planned_success: Any, planned_window: Any, std_success: Any, std_window: Any,
            n_rolls: int) -> np.ndarray:
    """Cases where the standard tip is as good: it succeeds at its torque whenever the
    planned one does, and its window is no more than one roll step (1 / n_rolls)
    narrower."""
    ps, pw = np.asarray(planned_success, float), np.asarray(planned_window, float)
    ss, sw = np.asarray(std_success, float), np.asarray(std_window, float)
    return (ss >= ps) & (sw >= pw - 1.0 / n_rolls - 1e-9)


def paired_rows(df: Any, by: list[str], first: str, second: str, n_rolls: int
                ) -> list[dict[str, Any]]:
    """Planned (``first``) vs a comparator (``second``) per group of ``by`` and overall.

    Columns used: ``nav_{first}_success`` / ``_window`` and ``nav_{second}_...``
    (success at the chosen torque as a 0/1 per case; the window a fraction). Returns per
    group: n, both rates with Wilson intervals, the discordant pairs b (first only) and c
    (second only) with McNemar's p, the sign test on the windows, and how often the
    comparator is as good (:func:`as_good`) with its interval.
    """
    groups = [("all", df)] + ([] if not by else [
        (" / ".join(str(k) for k in (key if isinstance(key, tuple) else (key,))), g)
        for key, g in df.groupby(by, sort=True)])
    out = []
    for name, g in groups:
        s1 = g[f"nav_{first}_success"].to_numpy(float) >= 0.5
        s2 = g[f"nav_{second}_success"].to_numpy(float) >= 0.5
        n = len(g)
        b, c = int((s1 & ~s2).sum()), int((~s1 & s2).sum())
        st = sign_test(g[f"nav_{first}_window"], g[f"nav_{second}_window"])
        good = as_good(s1, g[f"nav_{first}_window"], s2, g[f"nav_{second}_window"], n_rolls)
        out.append({"group": name, "n": n, "first": wilson(int(s1.sum()), n),
                    "second": wilson(int(s2.sum()), n), "b": b, "c": c,
                    "mcnemar_p": mcnemar_exact(b, c), "sign": st,
                    "first_window_median": float(np.nanmedian(g[f"nav_{first}_window"]))
                    if n else math.nan,
                    "second_window_median": float(np.nanmedian(g[f"nav_{second}_window"]))
                    if n else math.nan,
                    "as_good": wilson(int(good.sum()), n)})
    return out

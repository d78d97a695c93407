"""The cohort's statistics against values computed by hand (closed forms, counting)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from hypothesis import given
from hypothesis import strategies as st

from cohort._stats import as_good, mcnemar_exact, paired_rows, sign_test, wilson


def test_wilson_seven_of_twenty_by_hand():
    # z = 1.96: centre (0.35 + z^2/40) / (1 + z^2/20) = 0.37418,
    # half 1.96 sqrt(0.35 * 0.65 / 20 + z^2 / 1600) / (1 + z^2/20) = 0.19298
    p, lo, hi = wilson(7, 20)
    assert p == 0.35
    assert lo == pytest.approx(0.18120, abs=2e-5)
    assert hi == pytest.approx(0.56716, abs=2e-5)


def test_wilson_edges():
    # 0 of n: the interval is [0, z^2 / (n + z^2)]
    z2 = 1.959963984540054 ** 2
    _, lo, hi = wilson(0, 10)
    assert lo == 0.0 and hi == pytest.approx(z2 / (10 + z2), rel=1e-12)
    _, lo, hi = wilson(10, 10)
    assert hi == 1.0 and lo == pytest.approx(10 / (10 + z2), rel=1e-12)
    assert all(math.isnan(x) for x in wilson(0, 0))


@given(k=st.integers(0, 200), extra=st.integers(0, 200))
def test_wilson_contains_the_rate(k, extra):
    n = k + extra
    if n == 0:
        return
    p, lo, hi = wilson(k, n)
    assert 0.0 <= lo <= p <= hi <= 1.0


def test_mcnemar_exact_by_hand():
    # 1 vs 6 discordant pairs: P(X <= 1 | n = 7, 1/2) = (1 + 7) / 128, two-sided x 2
    assert mcnemar_exact(1, 6) == pytest.approx(16 / 128, abs=1e-12)
    assert mcnemar_exact(6, 1) == pytest.approx(16 / 128, abs=1e-12)
    assert mcnemar_exact(0, 0) == 1.0
    assert mcnemar_exact(3, 3) == 1.0
    # 0 vs 5: 2 / 32
    assert mcnemar_exact(0, 5) == pytest.approx(2 / 32, abs=1e-12)


def test_sign_test_by_hand():
    # 8 plus, 2 minus, 1 tie, 1 NaN pair: P(X <= 2 | 10) = (1 + 10 + 45) / 1024, x 2
    a = [1, 2, 3, 4, 5, 6, 7, 8, 0, 0, 5, np.nan]
    b = [0] * 8 + [1, 1, 5, 0]
    t = sign_test(a, b)
    assert (t.plus, t.minus, t.ties) == (8, 2, 1)
    assert t.p == pytest.approx(2 * 56 / 1024, abs=1e-12)


def test_as_good_rule_can_be_met():
    # planned: success, window 0.5; standard: success with 0.375 (one step of 8 less):
    # as good; 0.25: not; a failing planned tip is matched by a failing standard one
    ps = [1, 1, 0, 1, 0]
    pw = [0.5, 0.5, 0.0, 0.25, 0.125]
    ss = [1, 1, 0, 0, 1]
    sw = [0.375, 0.25, 0.0, 0.5, 0.125]
    assert as_good(ps, pw, ss, sw, 8).tolist() == [True, False, True, False, True]


def test_paired_table_of_a_small_study_by_hand():
    df = pd.DataFrame({
        "path_type": ["pcom"] * 4 + ["mca"] * 3,
        "nav_planned_success": [1, 1, 0, 1, 0, 1, 0],
        "nav_std_success": [0, 1, 0, 0, 1, 1, 0],
        "nav_planned_window": [0.5, 0.25, 0.0, 0.375, 0.125, 0.5, 0.0],
        "nav_std_window": [0.125, 0.25, 0.0, 0.0, 0.25, 0.375, 0.125],
    })
    rows = {r["group"]: r for r in paired_rows(df, ["path_type"], "planned", "std", 8)}
    a = rows["all"]
    assert a["n"] == 7
    assert (a["b"], a["c"]) == (2, 1)  # planned only in cases 0 and 3; standard only in 4
    assert a["mcnemar_p"] == pytest.approx(1.0)  # 2 vs 1: 2 * P(X <= 1 | 3) = 2 * 4 / 8
    assert a["first"][0] == pytest.approx(4 / 7) and a["second"][0] == pytest.approx(3 / 7)
    # windows: planned larger in 0, 3, 5; smaller in 4, 6; tied in 1, 2
    assert (a["sign"].plus, a["sign"].minus, a["sign"].ties) == (3, 2, 2)
    assert a["sign"].p == pytest.approx(1.0)
    # as good: case 1 (same), 2 and 6 (both fail), 4 (standard better), 5 (one step
    # narrower); not 0 and 3 (the standard fails where the planned tip succeeds)
    assert a["as_good"][0] == pytest.approx(5 / 7)
    p = rows["pcom"]
    assert (p["n"], p["b"], p["c"]) == (4, 2, 0)
    assert p["mcnemar_p"] == pytest.approx(2 * 0.25)
    assert rows["mca"]["first_window_median"] == pytest.approx(0.125)

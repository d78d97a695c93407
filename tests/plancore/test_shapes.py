"""The paper's shape set: the documented set sizes and planes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from plancore import InvalidValueError, paper_shape


def test_c_s_angled_hook_helix_layouts():
    c = paper_shape("C", n=10, pinches=2)
    assert c.counts == (2,) * 10 and c.rolls_rad == (0.0,) * 10 and c.feeds_mm == (2.0,) * 10
    s = paper_shape("S")
    assert s.rolls_rad == (0.0,) * 5 + (math.pi,) * 5 and s.counts == (1,) * 10
    a = paper_shape("Angled")
    assert a.counts == (1,) * 5 + (0,) * 5
    h = paper_shape("Hook")
    assert h.counts == (0, 0) + (1,) * 8
    assert h.rolls_rad == (0.0,) * 7 + (math.pi,) * 3
    hx = paper_shape("helix", n=6)
    np.testing.assert_allclose(np.diff(hx.rolls_rad), math.radians(45))


def test_unknown_shape_names_the_choices():
    with pytest.raises(InvalidValueError, match="Hook"):
        paper_shape("J")

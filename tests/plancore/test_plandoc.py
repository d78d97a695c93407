"""The plan document's canonical SHA-256, defined independently here from its spec."""

from __future__ import annotations

import hashlib
import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from plancore import (
    PlanFormatError,
    check_agreement,
    dumps_plan,
    loads_plan,
    paper_shape,
    predict_shape,
    seal,
)
from plancore.types import Calibration, HardwareLimits, Wire


def _doc() -> dict:
    return {"wire": Wire().to_dict(), "calibration": Calibration(0.1267).to_dict(),
            "limits": HardwareLimits().to_dict(), "commands": paper_shape("S").to_dict(),
            "note": "ünïcode"}


def test_checksum_is_sha256_of_sorted_compact_json_without_the_field():
    sealed = seal(_doc())
    body = {k: v for k, v in sealed.items() if k != "sha256"}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), ensure_ascii=False)
    assert sealed["sha256"] == hashlib.sha256(text.encode("utf-8")).hexdigest()


def test_round_trip_and_tamper_detection():
    text = dumps_plan(_doc())
    doc = loads_plan(text)
    assert loads_plan(json.dumps(doc)) == doc
    tampered = json.loads(text)
    tampered["commands"]["counts"][3] = 2
    with pytest.raises(PlanFormatError, match="checksum mismatch"):
        loads_plan(json.dumps(tampered))
    with pytest.raises(PlanFormatError, match="not valid JSON"):
        loads_plan(text[:-10])
    unsealed = dict(doc)
    unsealed.pop("sha256")
    with pytest.raises(PlanFormatError, match="no sha256"):
        loads_plan(json.dumps(unsealed))


# -- fields stored twice (plancore._agreement) ----------------------------------------

def _full_doc() -> dict:
    """_doc() with the planner's derived copies: its predicted shape made independently
    here (segment by segment, Rodrigues' formula) rather than by plancore's own model."""
    doc = _doc()
    c = doc["commands"]
    theta = doc["calibration"]["theta_per_pinch_rad"]
    R, p, pts = np.eye(3), np.zeros(3), []
    steps = []
    for phi, m, f in zip(c["rolls_rad"], c["counts"], c["feeds_mm"], strict=True):
        axis = np.array([math.cos(phi), math.sin(phi), 0.0])  # Rz(phi) x-axis
        K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        a = m * theta
        steps.append((np.eye(3) + math.sin(a) * K + (1 - math.cos(a)) * K @ K, f))
    pts.append(p.copy())
    for B, f in reversed(steps):  # from the base (segment n) to the tip (segment 1)
        R = R @ B
        p = p + f * R[:, 2]
        pts.append(p.copy())
    doc["predicted_points_mm"] = [list(map(float, q)) for q in pts]
    return doc


def test_the_independent_shape_is_plancores():
    doc = _full_doc()
    np.testing.assert_allclose(doc["predicted_points_mm"],
                               predict_shape(paper_shape("S"), Calibration(0.1267)), atol=1e-9)
    assert check_agreement(seal(doc))


@settings(max_examples=60, deadline=None)
@given(i=st.integers(0, 9), scale=st.sampled_from([0.0, 1e-9, 3e-7, 2e-6, 1e-3, 1.0, 1e18]),
       sign=st.sampled_from([-1.0, 1.0]))
def test_rolls_deg_must_be_the_radians_within_1e_6_deg(i, scale, sign):
    doc = _full_doc()
    deg = doc["commands"]["rolls_deg"]
    deg[i] += sign * scale * max(1.0, abs(deg[i]))
    if scale <= 3e-7:  # within the tolerance (1e-6 deg, relative above 1 deg)
        check_agreement(seal(doc))
    else:
        with pytest.raises(PlanFormatError, match=rf"commands.rolls_deg\[{i}\] = "):
            check_agreement(seal(doc))


@pytest.mark.parametrize(("edit", "names"), [
    (lambda d: d["calibration"].update(theta_per_pinch_deg=7.5), "theta_per_pinch_deg = 7.5"),
    (lambda d: d["commands"]["counts"].__setitem__(2, 3), r"predicted_points_mm\[\d+\] is"),
    (lambda d: d["commands"]["feeds_mm"].__setitem__(0, 2.5), r"predicted_points_mm\[\d+\]"),
    (lambda d: d.update(target={"n_segments": 9}), "target.n_segments = 9 but commands has 10"),
    (lambda d: d["predicted_points_mm"].pop(), "predicted_points_mm has 10 entries"),
])
def test_other_copies_must_agree(edit, names):
    doc = _full_doc()
    edit(doc)
    with pytest.raises(PlanFormatError, match=names):
        check_agreement(seal(doc))

"""The plan document's canonical SHA-256, defined independently here from its spec."""

from __future__ import annotations

import hashlib
import json

import pytest

from plancore import PlanFormatError, dumps_plan, loads_plan, paper_shape, seal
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

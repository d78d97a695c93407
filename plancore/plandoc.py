"""The versioned plan document and its canonical SHA-256, defined once for every package.

A plan document is a JSON object. Its checksum is the SHA-256 (hex) of its canonical
form: the object without its ``"sha256"`` field, serialised with sorted keys, compact
separators ``(",", ":")``, UTF-8, no NaN/Infinity, floats in Python's shortest
round-trip repr. A document whose stored checksum differs from the recomputed one is
refused: it was corrupted or edited by hand.

Required top-level fields (version 1):

- ``format``: ``"tipplan.plan"``; ``version``: 1
- ``wire``: :meth:`plancore.Wire.to_dict`
- ``calibration``: :meth:`plancore.Calibration.to_dict`
- ``limits``: :meth:`plancore.HardwareLimits.to_dict`
- ``commands``: :meth:`plancore.CommandSequence.to_dict` (segment 1 = most distal first)
- ``sha256``: the checksum

Planners add ``predicted_points_mm``, ``errors``, ``solver``, ``target`` and so on;
the robot package adds ``profile``. Any extra field is covered by the checksum.

Fields stored twice (degrees beside radians, the segment count in several places, the
feeds report beside the commands, the predicted shape and its errors, the fit check's
verdict beside its clearances) must agree: :func:`check_agreement` refuses a plan whose
copies disagree, naming the field (:mod:`plancore._agreement` lists them). The commands
and the calibration are the source of truth; the rest is checked against them.
"""

from __future__ import annotations

import hashlib
import json
from typing import Any

from ._agreement import disagreement
from ._errors import TipplanError

PLAN_FORMAT = "tipplan.plan"
PLAN_VERSION = 1
CHECKSUM_FIELD = "sha256"
REQUIRED_FIELDS = ("format", "version", "wire", "calibration", "limits", "commands")


_TOO_DEEP = ("plan: JSON nested too deeply to be a plan (a plan is a few levels deep); "
             "is this the right file? Re-plan or re-export it")


class PlanFormatError(TipplanError, ValueError):
    """A plan document is malformed, of an unknown version, or fails its checksum."""


def canonical_bytes(document: dict[str, Any]) -> bytes:
    """The canonical serialisation the checksum is taken over (checksum field left out)."""
    body = {k: v for k, v in document.items() if k != CHECKSUM_FIELD}
    try:
        text = json.dumps(body, sort_keys=True, separators=(",", ":"), ensure_ascii=False,
                          allow_nan=False)
    except ValueError as exc:
        raise PlanFormatError(f"plan document is not valid JSON data: {exc}") from None
    except RecursionError:
        raise PlanFormatError(_TOO_DEEP) from None
    return text.encode("utf-8")


def plan_checksum(document: dict[str, Any]) -> str:
    """SHA-256 hex digest of :func:`canonical_bytes`."""
    return hashlib.sha256(canonical_bytes(document)).hexdigest()


def seal(document: dict[str, Any]) -> dict[str, Any]:
    """A copy of ``document`` with format/version defaults and its checksum set."""
    doc = dict(document)
    doc.setdefault("format", PLAN_FORMAT)
    doc.setdefault("version", PLAN_VERSION)
    doc[CHECKSUM_FIELD] = plan_checksum(doc)
    return doc


def dumps_plan(document: dict[str, Any]) -> str:
    """Seal and serialise for a file people may read (indented, sorted keys)."""
    return json.dumps(seal(document), sort_keys=True, indent=2, ensure_ascii=False,
                      allow_nan=False) + "\n"


def verify(document: dict[str, Any]) -> dict[str, Any]:
    """Check structure, version and checksum; return the document unchanged.

    Raises
    ------
    PlanFormatError
        Naming what is wrong and what to do.
    """
    if not isinstance(document, dict):
        raise PlanFormatError("plan: expected a JSON object at the top level")
    if document.get("format") != PLAN_FORMAT:
        raise PlanFormatError(f"plan: 'format' is {document.get('format')!r}, expected "
                              f"{PLAN_FORMAT!r}; is this a tipplan plan file?")
    if document.get("version") != PLAN_VERSION:
        raise PlanFormatError(f"plan: version {document.get('version')!r} is not supported "
                              f"(this tipplan reads version {PLAN_VERSION}); re-plan it")
    missing = [f for f in REQUIRED_FIELDS if f not in document]
    if missing:
        raise PlanFormatError(f"plan: missing field(s) {missing}")
    stored = document.get(CHECKSUM_FIELD)
    if not isinstance(stored, str):
        raise PlanFormatError("plan: no sha256 checksum; only sealed plans can be executed")
    actual = plan_checksum(document)
    if stored != actual:
        raise PlanFormatError(
            f"plan: checksum mismatch (stored {stored[:12]}..., content {actual[:12]}...): "
            "the file was corrupted or edited by hand; re-plan or re-export it")
    return document


def check_agreement(document: dict[str, Any]) -> dict[str, Any]:
    """Refuse a plan whose fields stored twice disagree; return the document unchanged.

    Raises
    ------
    PlanFormatError
        Naming the field, its value and the copy it disagrees with.
    """
    msg = disagreement(document)
    if msg:
        raise PlanFormatError(f"plan refused: {msg}; the plan stores this twice and both "
                              "must agree (a hand edit of one copy does not change the "
                              "other): re-plan or re-export it")
    return document


def loads_plan(text: str | bytes) -> dict[str, Any]:
    """Parse and :func:`verify` a plan document."""
    try:
        doc = json.loads(text)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise PlanFormatError(f"plan: not valid JSON ({exc})") from None
    except RecursionError:
        raise PlanFormatError(_TOO_DEEP) from None
    return verify(doc)

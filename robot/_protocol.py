"""The host <-> firmware line protocol: framing, CRC, commands and replies.

Specified in ``docs/protocol.md``; this module is its one implementation, used by the
host link and by the virtual robot. Summary:

- host frame: ``N<seq> <body> *<CRC>\\n``; reply frame: ``<body> *<CRC>\\n``;
- CRC: CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, no final XOR)
  over the ASCII bytes before ``" *"``, written as 4 upper-case hex digits;
- printable ASCII only, at most :data:`MAX_LINE` bytes with the newline, bodies never
  contain ``*``;
- the emergency line :data:`ESTOP_LINE` is unframed and acted on at once.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

from ._compiler import AXES, Move, Step, StepId

PROTOCOL_VERSION = 2
MAX_LINE = 200
ESTOP_LINE = b"ESTOP!\n"

_HOST_RE = re.compile(r"^N(0|[1-9][0-9]{0,9}) ([^*]+) \*([0-9A-F]{4})$")
_REPLY_RE = re.compile(r"^([^*]+) \*([0-9A-F]{4})$")
_TOKEN_RE = re.compile(r"^[\x21-\x7e]+$")


def _crc_table() -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else (crc << 1)
        table.append(crc & 0xFFFF)
    return tuple(table)


_TABLE = _crc_table()


def crc16(data: bytes) -> int:
    """CRC-16/CCITT-FALSE of ``data`` (check value of ``b"123456789"``: 0x29B1)."""
    crc = 0xFFFF
    for b in data:
        crc = ((crc << 8) & 0xFFFF) ^ _TABLE[((crc >> 8) ^ b) & 0xFF]
    return crc


def _check_body(body: str) -> None:
    if "*" in body or "\n" in body or not body or not body.isascii() or not body.isprintable():
        raise ValueError(f"protocol body {body!r}: printable ASCII without '*' required")


def encode_frame(seq: int, body: str) -> bytes:
    """A host frame ``N<seq> <body> *<CRC>\\n``."""
    _check_body(body)
    payload = f"N{seq} {body}"
    line = f"{payload} *{crc16(payload.encode('ascii')):04X}\n".encode("ascii")
    if len(line) > MAX_LINE:
        raise ValueError(f"frame of {len(line)} bytes exceeds MAX_LINE = {MAX_LINE}")
    return line


def decode_frame(line: bytes) -> tuple[int, str] | None:
    """``(seq, body)`` of a host frame line (without newline), or None if malformed/bad CRC."""
    try:
        text = line.decode("ascii")
    except UnicodeDecodeError:
        return None
    m = _HOST_RE.match(text)
    if m is None:
        return None
    payload = text[: m.start(3) - 2]
    if crc16(payload.encode("ascii")) != int(m.group(3), 16):
        return None
    return int(m.group(1)), m.group(2)


def encode_reply(body: str) -> bytes:
    """A firmware reply ``<body> *<CRC>\\n``."""
    _check_body(body)
    return f"{body} *{crc16(body.encode('ascii')):04X}\n".encode("ascii")


@dataclass(frozen=True)
class Reply:
    """A decoded firmware reply.

    Attributes
    ----------
    kind : ``"ok"``, ``"rs"``, ``"busy"``, ``"er"``, ``"start"`` or ``"halt"``
    seq : int or None, the frame it answers (None for ``start``/``halt``)
    fields : dict of ``key=value`` tokens
    words : the other tokens, in order (error code and text, flags such as ``dup``)
    """

    kind: str
    seq: int | None
    fields: dict[str, str] = field(default_factory=dict)
    words: tuple[str, ...] = ()


_REPLY_KINDS = {"ok": True, "rs": True, "busy": True, "er": True, "start": False,
                "halt": False}


def decode_reply(line: bytes) -> Reply | None:
    """Parse a reply line (without newline); None if malformed or its CRC fails."""
    try:
        text = line.decode("ascii")
    except UnicodeDecodeError:
        return None
    m = _REPLY_RE.match(text)
    if m is None or crc16(m.group(1).encode("ascii")) != int(m.group(2), 16):
        return None
    tokens = m.group(1).split(" ")
    kind = tokens[0]
    if kind not in _REPLY_KINDS:
        return None
    rest = tokens[1:]
    seq = None
    if _REPLY_KINDS[kind]:
        if not rest or not rest[0].isdigit():
            return None
        seq, rest = int(rest[0]), rest[1:]
    fields, words = {}, []
    for tok in rest:
        key, eq, value = tok.partition("=")
        if eq and key.isalnum():
            fields[key] = value
        else:
            words.append(tok)
    return Reply(kind, seq, fields, tuple(words))


def format_fields(**fields: object) -> str:
    return " ".join(f"{k}={v}" for k, v in fields.items())


# -- command bodies -------------------------------------------------------------------

def step_body(step: Step) -> str:
    """``STEP <ordinal> <id> <AXIS=value> ...``: the frame body of one program step."""
    return " ".join([f"STEP {step.ordinal} {step.id}", *(mv.text() for mv in step.moves)])


def parse_move(token: str) -> Move:
    """Parse ``AXIS=value``; R, X and D take integers, servo axes take decimals."""
    axis, eq, value = token.partition("=")
    if not eq or axis not in AXES:
        raise ValueError(f"move {token!r}: expected AXIS=VALUE with AXIS in {AXES}")
    if axis in ("R", "X", "D"):
        if not re.fullmatch(r"-?[0-9]+", value):
            raise ValueError(f"move {token!r}: {axis} takes an integer")
        number: int | float = int(value)
        if axis == "D" and number < 0:
            raise ValueError(f"move {token!r}: a dwell cannot be negative")
    else:
        try:
            number = float(value)
        except ValueError:
            raise ValueError(f"move {token!r}: {axis} takes a number of degrees") from None
        if not 0.0 <= number <= 360.0:
            raise ValueError(f"move {token!r}: servo angle outside 0..360 deg")
    return Move(axis, number)


def parse_step_body(body: str, meaning: str = "") -> Step:
    """Inverse of :func:`step_body` (``meaning`` comes from elsewhere, e.g. a comment)."""
    tokens = body.split()
    if len(tokens) < 3 or tokens[0] != "STEP" or not tokens[1].isdigit():
        raise ValueError(f"step {body!r}: expected 'STEP <ordinal> <id> <moves...>'")
    return Step(int(tokens[1]), StepId.parse(tokens[2]),
                tuple(parse_move(t) for t in tokens[3:]), meaning)


def is_token(text: str) -> bool:
    """True if ``text`` can be one protocol token (printable, no space, no '*')."""
    return bool(_TOKEN_RE.match(text)) and "*" not in text

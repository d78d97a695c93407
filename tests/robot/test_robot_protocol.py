"""Framing and CRC of docs/protocol.md, and the firmware's exactly-once rules in isolation."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import plancore
from robot import (
    ManualClock,
    VirtualBenchHardware,
    VirtualFirmware,
    crc16,
    decode_frame,
    decode_reply,
    encode_frame,
    encode_reply,
)
from robot._protocol import step_body


def _crc_bitwise(data: bytes) -> int:
    """CRC-16/CCITT-FALSE the slow way: MSB first, poly 0x1021, init 0xFFFF."""
    crc = 0xFFFF
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
    return crc


def test_crc_check_value():
    assert crc16(b"123456789") == 0x29B1  # the catalogued check value of CRC-16/CCITT-FALSE
    assert crc16(b"") == 0xFFFF


@given(st.binary(max_size=200))
def test_crc_matches_bitwise_definition(data):
    assert crc16(data) == _crc_bitwise(data)


body_text = st.text(alphabet=st.characters(min_codepoint=0x21, max_codepoint=0x7E,
                                           blacklist_characters="*"), min_size=1, max_size=60)


@given(st.integers(0, 10**9), st.lists(body_text, min_size=1, max_size=5))
def test_frame_round_trip(seq, words):
    body = " ".join(words)
    line = encode_frame(seq, body)
    assert line.endswith(b"\n")
    assert decode_frame(line[:-1]) == (seq, body)


@given(st.integers(0, 10**6), body_text, st.data())
def test_every_single_byte_corruption_is_detected(seq, body, data):
    line = bytearray(encode_frame(seq, "STEP " + body)[:-1])
    i = data.draw(st.integers(0, len(line) - 1))
    line[i] ^= data.draw(st.integers(1, 255))
    assert decode_frame(bytes(line)) is None


def test_reply_decoding():
    r = decode_reply(encode_reply("ok 12 last=5 dup")[:-1])
    assert (r.kind, r.seq, r.fields, r.words) == ("ok", 12, {"last": "5"}, ("dup",))
    s = decode_reply(encode_reply("start boot=0badf00d proto=1")[:-1])
    assert (s.kind, s.seq, s.fields["boot"]) == ("start", None, "0badf00d")
    assert decode_reply(b"ok 12 last=5 *0000") is None
    with pytest.raises(ValueError):
        encode_frame(1, "has * star")


class _Wire:
    """Talks raw frames to a firmware (no host link), to test the firmware's rules."""

    def __init__(self, profile):
        self.clock = ManualClock()
        self.hw = VirtualBenchHardware(profile)
        self.fw = VirtualFirmware(self.hw, clock=self.clock, rng=np.random.default_rng(1))
        self.fw.poll()  # the boot banner

    def send(self, seq, body):
        self.fw.receive(encode_frame(seq, body))
        return [decode_reply(ln) for ln in self.fw.poll().split(b"\n") if ln]


def test_firmware_executes_each_step_once(build, profile):
    prog = build.program(plancore.paper_shape("C", n=3))
    w = _Wire(profile)
    assert w.send(0, "HELLO s1")[0].fields["state"] == "idle"
    w.send(1, f"JOB j1 {prog.plan.sha256[:12]} {len(prog.steps)}")
    pinch = next(s for s in prog.steps if s.is_pinch)
    for s in prog.steps[:pinch.ordinal + 1]:
        (r,) = w.send(2 + s.ordinal, step_body(s))
        assert r.kind == "ok" and r.fields["last"] == str(s.ordinal)
    assert len(w.hw.pinches) == 1
    # the same frame again (duplicate seq): answered from the cache, nothing moves
    (r,) = w.send(2 + pinch.ordinal, step_body(pinch))
    assert r.kind == "ok" and len(w.hw.pinches) == 1
    # a new session resends the pinch step with a new seq: "dup", nothing moves
    w.send(0, "HELLO s2")
    (r,) = w.send(1, step_body(pinch))
    assert r.kind == "ok" and "dup" in r.words and len(w.hw.pinches) == 1
    # skipping ahead is refused
    (r,) = w.send(2, step_body(prog.steps[pinch.ordinal + 2]))
    assert r.kind == "er" and r.words[0] == "order"
    # a lost frame (seq gap) asks for a resend
    (r,) = w.send(9, "LAST")
    assert (r.kind, r.seq) == ("rs", 3)


def test_firmware_refuses_before_hello_and_after_estop(build, profile):
    prog = build.program(plancore.paper_shape("C", n=2))
    w = _Wire(profile)
    (r,) = w.send(0, step_body(prog.steps[0]))
    assert r.kind == "er" and r.words[0] == "nosession"
    w.send(0, "HELLO s1")
    w.send(1, f"JOB j1 abc {len(prog.steps)}")
    w.fw.receive(b"ESTOP!\n")
    assert decode_reply(w.fw.poll().strip()).kind == "halt"
    (r,) = w.send(2, step_body(prog.steps[0]))
    assert r.kind == "er" and r.words[0] == "estop"
    assert w.fw.state == "halted"

"""Export formats of a compiled program: pure functions returning text, and their parsers.

Registry :data:`FORMATS` (name -> :class:`ExportFormat`), each with ``write(program) ->
str`` and ``read(text) -> value`` such that reading what was written gives back the
same numbers:

- ``json``: the sealed plan document plus the profile it was compiled for (identity
  and settings) and a ``compiled`` summary (quantisation errors, step count,
  duration); the checksum is plancore's canonical SHA-256 and is verified on read.
- ``csv``: one row per segment ``k,roll_deg,pinches,feed_mm``: the values the robot
  executes (on the profile's roll and feed grids; roll wrapped to (-180, 180] deg).
- ``lra`` / ``ybc``: the tube-bending table, one row per bend: L (Y) = feed before the
  bend, mm; R (B) = rotation about the wire axis since the previous bend, deg; A (C) =
  bend angle, deg (pinches x theta*). Both carry the same numbers.
- ``firmware``: the program as the firmware receives it: a ``SET`` line and one
  ``STEP`` line per step (the frame bodies of ``docs/protocol.md``), ``;`` comments.

Human-facing text (csv, lra, ybc, the firmware header comments) prints degrees and mm
with :data:`DEG_DECIMALS` / :data:`MM_DECIMALS` decimals, trailing zeros stripped
(``-12.45``, not ``-12.450000000000001``). That is far finer than the motor grids
(the paper bench: 0.0375 deg per nozzle microstep, 1/320 mm per stage microstep, both
exact in 6 decimals), so a parser recovers every motor position exactly by rounding to
the grid; the ``firmware`` STEP lines carry the motor units themselves.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from plancore import CommandSequence
from plancore.plandoc import dumps_plan, loads_plan

from ._compiler import Program, Step, wrap_angle
from ._errors import ExportParseError
from ._profile import RobotProfile
from ._protocol import PROTOCOL_VERSION, parse_step_body, step_body

DEG_DECIMALS = 6
"""Decimals of degrees in human-facing exports (5e-7 deg at most off the executed value)."""
MM_DECIMALS = 6
"""Decimals of millimetres in human-facing exports (5e-7 mm at most off)."""
THETA_DECIMALS = 9
"""Decimals of the calibration's theta* (deg per pinch) in bend-table headers."""
# |A / theta* - pinches| allowed when reading a bend table: A and theta* are printed to
# DEG_DECIMALS and THETA_DECIMALS, so the quotient is off a whole count by at most
# (0.5e-6 + pinches * 0.5e-9) / theta*, < 1e-4 for any theta* >= 0.01 deg; a hand edit
# of a printed digit of A moves it by far more
_PINCH_COUNT_TOL = 1e-4


def fixed(x: float, decimals: int) -> str:
    """``x`` with at most ``decimals`` decimals, trailing zeros stripped, never ``-0``."""
    text = f"{x:.{decimals}f}"
    if "." in text:
        text = text.rstrip("0").rstrip(".")
    return "0" if text in ("-0", "") else text


def deg_text(angle_deg: float, *, wrap: bool = False) -> str:
    """Degrees for a human file; ``wrap`` maps to (-180, 180] after rounding.

    Rounding first keeps a grid angle of exactly 180 deg (computed as -179.99999999999997
    after a float wrap) on the + side of the convention.
    """
    r = round(angle_deg, DEG_DECIMALS)
    if wrap:
        r = math.remainder(r, 360.0)
        if r <= -180.0:
            r += 360.0
        r = round(r, DEG_DECIMALS)
    return fixed(r, DEG_DECIMALS)


def mm_text(length_mm: float) -> str:
    """Millimetres for a human file (:data:`MM_DECIMALS` decimals, zeros stripped)."""
    return fixed(length_mm, MM_DECIMALS)


def _wrap_deg(angle_deg: float) -> float:
    w = math.remainder(angle_deg, 360.0)
    return 180.0 if w <= -180.0 else w


@dataclass(frozen=True)
class SegmentTable:
    """Per-segment values of a CSV export (segment 1 first; degrees and mm)."""

    rolls_deg: tuple[float, ...]
    counts: tuple[int, ...]
    feeds_mm: tuple[float, ...]

    def to_commands(self) -> CommandSequence:
        return CommandSequence(tuple(math.radians(r) for r in self.rolls_deg), self.counts,
                               self.feeds_mm)


@dataclass(frozen=True)
class BendTable:
    """An LRA/YBC table: per bend L (feed, mm), R (rotation, deg), A (bend, deg)."""

    feeds_mm: tuple[float, ...]
    rotations_deg: tuple[float, ...]
    bends_deg: tuple[float, ...]
    meta: dict[str, str]

    def to_segments(self) -> SegmentTable:
        """Absolute rolls (cumulative rotations, wrapped) and pinch counts (A / theta*)."""
        try:
            theta = float(self.meta["theta_per_pinch_deg"])
        except (KeyError, ValueError):
            raise ExportParseError("bend table: header lacks theta_per_pinch_deg") from None
        if not math.isfinite(theta) or theta <= 0:
            raise ExportParseError(f"bend table: theta_per_pinch_deg = {theta} must be > 0")
        rolls, total = [], 0.0
        for r in self.rotations_deg:
            total += r
            rolls.append(_wrap_deg(total))
        counts = []
        for i, a in enumerate(self.bends_deg):
            c = round(a / theta)
            if abs(a / theta - c) > _PINCH_COUNT_TOL:
                raise ExportParseError(f"bend table row {i + 1}: A = {a} deg is not a whole "
                                       f"number of pinches of {theta} deg")
            counts.append(c)
        return SegmentTable(tuple(rolls), tuple(counts), self.feeds_mm)


@dataclass(frozen=True)
class FirmwareProgram:
    """A parsed firmware command text: header fields, ``SET`` values and the steps."""

    meta: dict[str, str]
    settings: dict[str, int]
    steps: tuple[Step, ...]


@dataclass(frozen=True)
class ExportFormat:
    name: str
    suffix: str
    description: str
    write: Callable[[Program], str]
    read: Callable[[str], Any]


# -- json -----------------------------------------------------------------------------

def write_json(program: Program) -> str:
    doc = dict(program.plan.document)
    doc["profile"] = program.profile.identity()
    doc["compiled"] = {
        "n_steps": len(program.steps),
        "n_pinches": len(program.pinch_ids),
        "beta_deg": program.plan.pinch_level.beta_deg,
        "roll_error_deg": [math.degrees(e) for e in program.roll_error_rad],
        "feed_error_mm": list(program.feed_error_mm),
        "duration_s": program.duration_s,
    }
    return dumps_plan(doc)


def read_json(text: str) -> dict[str, Any]:
    return loads_plan(text)


# -- csv ------------------------------------------------------------------------------

CSV_HEADER = ("k", "roll_deg", "pinches", "feed_mm")


def write_csv(program: Program) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CSV_HEADER)
    spm = program.profile.stage_steps_per_mm
    for i, (roll, count, steps) in enumerate(zip(program.roll_executed_rad,
                                                 program.plan.commands.counts,
                                                 program.feed_steps, strict=True)):
        w.writerow([i + 1, deg_text(math.degrees(wrap_angle(roll)), wrap=True), count,
                    mm_text(steps / spm)])
    return buf.getvalue()


def _rows(text: str, header: tuple[str, ...], what: str) -> list[list[str]]:
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.startswith("#")]
    rows = list(csv.reader(lines))
    if not rows or tuple(c.strip() for c in rows[0]) != header:
        raise ExportParseError(f"{what}: expected the header {','.join(header)}")
    body = rows[1:]
    if not body:
        raise ExportParseError(f"{what}: no rows")
    for i, row in enumerate(body):
        if len(row) != len(header):
            raise ExportParseError(f"{what} row {i + 1}: expected {len(header)} columns, "
                                   f"got {len(row)}")
        if row[0].strip() != str(i + 1):
            raise ExportParseError(f"{what} row {i + 1}: k must count 1, 2, ... "
                                   f"(got {row[0]!r})")
    return body


def _number(value: str, what: str, integer: bool = False) -> float:
    try:
        x = int(value) if integer else float(value)
    except ValueError:
        raise ExportParseError(f"{what}: {value!r} is not {'an integer' if integer else 'a number'}"
                               ) from None
    if not math.isfinite(x):
        raise ExportParseError(f"{what}: {value!r} is not finite")
    return x


def read_csv(text: str) -> SegmentTable:
    body = _rows(text, CSV_HEADER, "csv")
    rolls = tuple(_number(r[1], f"csv row {i + 1} roll_deg") for i, r in enumerate(body))
    counts = tuple(int(_number(r[2], f"csv row {i + 1} pinches", integer=True))
                   for i, r in enumerate(body))
    feeds = tuple(_number(r[3], f"csv row {i + 1} feed_mm") for i, r in enumerate(body))
    if min(counts) < 0 or min(feeds) <= 0:
        raise ExportParseError("csv: pinches must be >= 0 and feeds > 0")
    return SegmentTable(rolls, counts, feeds)


# -- lra / ybc ------------------------------------------------------------------------

_BEND_HEADERS = {"lra": ("k", "L_mm", "R_deg", "A_deg"), "ybc": ("k", "Y_mm", "B_deg", "C_deg")}


def _write_bend_table(program: Program, style: str) -> str:
    cal = program.plan.calibration
    h = _BEND_HEADERS[style]
    lines = [
        f"# tipplan tube-bending table ({style.upper()}; LRA and YBC carry the same numbers)",
        f"# {h[1]}: feed before the bend; {h[2]}: rotation about the wire axis since the "
        f"previous bend (+ = phi increasing); {h[3]}: bend angle = pinches x theta*",
        f"# plan_sha256={program.plan.sha256}",
        f"# profile={program.profile.name}",
        f"# theta_per_pinch_deg={fixed(cal.theta_per_pinch_deg, THETA_DECIMALS)}",
        f"# beta_deg={deg_text(program.plan.pinch_level.beta_deg)}",
    ]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(h)
    step = program.profile.roll_step_rad
    spm = program.profile.stage_steps_per_mm
    prev = 0
    for i, (pos, count, feed) in enumerate(zip(program.nozzle_positions,
                                               program.plan.commands.counts,
                                               program.feed_steps, strict=True)):
        rotation = math.degrees(wrap_angle((pos - prev) * step))
        prev = pos
        w.writerow([i + 1, mm_text(feed / spm), deg_text(rotation, wrap=True),
                    deg_text(count * cal.theta_per_pinch_deg)])
    return "\n".join(lines) + "\n" + buf.getvalue()


def _read_bend_table(text: str, style: str) -> BendTable:
    meta = {}
    for ln in text.splitlines():
        if ln.startswith("#") and "=" in ln and " " not in ln[2:].strip():
            key, _, value = ln[1:].strip().partition("=")
            meta[key] = value
    body = _rows(text, _BEND_HEADERS[style], style)
    cols = [tuple(_number(r[j], f"{style} row {i + 1} {_BEND_HEADERS[style][j]}")
                  for i, r in enumerate(body)) for j in (1, 2, 3)]
    return BendTable(cols[0], cols[1], cols[2], meta)


# -- firmware -------------------------------------------------------------------------

def write_firmware(program: Program) -> str:
    p = program
    lines = [
        f"; tipplan-firmware-program protocol={PROTOCOL_VERSION}",
        f"; plan_sha256={p.plan.sha256}",
        f"; profile={p.profile.name} profile_sha256={p.profile.sha256}",
        f"; segments={p.n_segments} steps={len(p.steps)} pinches={len(p.pinch_ids)} "
        f"beta_deg={deg_text(p.plan.pinch_level.beta_deg)} duration_s={p.duration_s:.1f}",
        "SET " + " ".join(f"{k}={v}" for k, v in p.settings.items()),
    ]
    lines += [f"{step_body(s)} ; {s.meaning}" for s in p.steps]
    return "\n".join(lines) + "\n"


def read_firmware(text: str) -> FirmwareProgram:
    meta: dict[str, str] = {}
    settings: dict[str, int] = {}
    steps: list[Step] = []
    for n, raw in enumerate(text.splitlines(), start=1):
        body, _, comment = raw.partition(";")
        body = body.strip()
        if not body:
            for tok in comment.split():
                key, eq, value = tok.partition("=")
                if eq:
                    meta[key] = value
            continue
        try:
            if body.startswith("SET "):
                for tok in body.split()[1:]:
                    key, eq, value = tok.partition("=")
                    if not eq or not value.isdigit():
                        raise ValueError(f"SET {tok!r}: expected KEY=INTEGER")
                    settings[key] = int(value)
            else:
                steps.append(parse_step_body(body, comment.strip()))
        except ValueError as exc:
            raise ExportParseError(f"firmware line {n}: {exc}") from None
    if not steps:
        raise ExportParseError("firmware text: no STEP lines")
    for i, s in enumerate(steps):
        if s.ordinal != i:
            raise ExportParseError(f"firmware text: step ordinals must count 0, 1, ...; "
                                   f"line for {s.id} has {s.ordinal}")
    return FirmwareProgram(meta, settings, tuple(steps))


def decompile_steps(steps: tuple[Step, ...], profile: RobotProfile) -> SegmentTable:
    """Recover per-segment roll (deg, wrapped), pinches and feed (mm) from a step list.

    The roll is the segment's ``(ii)`` nozzle position, the count its ``(iv)`` steps,
    the feed of segment 1 the load step's stage move and that of k + 1 the largest
    stage position of segment k's ``(vi)``.
    """
    rolls: dict[int, float] = {}
    counts: dict[int, int] = {}
    feeds: dict[int, float] = {}
    for s in steps:
        k = s.id.segment
        counts.setdefault(k, 0)
        if s.id.step == 2:
            (mv,) = s.moves
            angle = mv.value * profile.roll_direction * profile.roll_step_rad
            rolls[k] = math.degrees(wrap_angle(angle))
        elif s.id.step == 4:
            counts[k] += 1
        elif s.id.step in (0, 6):
            x = max(mv.value for mv in s.moves if mv.axis == "X")
            feeds[k + (s.id.step == 6)] = x / profile.stage_steps_per_mm
    n = max(counts)
    try:
        return SegmentTable(tuple(rolls[k] for k in range(1, n + 1)),
                            tuple(counts[k] for k in range(1, n + 1)),
                            tuple(feeds[k] for k in range(1, n + 1)))
    except KeyError as exc:
        raise ExportParseError(f"steps: segment {exc.args[0]} lacks a roll or a feed") from None


FORMATS: dict[str, ExportFormat] = {
    "json": ExportFormat("json", ".json", "sealed plan + profile + compile summary",
                         write_json, read_json),
    "csv": ExportFormat("csv", ".csv", "one row per segment: k,roll_deg,pinches,feed_mm",
                        write_csv, read_csv),
    "lra": ExportFormat("lra", ".lra.csv", "tube-bending table L (mm), R (deg), A (deg)",
                        lambda p: _write_bend_table(p, "lra"),
                        lambda t: _read_bend_table(t, "lra")),
    "ybc": ExportFormat("ybc", ".ybc.csv", "tube-bending table Y (mm), B (deg), C (deg)",
                        lambda p: _write_bend_table(p, "ybc"),
                        lambda t: _read_bend_table(t, "ybc")),
    "firmware": ExportFormat("firmware", ".fw.txt", "firmware command text (SET + STEP lines)",
                             write_firmware, read_firmware),
}


def export_program(program: Program, fmt: str) -> str:
    """Text of ``program`` in format ``fmt`` (a key of :data:`FORMATS`)."""
    if fmt not in FORMATS:
        raise ExportParseError(f"export format {fmt!r} is unknown; choose one of "
                               f"{', '.join(FORMATS)}")
    return FORMATS[fmt].write(program)

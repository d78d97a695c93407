"""Target preparation: read, validate, resample by arc length, put into the base frame.

A target is a 3D polyline in mm, base (proximal) first. The planner needs it on its own
n + 1 points at equal arc length, n = ceil(length / l) (with a small tolerance), equal
feeds length / n. With ``align="base"`` the target is already in the base frame of
model.md: it is translated so that its first point is the origin and never rotated by a
guess (a caller that knows the shaft direction, e.g. an anatomy target, passes it).
"""

from __future__ import annotations

import csv
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._errors import InvalidValueError, check_points, check_vector
from ..metrics import arc_length, resample_at_arc_length
from ..types import LENGTH_TOLERANCE_MM, HardwareLimits

# n = ceil(length / l - SEGMENT_COUNT_TOLERANCE): a 20.0000000001 mm target is 10
# segments, and so is a measured 20 mm shape whose noise adds a few hundredths of a mm
SEGMENT_COUNT_TOLERANCE = 0.05
# two consecutive points closer than this (relative to the target's size) are "repeated"
REPEAT_TOLERANCE = 1e-9


class TargetError(InvalidValueError):
    """A target polyline or target file cannot be planned for; the message says why."""


@dataclass(frozen=True)
class PreparedTarget:
    """A target resampled onto the planner's joints.

    Attributes
    ----------
    points_mm : (n+1, 3) float, mm
        The resampled target in the working frame (base first, base at the origin for
        ``align="base"``), at arc lengths ``j * target_feed_mm``: the joints the plan
        is scored against, on the target as given.
    rotation : (3, 3) float
        Maps the input frame to the working frame: ``working = rotation @ (x - origin)``.
    origin_mm : (3,) float, mm
        The input point mapped to the working frame's origin (the target's first point).
    n : int
        Number of segments.
    feed_mm : float, mm
        Equal segment feed: ``target_feed_mm`` on the stage's grid (the nearest step,
        so that n feeds cover the target; the step below only where n of the nearest
        would exceed the shapeable tip).
    length_mm : float, mm
        Arc length of the input polyline.
    input_points_mm : (m, 3) float, mm
        The validated input, unchanged.
    target_feed_mm : float, mm
        The target's own segment length ``min(length_mm / n, l, tip / n)`` before the
        grid (None: ``feed_mm``, joints given).
    """

    points_mm: np.ndarray
    rotation: np.ndarray
    origin_mm: np.ndarray
    n: int
    feed_mm: float
    length_mm: float
    input_points_mm: np.ndarray = field(repr=False)
    target_feed_mm: float | None = None

    @property
    def target_length_mm(self) -> float:
        """Arc length of the target the n joints cover (n x ``target_feed_mm``), mm."""
        return self.n * (self.feed_mm if self.target_feed_mm is None else self.target_feed_mm)

    @property
    def feeds_mm(self) -> np.ndarray:
        """(n,) float, mm: every segment fed by ``feed_mm``."""
        return np.full(self.n, self.feed_mm)

    def provenance(self) -> dict[str, Any]:
        """Plain-JSON description of the input and its resampling."""
        return {
            "n_input_points": int(self.input_points_mm.shape[0]),
            "length_mm": self.length_mm,
            "n_segments": self.n,
            "feed_mm": self.feed_mm,
            "target_feed_mm": self.feed_mm if self.target_feed_mm is None
            else self.target_feed_mm,
            "input_first_point_mm": self.origin_mm.tolist(),
            "unused_tail_mm": max(0.0, self.length_mm - self.target_length_mm),
        }


def load_target_csv(path: str | os.PathLike) -> np.ndarray:
    """Read a target polyline from a CSV file with columns x, y, z in mm.

    A header line is optional; if present it must name the columns x, y and z, or
    x_mm, y_mm and z_mm as plan-tip writes them (any order, case-insensitive; other
    columns are ignored). Blank lines and lines starting
    with ``#`` are skipped. Separators: comma (whitespace around values is allowed).

    Returns
    -------
    (m, 3) float ndarray, mm, in file order (base first).

    Raises
    ------
    TargetError
        The file cannot be read, or a line is malformed (the message names the line).
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise TargetError(f"target {p}: file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise TargetError(f"target {p}: cannot read ({exc})") from None
    rows = [
        (i + 1, [c.strip() for c in row])
        for i, row in enumerate(csv.reader(text.splitlines()))
        if row and any(c.strip() for c in row) and not row[0].lstrip().startswith("#")
    ]
    if not rows:
        raise TargetError(f"target {p}: no data; expected lines 'x,y,z' in mm")
    columns = (0, 1, 2)
    first_line, first = rows[0]
    if not _all_numbers(first):
        # x or x_mm (the tool's own target.csv says x_mm,y_mm,z_mm)
        names = [c.lower().removesuffix("_mm") for c in first]
        if not {"x", "y", "z"} <= set(names):
            raise TargetError(
                f"target {p}, line {first_line}: header {first!r} must name the columns "
                "x, y, z or x_mm, y_mm, z_mm (or leave the header out and give three numbers "
                "per line)")
        columns = (names.index("x"), names.index("y"), names.index("z"))
        rows = rows[1:]
        width = len(names)
    else:
        width = 3
    points = []
    for line, row in rows:
        if len(row) != width:
            raise TargetError(f"target {p}, line {line}: expected {width} comma-separated "
                              f"values, got {len(row)}")
        try:
            xyz = [float(row[c]) for c in columns]
        except ValueError:
            raise TargetError(f"target {p}, line {line}: x, y, z must be numbers (mm), got "
                              f"{[row[c] for c in columns]!r}") from None
        if not all(math.isfinite(v) for v in xyz):
            raise TargetError(f"target {p}, line {line}: non-finite coordinate {xyz!r}")
        points.append(xyz)
    if len(points) < 2:
        raise TargetError(f"target {p}: {len(points)} point(s); a target needs at least 2")
    return np.array(points, dtype=float)


def _all_numbers(cells: list[str]) -> bool:
    try:
        [float(c) for c in cells]
    except ValueError:
        return False
    return True


def rotation_to_z(direction: np.ndarray) -> np.ndarray:
    """The minimal rotation taking ``direction`` (3,) onto +z; (3, 3)."""
    d = check_vector("shaft_direction", direction, 3)
    norm = float(np.linalg.norm(d))
    if norm == 0.0:
        raise TargetError("shaft_direction: zero vector; give the shaft's direction "
                          "(base to tip) as a non-zero 3-vector")
    d = d / norm
    ez = np.array([0.0, 0.0, 1.0])
    axis = np.cross(d, ez)
    s, c = float(np.linalg.norm(axis)), float(d @ ez)
    if s < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    k = axis / s
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + s * kx + (1 - c) * kx @ kx


def validate_target(points: Any) -> np.ndarray:
    """Check a target polyline: finite (m, 3), no repeated consecutive points.

    Returns
    -------
    (m, 3) float ndarray, mm (a copy).
    """
    try:
        pts = check_points("target", points)
    except InvalidValueError as exc:
        raise TargetError(str(exc)) from None
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    scale = max(1.0, float(np.max(np.abs(pts))))
    repeated = np.flatnonzero(seg <= REPEAT_TOLERANCE * scale)
    if repeated.size == seg.size:
        raise TargetError("target: fewer than 2 distinct points (zero length); a target "
                          "needs a polyline of positive length, base first")
    if repeated.size:
        i = int(repeated[0])
        raise TargetError(f"target: points {i} and {i + 1} (0-based rows) repeat the same "
                          f"point {pts[i].tolist()}; remove repeated points "
                          f"({repeated.size} found)")
    return pts


def prepare_target(
    points: Any,
    *,
    segment_length_mm: float,
    tip_length_mm: float,
    limits: HardwareLimits,
    shaft_direction: np.ndarray | None = None,
    joints: bool = False,
) -> PreparedTarget:
    """Validate, resample by arc length and move a target into the base frame.

    Parameters
    ----------
    points : (m, 3) array_like, mm, base first
    segment_length_mm : float, mm
        Nominal segment length l; n = ceil(length / l - 0.05), so that a target at
        most 5 % of a segment longer than n l (float round-off, measurement noise) is
        still n segments; feeds are ``min(length / n, l)``, the target compared at the
        arc lengths ``j * feed`` (any tail beyond n l is left unused and reported).
    tip_length_mm : float, mm
        Shapeable tip length; longer targets are refused.
    limits : HardwareLimits
        The feed length / n must lie inside its feed range.
    shaft_direction : (3,) float, optional
        Direction of the straight shaft at the base in the input frame (anatomy
        targets); the target is rotated so that it maps to +z. Default: the input is
        already in the base frame (shaft along +z) and is only translated.
    joints : bool
        The m points are the joints p_(n+1) .. p_1 themselves (measured joint
        positions, n = m - 1): used as given, not resampled, every feed l. Each chord
        must be within 50 % of l.

    Returns
    -------
    PreparedTarget

    Raises
    ------
    TargetError
        Degenerate input (NaN, fewer than 2 distinct points, repeated points, zero
        length), too long for the tip, or a feed outside the hardware range.
    """
    pts = validate_target(points)
    length = float(arc_length(pts)[-1])
    rotation = np.eye(3) if shaft_direction is None else rotation_to_z(shaft_direction)
    origin = pts[0].copy()
    if joints:
        return _as_joints(pts, length, segment_length_mm, tip_length_mm, limits, rotation)
    slack = SEGMENT_COUNT_TOLERANCE * segment_length_mm
    if length > tip_length_mm + slack:
        raise TargetError(f"target: length {length:.6g} mm exceeds the shapeable tip "
                          f"({tip_length_mm:g} mm); shorten the target or use a wire with a "
                          "longer tip (plan-tip: a --profile whose [wire] tip_length_mm is "
                          "longer)")
    if length < 0.1:  # a 20 mm tip written in metres is 0.02 long
        raise TargetError(f"target: length {length:.6g} mm is far too short for a wire tip; "
                          "targets are in mm: is the file in metres? multiply by 1000")
    n = max(1, math.ceil(length / segment_length_mm - SEGMENT_COUNT_TOLERANCE))
    # equal feeds length / n, but never more than l: a target up to the tolerance longer
    # than n l (measurement noise) is compared over its first n l, the tail left unused
    target_feed = min(length / n, segment_length_mm, tip_length_mm / n)
    # on the stage's grid: the nearest step (a target of 19.99999985 mm in 10 segments
    # is fed 2 mm, not 1.996875), the one below only where the tip would be exceeded;
    # the plan is compared with the target at j * target_feed, the target as given
    feed = limits.feed_nearest_grid(target_feed)
    if n * feed > tip_length_mm + LENGTH_TOLERANCE_MM:
        feed = limits.feed_on_grid(target_feed)
    tol = LENGTH_TOLERANCE_MM
    if not limits.feed_min_mm - tol <= feed <= limits.feed_max_mm + tol:
        raise TargetError(
            f"target: length {length:.6g} mm in {n} segment(s) needs feeds of {feed:.6g} mm, "
            f"outside the hardware feed range [{limits.feed_min_mm:g}, "
            f"{limits.feed_max_mm:g}] mm; change the segment length or the target")
    resampled = resample_at_arc_length(pts, np.arange(n + 1) * target_feed)
    working = (resampled - origin) @ rotation.T
    working[0] = 0.0
    return PreparedTarget(working, rotation, origin, n, feed, length, pts, target_feed)


def _as_joints(pts: np.ndarray, length: float, l: float, tip_length_mm: float,
               limits: HardwareLimits, rotation: np.ndarray) -> PreparedTarget:
    n = pts.shape[0] - 1
    chords = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    bad = np.flatnonzero(np.abs(chords - l) > 0.5 * l)
    if bad.size:
        i = int(bad[0])
        raise TargetError(f"target (joints): chord {i} (points {i} and {i + 1}) is "
                          f"{chords[i]:.4g} mm, not within 50 % of the segment length "
                          f"{l:g} mm; give the joints at the segment length, or leave the "
                          "joints option off to resample by arc length")
    if n * l > tip_length_mm + LENGTH_TOLERANCE_MM:
        raise TargetError(f"target (joints): {n} segments of {l:g} mm exceed the shapeable "
                          f"tip ({tip_length_mm:g} mm)")
    tol = LENGTH_TOLERANCE_MM
    if not limits.feed_min_mm - tol <= l <= limits.feed_max_mm + tol:
        raise TargetError(f"target (joints): feeds of {l:g} mm are outside the hardware "
                          f"feed range [{limits.feed_min_mm:g}, {limits.feed_max_mm:g}] mm")
    working = (pts - pts[0]) @ rotation.T
    working[0] = 0.0
    return PreparedTarget(working, rotation, pts[0].copy(), n, float(l), length, pts)

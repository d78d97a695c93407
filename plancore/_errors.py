"""Exceptions and input validators shared by every tipplan package.

Every error a user can cause derives from :class:`TipplanError`, so a front end (the
CLI) can print its message as one line and exit non-zero, while programming errors
still surface as tracebacks.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np


class TipplanError(Exception):
    """Base class of every error caused by user input, files or hardware."""


class InvalidValueError(TipplanError, ValueError):
    """A value is outside its allowed range; the message names field, value and range."""


def fail(field: str, value: object, allowed: str) -> InvalidValueError:
    """Build the standard out-of-range error: ``field = value; allowed: ...``."""
    return InvalidValueError(f"{field} = {value!r} is invalid; allowed: {allowed}")


def check_finite_scalar(
    field: str,
    value: float,
    *,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    high_open: bool = False,
) -> float:
    """Return ``value`` as float if it is finite and inside [low, high] (or open ends).

    Raises
    ------
    InvalidValueError
        Naming the field, the value and the allowed interval.
    """
    lo_br = "(" if low_open else "["
    hi_br = ")" if high_open else "]"
    allowed = (
        f"a finite number in {lo_br}{'-inf' if low is None else low}, "
        f"{'inf' if high is None else high}{hi_br}"
    )
    if isinstance(value, (str, bytes, bool)):  # "3" or true in a file is not a number
        raise fail(field, value, allowed + " (a number, not text or true/false)")
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise fail(field, value, allowed) from None
    if not math.isfinite(x):
        raise fail(field, value, allowed)
    if low is not None and (x < low or (low_open and x == low)):
        raise fail(field, value, allowed)
    if high is not None and (x > high or (high_open and x == high)):
        raise fail(field, value, allowed)
    return x


def check_int(field: str, value: int, *, low: int | None = None, high: int | None = None) -> int:
    """Return ``value`` as int if it is an integer inside [low, high]."""
    allowed = f"an integer in [{'-inf' if low is None else low}, {'inf' if high is None else high}]"
    if isinstance(value, (str, bytes, bool)):  # "3" or true in a file is not a number
        raise fail(field, value, allowed + " (a number, not text or true/false)")
    try:
        as_float = float(value)
    except (TypeError, ValueError):
        raise fail(field, value, allowed) from None
    if not math.isfinite(as_float) or as_float != int(as_float):
        raise fail(field, value, allowed)
    x = int(as_float)
    if (low is not None and x < low) or (high is not None and x > high):
        raise fail(field, value, allowed)
    return x


def check_points(field: str, points: Sequence | np.ndarray, *, min_points: int = 2) -> np.ndarray:
    """Validate a polyline.

    Parameters
    ----------
    points : (m, 3) array_like, mm

    Returns
    -------
    (m, 3) float ndarray, a copy.
    """
    try:
        arr = np.array(points, dtype=float)
    except (TypeError, ValueError):
        raise InvalidValueError(f"{field}: expected an (m, 3) array of numbers") from None
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise InvalidValueError(f"{field}: expected shape (m, 3), got {arr.shape}")
    if arr.shape[0] < min_points:
        raise InvalidValueError(
            f"{field}: expected at least {min_points} points, got {arr.shape[0]}"
        )
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise InvalidValueError(f"{field}: non-finite value at row {bad[0]}, column {bad[1]}")
    return arr


def check_vector(field: str, values: Sequence | np.ndarray, n: int | None = None) -> np.ndarray:
    """Validate a finite 1-D vector, optionally of length ``n``; returns a float copy."""
    try:
        arr = np.array(values, dtype=float)
    except (TypeError, ValueError):
        raise InvalidValueError(f"{field}: expected a 1-D array of numbers") from None
    if arr.ndim != 1:
        raise InvalidValueError(f"{field}: expected a 1-D array, got shape {arr.shape}")
    if n is not None and arr.shape[0] != n:
        raise InvalidValueError(f"{field}: expected {n} values, got {arr.shape[0]}")
    if not np.all(np.isfinite(arr)):
        i = int(np.argwhere(~np.isfinite(arr))[0][0])
        raise InvalidValueError(f"{field}[{i}] = {arr[i]!r} is invalid; allowed: a finite number")
    return arr

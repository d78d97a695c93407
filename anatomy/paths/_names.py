"""Path names ``a_b``: two end names (letters, digits, '-') joined by one '_'."""

from __future__ import annotations

import re

from .._errors import PathNameError

# an end name: a landmark's or a port's (landmark files may hold others; a path cannot
# name them)
NAME_RE = re.compile(r"^[A-Za-z0-9-]+$")
PORT_RE = re.compile(r"^port(\d+)$")


def parse_path_name(name: str) -> tuple[str, str]:
    """``"ica_pcom"`` -> ``("ica", "pcom")``; names are compared in lower case.

    Raises
    ------
    PathNameError
        Unless the name is exactly two valid end names separated by one underscore.
    """
    text = str(name).strip()
    parts = text.split("_")
    if len(parts) != 2 or not all(NAME_RE.match(p) for p in parts):
        raise PathNameError(f"path {name!r} is invalid: write FROM_TO with two landmark or "
                            "port names (letters, digits, '-'), e.g. ica_pcom or port0_port3")
    a, b = (p.lower() for p in parts)
    if a == b:
        raise PathNameError(f"path {name!r} starts and ends at the same place")
    return a, b


def port_number(name: str) -> int | None:
    """``"port3"`` -> 3, anything else -> None."""
    m = PORT_RE.match(name)
    return int(m.group(1)) if m else None


# the phantom's landmark names (and 3D Slicer markups that follow them) in words; a name
# ending in "-r" is on the patient's right, the same name without it on the left
_VESSELS = {"ica": "ICA", "pcom": "PComm", "mca": "MCA", "aca": "ACA", "pca": "PCA",
            "ophthalmic": "ophthalmic artery", "acha": "AChA", "basilar": "basilar artery",
            "acom": "AComm"}
_MIDLINE = frozenset({"basilar", "acom"})
RIGHT_SUFFIX = "-r"
SIDE_RULE = "a name without -r is the left side, with -r the right"


def end_side(end: str) -> str | None:
    """``"ica-r"`` -> ``"right"``, ``"ica"`` -> ``"left"``, ``"basilar"`` -> ``"midline"``;
    None for a name that is not a known vessel (a port, a user's landmark)."""
    key = end.lower()
    right = key.endswith(RIGHT_SUFFIX)
    base = key[: -len(RIGHT_SUFFIX)] if right else key
    if base not in _VESSELS:
        return None
    if base in _MIDLINE:
        return "midline"
    return "right" if right else "left"


def end_words(end: str) -> str | None:
    """``"pcom-r"`` -> ``"right PComm"``, ``"basilar"`` -> ``"basilar artery"``; None for
    an unknown name."""
    side = end_side(end)
    if side is None:
        return None
    key = end.lower()
    base = key[: -len(RIGHT_SUFFIX)] if key.endswith(RIGHT_SUFFIX) else key
    return _VESSELS[base] if side == "midline" else f"{side} {_VESSELS[base]}"


def path_words(name: str) -> str:
    """A path name in words with its side: ``"left ICA to left PComm"``.

    Unknown end names (ports, a user's landmarks) are kept as they are, with a note that
    the name does not say the side.
    """
    a, b = parse_path_name(name)
    wa, wb = end_words(a), end_words(b)
    if wa is None or wb is None:
        return (f"{wa or a} to {wb or b}; the name does not say the side: read it from the "
                "R/L letters of the views")
    return f"{wa} to {wb}"


def path_side(name: str) -> str | None:
    """The side a path ends on ("left", "right", "midline"), or None if the name does
    not say it."""
    return end_side(parse_path_name(name)[1])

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

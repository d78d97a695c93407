"""The tip window: the stretch of the path the shaped tip must follow.

Default rule: the window's distal end lies ``DEFAULT_INTO_BRANCH_MM`` (5 mm) into the
target branch past the last bifurcation on the path (for ica_pcom: 5 mm into the PComm
past its origin on the ICA), clipped to the path's end; with no bifurcation on the path
it is the path's end. The window spans the shapeable tip length proximally from there.
``window_end_mm`` (arc length from the path's start; negative counts back from its end)
and ``tip_length_mm`` override.
"""

from __future__ import annotations

from dataclasses import dataclass

from .._errors import TargetWindowError
from ..centerlines import NetworkPath

DEFAULT_INTO_BRANCH_MM = 5.0
DEFAULT_TIP_LENGTH_MM = 20.0


@dataclass(frozen=True)
class TipWindow:
    """Arc lengths along the path (mm) of the window's proximal and distal ends.

    rule : how the distal end was chosen; bifurcation_s : arc length of the last
    bifurcation on the path (None if there is none); clipped : the default end was
    past the path's end and was clipped to it
    """

    s_start: float
    s_end: float
    rule: str
    bifurcation_s: float | None
    clipped: bool = False

    @property
    def length(self) -> float:
        return self.s_end - self.s_start

    def to_dict(self) -> dict:
        return {"s_start_mm": round(self.s_start, 4), "s_end_mm": round(self.s_end, 4),
                "length_mm": round(self.length, 4), "rule": self.rule,
                "last_bifurcation_s_mm": None if self.bifurcation_s is None
                else round(self.bifurcation_s, 4), "clipped_to_path_end": self.clipped}


def tip_window(path: NetworkPath, *, tip_length_mm: float = DEFAULT_TIP_LENGTH_MM,
               window_end_mm: float | None = None,
               into_branch_mm: float = DEFAULT_INTO_BRANCH_MM) -> TipWindow:
    """Choose the window on ``path`` (see the module docstring for the rule).

    Raises
    ------
    TargetWindowError
        When the window does not fit between the path's start and its end.
    """
    L = path.length
    if not tip_length_mm > 0:
        raise TargetWindowError(f"tip length {tip_length_mm!r} mm is invalid; allowed: > 0")
    bif = [s for s, _n, deg in path.junctions if deg >= 3]
    last = bif[-1] if bif else None
    clipped = False
    if window_end_mm is not None:
        end = float(window_end_mm) if window_end_mm >= 0 else L + float(window_end_mm)
        if not 0 < end <= L + 1e-9:
            raise TargetWindowError(f"window end {window_end_mm:g} mm is off the path (its "
                                    f"length is {L:.1f} mm); allowed: 0 < end <= {L:.1f}, or "
                                    "negative to count back from the end")
        rule = f"window end given: {end:.2f} mm from the path's start"
    elif last is not None:
        end = last + into_branch_mm
        rule = (f"{into_branch_mm:g} mm into the target branch past the last bifurcation "
                f"(at {last:.2f} mm)")
        if end > L:
            end, clipped = L, True
            rule += "; clipped to the path's end"
    else:
        end = L
        rule = "no bifurcation on the path: the path's end"
    end = min(end, L)
    start = end - float(tip_length_mm)
    if start < -1e-9:
        raise TargetWindowError(f"the {tip_length_mm:g} mm tip does not fit: only {end:.1f} mm "
                                "of path lie proximal to the window's end; start the path "
                                f"further back or use --tip-length {max(end, 0.0):.1f}")
    return TipWindow(max(start, 0.0), end, rule, last, clipped)

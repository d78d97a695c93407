"""The seed paper's Table I and the calibration figures it rests on, as data.

Source: the seed paper (``../shared/seed/000_2e2273b077b2a463.txt``), section
"Experimental Validation": subsection "Calibration" (three fresh ARROW wires, n = 10,
l = 2.0 mm, mean chord 18.7 +/- 0.21 mm, quoted theta ~ 6.89 deg) and Table I
("Errors between measured and modeled shapes extracted using visual analysis of the
pictures", subsection "Model Validation"). The numbers are per-joint planar errors e_k,
k = 1..n, of one photographed wire per shape, as min-max and mean, in mm.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._errors import InvalidValueError

#: the four planar shapes of Table I, in the paper's row order
TABLE_SHAPES: tuple[str, ...] = ("C", "S", "Angled", "Hook")
#: the statistics of one Table I row, in the order used by every 12-vector here
ROW_STATS: tuple[str, ...] = ("min", "max", "mean")

PAPER_SOURCE = ("seed paper 000_2e2273b077b2a463, section 'Experimental Validation', "
                "Table I 'Errors between measured and modeled shapes extracted using visual "
                "analysis of the pictures' (min-max and mean of e_k, mm)")
PAPER_CALIBRATION_SOURCE = ("seed paper 000_2e2273b077b2a463, section 'Experimental "
                            "Validation', subsection 'Calibration'")

#: the bend per pinch the paper quotes and planned its shapes with, deg (edge value)
PAPER_THETA_DEG = 6.89
PAPER_THETA_RAD = math.radians(PAPER_THETA_DEG)
#: mean end-to-end chord of the calibration arc, mm, and its quoted spread, mm
PAPER_CHORD_MM = 18.7
PAPER_CHORD_SD_MM = 0.21
#: number of fresh wires the chord was measured on
PAPER_CHORD_TRIALS = 3
PAPER_N_SEGMENTS = 10
PAPER_SEGMENT_LENGTH_MM = 2.0
PAPER_PINCHES = 1
#: the CBX-1605 stage's +/-0.003 mm positioning accuracy, read as a 1-sigma feed error, mm
FEED_SIGMA_MM = 0.003

_PAPER_ROWS = {
    "C": (0.04, 0.52, 0.33),
    "S": (0.33, 1.68, 0.70),
    "Angled": (0.17, 0.90, 0.61),
    "Hook": (0.15, 1.37, 0.59),
}
_PAPER_OVERALL_MEAN = 0.56


@dataclass(frozen=True)
class ErrorTable:
    """A table in the format of the paper's Table I.

    Attributes
    ----------
    rows : dict shape name -> (min, max, mean), mm
    overall_mean : float, mm
        As printed (the paper's 0.56 is the mean of its four row means, rounded).
    source : str
        Where the numbers come from.
    """

    rows: dict[str, tuple[float, float, float]]
    overall_mean: float
    source: str
    notes: dict[str, Any] = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        rows = {}
        for name, values in self.rows.items():
            arr = np.asarray(values, dtype=float).reshape(-1)
            if arr.shape != (3,) or not np.all(np.isfinite(arr)):
                raise InvalidValueError(f"table row {name!r}: expected three finite numbers "
                                        f"(min, max, mean) in mm, got {values!r}")
            rows[str(name)] = (float(arr[0]), float(arr[1]), float(arr[2]))
        object.__setattr__(self, "rows", rows)
        object.__setattr__(self, "overall_mean", float(self.overall_mean))

    @property
    def shapes(self) -> tuple[str, ...]:
        return tuple(self.rows)

    def vector(self, shapes: tuple[str, ...] | None = None) -> np.ndarray:
        """(3 * len(shapes),) float, mm: min, max, mean per shape, shapes in order."""
        names = self.shapes if shapes is None else tuple(shapes)
        missing = [s for s in names if s not in self.rows]
        if missing:
            raise InvalidValueError(f"table has no row for {missing}; rows: {list(self.rows)}")
        return np.array([v for s in names for v in self.rows[s]], dtype=float)

    def labels(self, shapes: tuple[str, ...] | None = None) -> list[str]:
        names = self.shapes if shapes is None else tuple(shapes)
        return [f"{s}.{stat}" for s in names for stat in ROW_STATS]

    def subset(self, shapes: tuple[str, ...]) -> ErrorTable:
        """The rows for ``shapes`` only; overall mean recomputed from their means."""
        self.vector(shapes)  # validates names
        rows = {s: self.rows[s] for s in shapes}
        return ErrorTable(rows, float(np.mean([r[2] for r in rows.values()])),
                          self.source, dict(self.notes))

    def to_dict(self) -> dict[str, Any]:
        return {
            "source": self.source,
            "rows_mm": {s: {"min": r[0], "max": r[1], "mean": r[2]}
                        for s, r in self.rows.items()},
            "overall_mean_mm": self.overall_mean,
            **({"notes": self.notes} if self.notes else {}),
        }


def paper_table_i() -> ErrorTable:
    """The paper's Table I (mm), with its source named."""
    return ErrorTable(dict(_PAPER_ROWS), _PAPER_OVERALL_MEAN, PAPER_SOURCE,
                      {"measurement": "planar, from photographs, one wire per shape, "
                                      "at the n joints after alignment to a common base frame",
                       "planned_theta_deg": PAPER_THETA_DEG})

"""What the wire will do, and the plan that does it best: executed results, robust choice.

- :func:`choose_robust`: Monte Carlo of a plan's open-loop execution under the
  execution-noise model (RMS mean and p95, the 5th-percentile clearance along the whole
  wire, the probability of wall contact) and, by default, the choice among the search's
  runners-up by that executed criterion (:mod:`._choice`);
- :func:`simulate_executed` and :func:`standard_draws`: the vectorised Monte Carlo itself
  (:mod:`._executed`);
- :func:`summary_lines`, :func:`report_rows`, :func:`row_fields`: the text a person
  reads (CLI summary, report sidebar, cohort rows), from the plan document's
  ``executed`` field (:mod:`._text`).

The default noise is :data:`plancore.execution.TABLE_I_NOISE` (a robot profile may
override it). Units mm and rad; percentages and degrees only in text.
"""

from ._choice import (
    CLOSED_LOOP_HINT,
    CRITERION,
    RMS_TOLERANCE,
    CandidateScore,
    ExecutedOptions,
    RobustOutcome,
    alternative_plan,
    choose_robust,
    pick,
)
from ._executed import (
    CONTACT_CLEARANCE_MM,
    DEFAULT_SAMPLES,
    MC_SPACING_MM,
    ExecutedStats,
    lumen_in_plan_frame,
    simulate_executed,
    standard_draws,
    wilson_interval,
)
from ._text import report_rows, row_fields, summary_lines

__all__ = [
    "CLOSED_LOOP_HINT",
    "CONTACT_CLEARANCE_MM",
    "CRITERION",
    "DEFAULT_SAMPLES",
    "MC_SPACING_MM",
    "RMS_TOLERANCE",
    "CandidateScore",
    "ExecutedOptions",
    "ExecutedStats",
    "RobustOutcome",
    "alternative_plan",
    "choose_robust",
    "lumen_in_plan_frame",
    "pick",
    "report_rows",
    "row_fields",
    "simulate_executed",
    "standard_draws",
    "summary_lines",
    "wilson_interval",
]

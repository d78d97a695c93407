"""The inverse planner: target -> executable roll-bend-advance commands.

A CasADi/IPOPT NLP over relaxed bend vectors (built once per n, the target a parameter),
rounding to integer counts with multi-start roll polishing and a local search, an exact
mode for n <= 6, rolls on the hardware grid with the global roll about the shaft
reported separately. Units: mm and rad. See ``Planner.plan`` and ``plan_tip``.
"""

from ._align import Alignment, kabsch
from ._exact import EXACT_MAX_SEGMENTS
from ._lra import lra_commands, lra_conversion
from ._lumen import Lumen, LumenModel, LumenPenalty
from ._nlp import NlpOptions
from ._planner import ALIGN_MODES, EFFORT_MODES, Planner, PlannerOptions, plan_tip
from ._result import PlanResult, SolverStats
from ._segments import AUTO_ATOL_MM, AUTO_RTOL, SegmentLayout, choose_segments, resolve_segments
from ._target import PreparedTarget, TargetError, load_target_csv, prepare_target

__all__ = [
    "ALIGN_MODES",
    "AUTO_ATOL_MM",
    "AUTO_RTOL",
    "EFFORT_MODES",
    "EXACT_MAX_SEGMENTS",
    "Alignment",
    "Lumen",
    "LumenModel",
    "LumenPenalty",
    "NlpOptions",
    "PlanResult",
    "Planner",
    "PlannerOptions",
    "PreparedTarget",
    "SegmentLayout",
    "SolverStats",
    "TargetError",
    "choose_segments",
    "kabsch",
    "load_target_csv",
    "lra_commands",
    "lra_conversion",
    "plan_tip",
    "prepare_target",
    "resolve_segments",
]

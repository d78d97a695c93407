"""The planner's result and the versioned plan document it serialises to."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from importlib import metadata
from typing import Any

import numpy as np

from .._errors import InvalidValueError
from ..metrics import ShapeErrors
from ..plandoc import CHECKSUM_FIELD, PlanFormatError, check_agreement, seal, verify
from ..types import Calibration, CommandSequence, HardwareLimits, Wire
from ._align import Alignment

# top-level fields of the plan document that the planner itself writes
_PLANNER_FIELDS = (
    "format", "version", CHECKSUM_FIELD, "wire", "calibration", "limits", "commands",
    "global_roll_rad", "global_roll_deg", "alignment", "predicted_points_mm",
    "target_points_mm", "errors", "relaxed_rms_mm", "rounding", "solver", "target",
    "planner", "created_by", "lumen", "feeds",
)


def created_by() -> str:
    """``"tipplan <version> plancore.planner"``."""
    try:
        version = metadata.version("tipplan")
    except metadata.PackageNotFoundError:
        version = "unknown"
    return f"tipplan {version} plancore.planner"


@dataclass(frozen=True)
class SolverStats:
    """What the solvers did.

    Attributes
    ----------
    status : str
        IPOPT return status of the best relaxed start.
    iterations : int
        IPOPT iterations of the best relaxed start.
    best_start : int
        Which relaxed start won (0 = the LRA conversion, 1 = random, 2 = jittered LRA...).
    nlp_solves : int
        IPOPT solves in total (starts, rigid rounds, the lower-bound re-solve).
    nlp_iterations : int
        IPOPT iterations in total.
    candidates : int
        Count vectors whose rolls were polished (rounding and local search).
    local_search_moves : int
    exact : bool
        Whether the exact mode ran.
    exact_vectors : int
        Count vectors the exact mode enumerated (0 if it did not run).
    objective_rms_mm : float, mm
        sqrt of the final objective (equals the RMS error for ``align="base"``; the
        rigid fit also counts the base point).
    stage_times_s : dict of str to float, s
    wall_time_s : float, s
        Total planning time.
    cpu_time_s : float, s
        CPU time of the planning process over the same span (all threads): the plan's
        cost on an otherwise idle machine, when other work slows the wall clock.
    """

    status: str
    iterations: int
    best_start: int
    nlp_solves: int
    nlp_iterations: int
    candidates: int
    local_search_moves: int
    exact: bool
    exact_vectors: int
    objective_rms_mm: float
    stage_times_s: dict[str, float] = field(default_factory=dict)
    wall_time_s: float = 0.0
    cpu_time_s: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        return {
            "status": self.status, "iterations": self.iterations,
            "best_start": self.best_start,
            "nlp_solves": self.nlp_solves, "nlp_iterations": self.nlp_iterations,
            "candidates": self.candidates, "local_search_moves": self.local_search_moves,
            "exact": self.exact, "exact_vectors": self.exact_vectors,
            "objective_rms_mm": self.objective_rms_mm,
            "stage_times_s": dict(self.stage_times_s), "wall_time_s": self.wall_time_s,
            "cpu_time_s": self.cpu_time_s,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> SolverStats:
        return cls(str(d["status"]), int(d["iterations"]), int(d["best_start"]),
                   int(d["nlp_solves"]),
                   int(d["nlp_iterations"]), int(d["candidates"]),
                   int(d["local_search_moves"]), bool(d["exact"]), int(d["exact_vectors"]),
                   float(d["objective_rms_mm"]),
                   {str(k): float(v) for k, v in d["stage_times_s"].items()},
                   float(d["wall_time_s"]), float(d.get("cpu_time_s", 0.0)))


@dataclass(frozen=True)
class PlanResult:
    """An executable plan and how well it reproduces the target.

    Attributes
    ----------
    commands : CommandSequence
        Integer counts in 0..M, rolls on the hardware roll grid (rad), feeds (mm);
        segment 1 (most distal) first.
    wire, calibration, limits : the values it was planned with.
    alignment : Alignment
        Target frame -> plan frame, and the global roll gamma.
    predicted_points_mm : (n+1, 3) float, mm
        Forward model of ``commands`` in the plan frame, base first.
    target_points_mm : (n+1, 3) float, mm
        The resampled target in the plan frame, base first.
    errors : ShapeErrors
        Per-point errors at the joints p_n .. p_1 (base left out), min/max/mean/RMS.
    relaxed_rms_mm : float, mm
        RMS of the best relaxed optimum found (continuous counts): a lower bound on what
        rounding can reach when it is the global relaxed optimum.
    rounding : dict
        Baseline figures: ``naive_rms_mm`` (relaxed then naive rounding, rolls as
        relaxed) and ``naive_polished_rms_mm`` (naive rounding then roll polish); and
        ``exact_rms_mm`` when the exact mode ran.
    solver : SolverStats
    target : dict
        Provenance of the target (source, length, resampling, ...).
    planner : dict
        Options used.
    created_by : str
    extras : dict
        Extra top-level document fields (profile, anatomy, ...).
    lumen : dict or None
        With a lumen: the clearance along the whole wire (``clearance_along_wire``:
        arc lengths and clearances, mm), ``min_clearance_mm``, the ``narrowest`` point,
        ``required_clearance_mm``, ``feasible``, ``violation_mm`` and the
        ``active_constraints`` (see :func:`._constrained.lumen_report`).
    feeds_report : dict or None
        With free feeds or a lumen: the continuous and grid feeds and the loss of
        putting them on the stage grid (document field ``feeds``).
    alternatives : tuple of planner Alternative
        The run's runners-up on the hardware grid (other count vectors of the search,
        :mod:`._alternatives`), for :mod:`plancore.robust`; not part of the document
        (empty after :meth:`from_document`).
    """

    commands: CommandSequence
    wire: Wire
    calibration: Calibration
    limits: HardwareLimits
    alignment: Alignment
    predicted_points_mm: np.ndarray
    target_points_mm: np.ndarray
    errors: ShapeErrors
    relaxed_rms_mm: float
    rounding: dict[str, Any]
    solver: SolverStats
    target: dict[str, Any]
    planner: dict[str, Any]
    created_by: str = field(default_factory=created_by)
    extras: dict[str, Any] = field(default_factory=dict)
    lumen: dict[str, Any] | None = None
    feeds_report: dict[str, Any] | None = None
    alternatives: tuple[Any, ...] = field(default=(), compare=False, repr=False)

    def with_extras(self, **fields: Any) -> PlanResult:
        """A copy whose document carries extra top-level fields (profile, anatomy, ...).

        Extra fields are covered by the checksum and survive
        ``from_document(...).to_document()``; they may not shadow the planner's own.
        """
        clash = set(fields) & set(_PLANNER_FIELDS)
        if clash:
            raise InvalidValueError(f"extras: {sorted(clash)} are planner fields")
        return replace(self, extras={**self.extras, **fields})

    # people-facing views -------------------------------------------------------------
    @property
    def n(self) -> int:
        return self.commands.n

    @property
    def counts(self) -> tuple[int, ...]:
        return self.commands.counts

    @property
    def rolls_rad(self) -> tuple[float, ...]:
        return self.commands.rolls_rad

    @property
    def rolls_deg(self) -> tuple[float, ...]:
        return self.commands.rolls_deg

    @property
    def feeds_mm(self) -> tuple[float, ...]:
        return self.commands.feeds_mm

    @property
    def global_roll_rad(self) -> float:
        return self.alignment.global_roll_rad

    @property
    def global_roll_deg(self) -> float:
        return math.degrees(self.alignment.global_roll_rad)

    @property
    def rms_mm(self) -> float:
        return self.errors.rms

    @property
    def wall_time_s(self) -> float:
        return self.solver.wall_time_s

    @property
    def feasible(self) -> bool:
        """False when a lumen was given and no plan kept its clearance."""
        return self.lumen is None or bool(self.lumen.get("feasible", True))

    # the plan document ---------------------------------------------------------------
    def to_document(self) -> dict[str, Any]:
        """The sealed, versioned plan document (plain JSON data).

        ``wire``, ``calibration``, ``limits`` and ``commands`` are exactly the plancore
        types' ``to_dict``; the rest is what the planner adds (see
        :mod:`plancore.plandoc`). The SHA-256 is set by :func:`plancore.plandoc.seal`.
        """
        doc = {
            "wire": self.wire.to_dict(),
            "calibration": self.calibration.to_dict(),
            "limits": self.limits.to_dict(),
            "commands": self.commands.to_dict(),
            "global_roll_rad": self.global_roll_rad,
            "global_roll_deg": self.global_roll_deg,
            "alignment": self.alignment.to_dict(),
            "predicted_points_mm": self.predicted_points_mm.tolist(),
            "target_points_mm": self.target_points_mm.tolist(),
            "errors": self.errors.to_dict(),
            "relaxed_rms_mm": self.relaxed_rms_mm,
            "rounding": dict(self.rounding),
            "solver": self.solver.to_dict(),
            "target": dict(self.target),
            "planner": dict(self.planner),
            "created_by": self.created_by,
        }
        if self.lumen is not None:
            doc["lumen"] = self.lumen
        if self.feeds_report is not None:
            doc["feeds"] = self.feeds_report
        doc.update(self.extras)
        return seal(doc)

    @classmethod
    def from_document(cls, document: dict[str, Any]) -> PlanResult:
        """Rebuild a result from a plan document (verified first).

        ``PlanResult.from_document(doc).to_document() == doc`` for any document made by
        :meth:`to_document`.

        Raises
        ------
        PlanFormatError
            Malformed, wrong version, checksum mismatch, planner fields missing, or
            fields stored twice that disagree.
        """
        doc = check_agreement(verify(document))
        try:
            e = doc["errors"]
            errors = ShapeErrors(np.array(e["per_point_mm"], dtype=float), float(e["min_mm"]),
                                 float(e["max_mm"]), float(e["mean_mm"]), float(e["rms_mm"]))
            return cls(
                commands=CommandSequence.from_dict(doc["commands"]),
                wire=Wire.from_dict(doc["wire"]),
                calibration=Calibration.from_dict(doc["calibration"]),
                limits=HardwareLimits.from_dict(doc["limits"]),
                alignment=Alignment.from_dict(doc["alignment"]),
                predicted_points_mm=np.array(doc["predicted_points_mm"], dtype=float),
                target_points_mm=np.array(doc["target_points_mm"], dtype=float),
                errors=errors,
                relaxed_rms_mm=float(doc["relaxed_rms_mm"]),
                rounding=dict(doc["rounding"]),
                solver=SolverStats.from_dict(doc["solver"]),
                target=dict(doc["target"]),
                planner=dict(doc["planner"]),
                created_by=str(doc["created_by"]),
                extras={k: v for k, v in doc.items() if k not in _PLANNER_FIELDS},
                lumen=doc.get("lumen"), feeds_report=doc.get("feeds"),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise PlanFormatError(f"plan: not a planner result document ({exc!r}); it "
                                  "lacks the planner's fields") from None

"""Simulated Table I: plan with one bend per pinch, execute on noisy wire, compare.

How a Monte Carlo run maps onto Table I: the paper photographed ONE wire per shape and
reported the min, max and mean over that wire's n joint errors. A simulated wire gives
the same three statistics; over N simulated wires each statistic has a distribution.
The simulated table reports its expectation (the mean over wires) as the number to set
beside the paper's, plus its 5-50-95 % quantiles, so one can see whether the paper's
single wire is a typical draw. Each shape is executed on its own independent wires, as
in the paper (a fresh wire per shape).

Per-shape work is a picklable :class:`ShapeTask` run by the top-level function
:func:`run_shape_task`, so a caller can hand the tasks to a process pool
(``map_fn=pool.map``); each shape's random stream depends only on the run's entropy and
the shape's name, so results do not depend on which shapes run, in what order or where.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._errors import InvalidValueError, check_finite_scalar, check_int
from ..calibration import solve_chord
from ..execution import ExecutionNoise
from ..shapes import paper_shape
from ..types import CommandSequence
from ._batch import StandardDraws, chain_points_batch, execute_batch
from ._camera import joint_errors
from ._reference import (
    PAPER_CHORD_MM,
    PAPER_N_SEGMENTS,
    PAPER_PINCHES,
    PAPER_SEGMENT_LENGTH_MM,
    PAPER_THETA_RAD,
    TABLE_SHAPES,
    ErrorTable,
)

ProgressFn = Callable[[int], Any]
MapFn = Callable[[Callable[..., Any], Iterable[Any]], Iterable[Any]]
_QUANTILES = (0.05, 0.5, 0.95)
_STATS = ("min", "max", "mean", "rms")


def chord_root_theta_rad() -> float:
    """The bend per pinch the paper's chord implies: root at 18.7 mm, n = 10, l = 2 mm, rad."""
    return solve_chord(PAPER_CHORD_MM, PAPER_N_SEGMENTS, PAPER_SEGMENT_LENGTH_MM)


def shape_seed(entropy: int, shape: str) -> np.random.SeedSequence:
    """The random stream of one shape in a run: depends on the run's entropy and the name."""
    return np.random.SeedSequence([int(entropy), zlib.crc32(shape.lower().encode("utf-8"))])


def nominal_points(commands: CommandSequence, theta_rad: float) -> np.ndarray:
    """Noise-free shape of ``commands`` at ``theta_rad`` per pinch: (n+1, 3) float, mm."""
    rolls = np.asarray(commands.rolls_rad)[None]
    bends = theta_rad * np.asarray(commands.counts, dtype=float)[None]
    return chain_points_batch(rolls, bends, np.asarray(commands.feeds_mm)[None])[0]


@dataclass(frozen=True)
class ShapeTask:
    """Everything one shape's Monte Carlo run needs (picklable).

    Attributes
    ----------
    shape : str, a :data:`plancore.shapes.SHAPE_NAMES` name
    noise : ExecutionNoise, sigmas in rad and mm
    plan_theta_rad : float, rad, bend per pinch the prediction assumes
    true_theta_rad : float, rad, mean bend per pinch of the wires
    n_wires : int, simulated wires
    entropy : int, the run's seed entropy
    n, segment_length_mm, pinches : the shape's size (segments, mm, pinches per bend)
    n_examples : int, realised shapes kept for plotting
    measurement_sigma_mm : float, mm, camera measurement noise per joint and axis
        (0 in the paper-noise model; used by the diagnostic fit only)
    """

    shape: str
    noise: ExecutionNoise
    plan_theta_rad: float
    true_theta_rad: float
    n_wires: int
    entropy: int
    n: int = PAPER_N_SEGMENTS
    segment_length_mm: float = PAPER_SEGMENT_LENGTH_MM
    pinches: int = PAPER_PINCHES
    n_examples: int = 5
    measurement_sigma_mm: float = 0.0

    def commands(self) -> CommandSequence:
        return paper_shape(self.shape, n=self.n, pinches=self.pinches,
                           segment_length_mm=self.segment_length_mm)

    def draws(self) -> StandardDraws:
        rng = np.random.default_rng(shape_seed(self.entropy, self.shape))
        return StandardDraws.draw(self.commands(), self.n_wires, rng)


@dataclass(frozen=True)
class ShapeStats:
    """Monte Carlo errors of one shape.

    Attributes
    ----------
    shape : str
    predicted : (n+1, 3) float, mm, the model's prediction at the plan's theta
    bias_only : (n+1, 3) float, mm, the wire at the true mean theta without noise
    examples : (k, n+1, 3) float, mm, the first k realised wires
    joint_errors : (N, n) float, mm, camera-plane e at p_n .. p_1 (base to tip)
    joint_errors_3d : (N, n) float, mm, the same in 3D, without measurement noise
    chord_mm : (N,) float, mm, realised base-to-tip distance (3D) of each wire
    segment_length_mm : float, mm
    """

    shape: str
    predicted: np.ndarray
    bias_only: np.ndarray
    examples: np.ndarray
    joint_errors: np.ndarray
    joint_errors_3d: np.ndarray
    chord_mm: np.ndarray
    segment_length_mm: float

    @property
    def n_wires(self) -> int:
        return int(self.joint_errors.shape[0])

    @property
    def n_joints(self) -> int:
        return int(self.joint_errors.shape[1])

    def per_wire(self, stat: str) -> np.ndarray:
        """(N,) float, mm: one of min, max, mean, rms over each wire's joints."""
        e = self.joint_errors
        if stat == "min":
            return e.min(axis=1)
        if stat == "max":
            return e.max(axis=1)
        if stat == "mean":
            return e.mean(axis=1)
        if stat == "rms":
            return np.sqrt(np.mean(e**2, axis=1))
        raise InvalidValueError(f"stat = {stat!r} is invalid; allowed: one of {_STATS}")

    def expected(self, stat: str) -> float:
        """Mean over wires of a per-wire statistic, mm."""
        return float(self.per_wire(stat).mean())

    def standard_error(self, stat: str) -> float:
        """Monte Carlo standard error of :meth:`expected`, mm."""
        v = self.per_wire(stat)
        return float(v.std(ddof=1) / math.sqrt(v.size)) if v.size > 1 else 0.0

    def quantiles(self, stat: str, q: Sequence[float] = _QUANTILES) -> np.ndarray:
        return np.quantile(self.per_wire(stat), q)

    def fraction_at_most(self, stat: str, value: float) -> float:
        """Share of simulated wires whose statistic is <= ``value`` (the paper's percentile)."""
        return float(np.mean(self.per_wire(stat) <= value))

    def joint_quantiles(self, q: Sequence[float] = _QUANTILES) -> np.ndarray:
        """(len(q), n) float, mm: quantiles of e at each joint, base to tip."""
        return np.quantile(self.joint_errors, q, axis=0)

    @property
    def arc_length_mm(self) -> np.ndarray:
        """(n,) float, mm: nominal arc length of joints p_n .. p_1 from the base."""
        return self.segment_length_mm * np.arange(1, self.n_joints + 1)

    def to_dict(self, *, per_joint: bool = True) -> dict[str, Any]:
        d: dict[str, Any] = {"n_wires": self.n_wires}
        for stat in _STATS:
            qs = self.quantiles(stat)
            d[stat] = {"expected_mm": self.expected(stat),
                       "mc_standard_error_mm": self.standard_error(stat),
                       "q05_mm": float(qs[0]), "median_mm": float(qs[1]),
                       "q95_mm": float(qs[2])}
        d["max_3d"] = {"expected_mm": float(self.joint_errors_3d.max(axis=1).mean())}
        d["mean_3d"] = {"expected_mm": float(self.joint_errors_3d.mean(axis=1).mean())}
        d["chord_mm"] = {"mean": float(self.chord_mm.mean()),
                         "sd": float(self.chord_mm.std(ddof=1)) if self.n_wires > 1 else 0.0}
        if per_joint:
            jq = self.joint_quantiles()
            d["per_joint_base_to_tip"] = {
                "arc_length_mm": self.arc_length_mm.tolist(),
                "joint_k": list(range(self.n_joints, 0, -1)),
                "q05_mm": jq[0].tolist(), "median_mm": jq[1].tolist(),
                "q95_mm": jq[2].tolist(), "mean_mm": self.joint_errors.mean(axis=0).tolist(),
            }
        return d


def shape_errors_batch(commands: CommandSequence, draws: StandardDraws, noise: ExecutionNoise,
                       predicted: np.ndarray, true_theta_rad: float,
                       measurement_sigma_mm: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Realised shapes (N, n+1, 3) mm and camera-plane joint errors (N, n) mm.

    ``measurement_sigma_mm`` adds the camera's measurement noise to the measured joints
    (the base is the registration point and stays exact).
    """
    realised = execute_batch(commands, true_theta_rad, noise, draws)
    measured = realised
    if measurement_sigma_mm > 0:
        measured = realised.copy()
        measured[:, 1:] += measurement_sigma_mm * draws.camera
    return realised, joint_errors(predicted, measured)


def run_shape_task(task: ShapeTask) -> ShapeStats:
    """Monte Carlo run of one shape (top-level, so process pools can pickle it)."""
    commands = task.commands()
    predicted = nominal_points(commands, task.plan_theta_rad)
    realised, errors = shape_errors_batch(commands, task.draws(), task.noise, predicted,
                                          task.true_theta_rad, task.measurement_sigma_mm)
    return ShapeStats(
        shape=task.shape, predicted=predicted,
        bias_only=nominal_points(commands, task.true_theta_rad),
        examples=realised[: task.n_examples].copy(), joint_errors=errors,
        joint_errors_3d=np.linalg.norm(realised[:, 1:] - predicted[1:], axis=-1),
        chord_mm=np.linalg.norm(realised[:, -1], axis=1),
        segment_length_mm=task.segment_length_mm,
    )


@dataclass(frozen=True)
class SimulatedTable:
    """Simulated counterpart of Table I.

    Attributes
    ----------
    stats : dict shape -> ShapeStats, in the order run
    noise : ExecutionNoise
    plan_theta_rad, true_theta_rad : float, rad
    n_wires : int
    entropy : int, seed entropy of the run (reproduces it)
    measurement_sigma_mm : float, mm, camera noise (0 unless a diagnostic asks)
    label : str, what the run is, for tables and JSON
    """

    stats: dict[str, ShapeStats]
    noise: ExecutionNoise
    plan_theta_rad: float
    true_theta_rad: float
    n_wires: int
    entropy: int
    measurement_sigma_mm: float = 0.0
    label: str = field(default="simulation", compare=False)

    @property
    def shapes(self) -> tuple[str, ...]:
        return tuple(self.stats)

    def expected_table(self) -> ErrorTable:
        """Expectations over wires of the per-wire min, max, mean, as an ErrorTable."""
        rows = {s: (st.expected("min"), st.expected("max"), st.expected("mean"))
                for s, st in self.stats.items()}
        return ErrorTable(rows, float(np.mean([r[2] for r in rows.values()])),
                          f"{self.label}: mean over {self.n_wires} simulated wires per shape")

    def vector(self, shapes: Sequence[str] | None = None) -> np.ndarray:
        """(3 * shapes,) float, mm: expected min, max, mean per shape."""
        return self.expected_table().vector(None if shapes is None else tuple(shapes))

    def expected_rms(self) -> dict[str, float]:
        return {s: st.expected("rms") for s, st in self.stats.items()}

    def percentiles_of(self, target: ErrorTable) -> dict[str, float]:
        """Share of simulated wires at or below each of the target's numbers.

        Near 0 or 1 means the target's single wire would be an unusual draw of this
        model; keys are ``"<shape>.<stat>"``.
        """
        out = {}
        for shape, row in target.rows.items():
            if shape in self.stats:
                for stat, value in zip(("min", "max", "mean"), row, strict=True):
                    out[f"{shape}.{stat}"] = self.stats[shape].fraction_at_most(stat, value)
        return out

    def ordering(self) -> dict[str, Any]:
        """Does the table show the paper's ordering (C lowest mean and max, S highest max)?

        Returns the checks on the expected table and, pairing wire i of every shape into
        one simulated four-wire experiment, the share of experiments that show each.
        """
        names = self.shapes
        if not {"C", "S"} <= set(names) or len(names) < 3:
            return {"available": False, "reason": "needs C, S and at least one more shape"}
        mean = {s: self.stats[s].per_wire("mean") for s in names}
        mx = {s: self.stats[s].per_wire("max") for s in names}
        others = [s for s in names if s != "C"]
        not_s = [s for s in names if s != "S"]
        c_low_mean = np.all([mean["C"] < mean[s] for s in others], axis=0)
        c_low_max = np.all([mx["C"] < mx[s] for s in others], axis=0)
        s_high_max = np.all([mx["S"] > mx[s] for s in not_s], axis=0)
        exp = self.expected_table().rows
        return {
            "available": True,
            "expected": {
                "C_lowest_mean": bool(all(exp["C"][2] < exp[s][2] for s in others)),
                "C_lowest_max": bool(all(exp["C"][1] < exp[s][1] for s in others)),
                "S_highest_max": bool(all(exp["S"][1] > exp[s][1] for s in not_s)),
                "lowest_mean_shape": min(names, key=lambda s: exp[s][2]),
                "highest_max_shape": max(names, key=lambda s: exp[s][1]),
            },
            "probability_one_wire_per_shape": {
                "C_lowest_mean": float(c_low_mean.mean()),
                "C_lowest_max": float(c_low_max.mean()),
                "S_highest_max": float(s_high_max.mean()),
                "all_three": float((c_low_mean & c_low_max & s_high_max).mean()),
            },
        }

    def to_dict(self, *, per_joint: bool = True) -> dict[str, Any]:
        return {
            "label": self.label,
            "noise": self.noise.to_dict(),
            "noise_deg": {k: math.degrees(v) for k, v in self.noise.to_dict().items()
                          if k.endswith("_rad")},
            "measurement_sigma_mm": self.measurement_sigma_mm,
            "plan_theta_deg": math.degrees(self.plan_theta_rad),
            "true_theta_deg": math.degrees(self.true_theta_rad),
            "n_wires": self.n_wires,
            "entropy": self.entropy,
            "table": self.expected_table().to_dict(),
            "expected_rms_mm": self.expected_rms(),
            "shapes": {s: st.to_dict(per_joint=per_joint) for s, st in self.stats.items()},
            "ordering": self.ordering(),
        }


def _check_shapes(shapes: Sequence[str]) -> tuple[str, ...]:
    if isinstance(shapes, str):
        shapes = (shapes,)
    names = []
    for s in shapes:
        paper_shape(s)  # raises a clear error for unknown names
        canonical = next((t for t in TABLE_SHAPES if t.lower() == str(s).lower()), str(s))
        names.append(canonical)
    if not names:
        raise InvalidValueError("shapes: give at least one shape")
    if len(set(n.lower() for n in names)) != len(names):
        raise InvalidValueError(f"shapes: each shape at most once, got {list(shapes)}")
    return tuple(names)


def make_tasks(noise: ExecutionNoise, *, shapes: Sequence[str], plan_theta_rad: float,
               true_theta_rad: float, n_wires: int, entropy: int, n: int = PAPER_N_SEGMENTS,
               segment_length_mm: float = PAPER_SEGMENT_LENGTH_MM, pinches: int = PAPER_PINCHES,
               n_examples: int = 5, measurement_sigma_mm: float = 0.0) -> list[ShapeTask]:
    """Validated per-shape tasks of one run."""
    plan = check_finite_scalar("plan_theta_rad", plan_theta_rad, low=0, high=math.pi,
                               low_open=True)
    true = check_finite_scalar("true_theta_rad", true_theta_rad, low=0, high=math.pi,
                               low_open=True)
    wires = check_int("n_wires", n_wires, low=1)
    examples = check_int("n_examples", n_examples, low=0)
    meas = check_finite_scalar("measurement_sigma_mm", measurement_sigma_mm, low=0)
    return [ShapeTask(s, noise, plan, true, wires, int(entropy), n, segment_length_mm, pinches,
                      min(examples, wires), meas) for s in _check_shapes(shapes)]


def collect(tasks: list[ShapeTask], *, progress: ProgressFn | None = None,
            map_fn: MapFn | None = None, label: str = "simulation") -> SimulatedTable:
    """Run tasks (through ``map_fn``, default the builtin map) into a SimulatedTable."""
    mapper = map if map_fn is None else map_fn
    stats: dict[str, ShapeStats] = {}
    for result in mapper(run_shape_task, tasks):
        stats[result.shape] = result
        if progress is not None:
            progress(1)
    first = tasks[0]
    return SimulatedTable(stats, first.noise, first.plan_theta_rad, first.true_theta_rad,
                          first.n_wires, first.entropy, first.measurement_sigma_mm, label)


def simulate_table(
    noise: ExecutionNoise,
    *,
    rng: np.random.Generator,
    plan_theta_rad: float = PAPER_THETA_RAD,
    true_theta_rad: float | None = None,
    n_wires: int = 2000,
    shapes: Sequence[str] = TABLE_SHAPES,
    n: int = PAPER_N_SEGMENTS,
    segment_length_mm: float = PAPER_SEGMENT_LENGTH_MM,
    pinches: int = PAPER_PINCHES,
    n_examples: int = 5,
    measurement_sigma_mm: float = 0.0,
    progress: ProgressFn | None = None,
    map_fn: MapFn | None = None,
    label: str = "simulation",
) -> SimulatedTable:
    """Monte Carlo Table I: predict at ``plan_theta_rad``, execute on noisy wires.

    Parameters
    ----------
    noise : ExecutionNoise, sigmas (rad, mm)
    rng : numpy Generator; one integer is drawn from it as the run's entropy
    plan_theta_rad : float, rad, bend per pinch of the prediction (paper: 6.89 deg)
    true_theta_rad : float, rad, mean bend per pinch of the wires (default: the chord
        root 7.263 deg)
    n_wires : int, simulated wires per shape
    shapes : names (default C, S, Angled, Hook)
    n, segment_length_mm, pinches : shape size (paper: 10, 2.0 mm, 1)
    n_examples : realised wires kept per shape for plots
    measurement_sigma_mm : float, mm, camera noise per joint and axis (default 0: the
        paper-noise model has none)
    progress : called with 1 after each shape (e.g. ``tqdm.update``)
    map_fn : ``map``-like callable used to run the per-shape tasks (e.g. a process
        pool's ``map``); default the builtin map
    label : str, names the run in tables and JSON

    Returns
    -------
    SimulatedTable
    """
    if not isinstance(rng, np.random.Generator):
        raise InvalidValueError("rng: expected a numpy.random.Generator, e.g. "
                                "numpy.random.default_rng(seed)")
    entropy = int(rng.integers(0, 2**63 - 1))
    true = chord_root_theta_rad() if true_theta_rad is None else true_theta_rad
    tasks = make_tasks(noise, shapes=shapes, plan_theta_rad=plan_theta_rad,
                       true_theta_rad=true, n_wires=n_wires, entropy=entropy, n=n,
                       segment_length_mm=segment_length_mm, pinches=pinches,
                       n_examples=n_examples, measurement_sigma_mm=measurement_sigma_mm)
    return collect(tasks, progress=progress, map_fn=map_fn, label=label)


def bias_only_table(*, plan_theta_rad: float = PAPER_THETA_RAD,
                    true_theta_rad: float | None = None,
                    shapes: Sequence[str] = TABLE_SHAPES, n: int = PAPER_N_SEGMENTS,
                    segment_length_mm: float = PAPER_SEGMENT_LENGTH_MM,
                    pinches: int = PAPER_PINCHES) -> SimulatedTable:
    """The deterministic error table of the calibration bias alone (no noise).

    Prediction at ``plan_theta_rad`` (the paper's 6.89 deg) against the wire that bends
    ``true_theta_rad`` (default the chord root, 7.263 deg) exactly.
    """
    true = chord_root_theta_rad() if true_theta_rad is None else true_theta_rad
    tasks = make_tasks(ExecutionNoise(), shapes=shapes, plan_theta_rad=plan_theta_rad,
                       true_theta_rad=true, n_wires=1, entropy=0, n=n,
                       segment_length_mm=segment_length_mm, pinches=pinches, n_examples=1)
    return collect(tasks, label="bias only (no noise)")

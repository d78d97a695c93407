"""Fit at most two execution-noise sigmas to Table I by least squares over Monte Carlo runs.

Objective: the 3 x S numbers of the table (min, max, mean per shape, mm) against the
expectation over N simulated wires of the same per-wire statistics, unweighted, in mm.
The standard-normal draws are made once per shape (common random numbers), so the
objective is a deterministic, continuous function of the sigmas; a coarse grid over the
bounds finds the basin (the camera-plane errors of planar shapes depend on the roll
scatter only at second order, so the gradient in it vanishes at 0 and a local method
started there would never move), then ``scipy.optimize.least_squares`` (trust-region
reflective, bounds, 3-point differences) refines it. The wire-to-wire sigma is held at
its chord-implied value and the feed sigma at the stage's spec.

Besides the execution sigmas, ``measurement_sigma_mm`` (camera noise per joint and axis,
not part of the execution model) can be fitted, for the diagnostic "is Table I's floor a
measurement floor?"; still at most two parameters per fit. Fitted values are searched in
display units (deg for ``*_rad`` fields, mm for ``*_mm``) so that both are O(1).

Approximate standard errors come from the Jacobian at the optimum, treating the table's
numbers as independent with one common variance estimated from the residuals
(``s^2 = RSS / (m - p)``): a rough indication, given that the numbers are order
statistics of one wire per shape.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from .._errors import InvalidValueError, check_finite_scalar, check_int
from ..execution import ExecutionNoise
from ._reference import FEED_SIGMA_MM, PAPER_THETA_RAD, ErrorTable, paper_table_i
from ._simulate import (
    ProgressFn,
    SimulatedTable,
    chord_root_theta_rad,
    collect,
    make_tasks,
    nominal_points,
    shape_errors_batch,
)
from ._wire_sigma import WireSigma, chord_implied_wire_sigma

FIT_PARAMETERS: tuple[str, ...] = ("pinch_theta_sigma_rad", "roll_sigma_rad")
MEASUREMENT = "measurement_sigma_mm"
_FITTABLE = ("wire_theta_sigma_rad", "pinch_theta_sigma_rad", "roll_sigma_rad", MEASUREMENT)
#: default search box in display units (deg for *_rad, mm for *_mm)
DEFAULT_BOUNDS: dict[str, tuple[float, float]] = {
    "wire_theta_sigma_rad": (0.0, 3.0),
    "pinch_theta_sigma_rad": (0.0, 3.0),
    "roll_sigma_rad": (0.0, 45.0),
    MEASUREMENT: (0.0, 1.0),
}


def _to_display(name: str, value: float) -> float:
    return math.degrees(value) if name.endswith("_rad") else float(value)


def _from_display(name: str, value: float) -> float:
    return math.radians(value) if name.endswith("_rad") else float(value)


@dataclass(frozen=True)
class NoiseFit:
    """Result of :func:`fit_execution_noise`.

    Attributes
    ----------
    noise : ExecutionNoise, the fitted sigmas with the fixed ones (rad, mm)
    measurement_sigma_mm : float, mm, camera noise (fitted or 0)
    parameters : tuple of str, the fitted names
    values : (p,) float, fitted values in ``parameters`` order (rad or mm by name)
    std_errors : (p,) float, rough Jacobian standard errors, same units (nan if singular)
    at_bound : tuple of bool, a value sits on its bound
    bounds : ((lo, hi), ...) in the parameters' units (rad or mm)
    wire_sigma : WireSigma or None, the chord-implied wire spread used (None if given)
    target : ErrorTable fitted to
    table : SimulatedTable at the fitted sigmas, same draws
    residuals_mm : (m,) float, mm, simulated minus target, target's order
    residual_rms_mm : float, mm, RMS of ``residuals_mm``
    grid : dict, the coarse grid's axes (display units) and RMS values (mm)
    jacobian_cosine : float or None, cosine between the two parameters' Jacobian
        columns at the optimum (near +/-1: the table cannot tell them apart)
    n_evaluations : int, Monte Carlo objective evaluations
    success : bool, message : str, from least_squares
    """

    noise: ExecutionNoise
    measurement_sigma_mm: float
    parameters: tuple[str, ...]
    values: np.ndarray
    std_errors: np.ndarray
    at_bound: tuple[bool, ...]
    bounds: tuple[tuple[float, float], ...]
    wire_sigma: WireSigma | None
    target: ErrorTable
    table: SimulatedTable
    residuals_mm: np.ndarray
    residual_rms_mm: float
    grid: dict[str, Any]
    jacobian_cosine: float | None
    n_evaluations: int
    success: bool
    message: str

    def value(self, name: str) -> float:
        """A fitted or fixed sigma by field name (rad or mm)."""
        if name == MEASUREMENT:
            return self.measurement_sigma_mm
        return float(getattr(self.noise, name))

    def to_dict(self, *, per_joint: bool = False) -> dict[str, Any]:
        fitted = {}
        for p, v, se, b, bd in zip(self.parameters, self.values, self.std_errors,
                                   self.at_bound, self.bounds, strict=True):
            unit = "deg" if p.endswith("_rad") else "mm"
            fitted[p] = {"value": float(v), f"value_{unit}": _to_display(p, v),
                         f"std_error_{unit}": _to_display(p, se) if np.isfinite(se) else None,
                         "at_bound": b, f"bounds_{unit}": [_to_display(p, x) for x in bd]}
        return {
            "fitted": fitted,
            "noise": self.noise.to_dict(),
            "noise_deg": {k: math.degrees(v) for k, v in self.noise.to_dict().items()
                          if k.endswith("_rad")},
            "measurement_sigma_mm": self.measurement_sigma_mm,
            "wire_sigma": None if self.wire_sigma is None else self.wire_sigma.to_dict(),
            "target": self.target.to_dict(),
            "simulated": self.table.to_dict(per_joint=per_joint),
            "residuals_mm": dict(zip(self.target.labels(), self.residuals_mm.tolist(),
                                     strict=True)),
            "residual_rms_mm": self.residual_rms_mm,
            "objective": "unweighted least squares, mm, of the expected per-wire min/max/mean "
                         "over common-random-number Monte Carlo wires to the target's numbers",
            "grid": self.grid,
            "jacobian_cosine": self.jacobian_cosine,
            "std_error_note": "from the Jacobian with s^2 = RSS/(m-p): rough; large values "
                              "mean the table does not identify the parameter",
            "n_evaluations": self.n_evaluations,
            "success": self.success,
            "message": self.message,
        }


class _Objective:
    """Simulated table vector as a function of the fitted values (display units)."""

    def __init__(self, tasks: list, base: ExecutionNoise, parameters: tuple[str, ...],
                 progress: ProgressFn | None) -> None:
        self.base, self.parameters, self.progress = base, parameters, progress
        self.cases = []
        for task in tasks:
            commands = task.commands()
            self.cases.append((commands, task.draws(),
                               nominal_points(commands, task.plan_theta_rad),
                               task.true_theta_rad))
        self.evaluations = 0

    def unpack(self, u: np.ndarray) -> tuple[ExecutionNoise, float]:
        values = {p: _from_display(p, max(float(x), 0.0))
                  for p, x in zip(self.parameters, u, strict=True)}
        measurement = values.pop(MEASUREMENT, 0.0)
        return replace(self.base, **values), measurement

    def vector(self, u: np.ndarray) -> np.ndarray:
        noise, measurement = self.unpack(u)
        out = []
        for commands, draws, predicted, true in self.cases:
            _, e = shape_errors_batch(commands, draws, noise, predicted, true, measurement)
            out.extend([e.min(axis=1).mean(), e.max(axis=1).mean(), e.mean(axis=1).mean()])
        self.evaluations += 1
        if self.progress is not None:
            self.progress(1)
        return np.array(out)


def _check_parameters(parameters: Sequence[str]) -> tuple[str, ...]:
    params = (parameters,) if isinstance(parameters, str) else tuple(parameters)
    if not 1 <= len(params) <= 2:
        raise InvalidValueError(f"parameters: fit one or two sigmas (the paper's table "
                                f"cannot support more), got {list(params)}")
    bad = [p for p in params if p not in _FITTABLE]
    if bad or len(set(params)) != len(params):
        raise InvalidValueError(f"parameters: {list(params)} is invalid; allowed: distinct "
                                f"names from {_FITTABLE}")
    return params


def _check_bounds(params: tuple[str, ...],
                  bounds: dict[str, tuple[float, float]] | None) -> list[tuple[float, float]]:
    merged = dict(DEFAULT_BOUNDS, **(bounds or {}))
    out = []
    for p in params:
        try:
            lo, hi = merged[p]
        except (TypeError, ValueError):
            raise InvalidValueError(f"bounds[{p}]: expected (low, high), got "
                                    f"{merged[p]!r}") from None
        lo = check_finite_scalar(f"bounds[{p}] low", lo, low=0)
        hi = check_finite_scalar(f"bounds[{p}] high", hi, low=0)
        if not lo < hi:
            raise InvalidValueError(f"bounds[{p}] = {merged[p]!r}: need low < high")
        out.append((lo, hi))
    return out


def fit_execution_noise(
    target: ErrorTable | None = None,
    *,
    rng: np.random.Generator,
    parameters: Sequence[str] = FIT_PARAMETERS,
    plan_theta_rad: float = PAPER_THETA_RAD,
    true_theta_rad: float | None = None,
    wire_theta_sigma_rad: float | None = None,
    feed_sigma_mm: float = FEED_SIGMA_MM,
    n_wires: int = 1000,
    shapes: Sequence[str] | None = None,
    bounds: dict[str, tuple[float, float]] | None = None,
    grid_points: int = 7,
    progress: ProgressFn | None = None,
    label: str = "fitted simulation",
) -> NoiseFit:
    """Least-squares fit of one or two noise sigmas to an error table.

    Parameters
    ----------
    target : ErrorTable, default the paper's Table I
    rng : numpy Generator; one integer drawn from it seeds every shape's draws
    parameters : names to fit (default pinch and roll sigma): ExecutionNoise fields
        ``wire_theta_sigma_rad``, ``pinch_theta_sigma_rad``, ``roll_sigma_rad``, or the
        camera's ``measurement_sigma_mm``
    plan_theta_rad : float, rad, the prediction's bend per pinch (paper: 6.89 deg)
    true_theta_rad : float, rad, the wires' mean bend per pinch (default chord root)
    wire_theta_sigma_rad : float, rad, held fixed unless fitted (default chord-implied)
    feed_sigma_mm : float, mm, held fixed (default the stage's 0.003 mm)
    n_wires : int, Monte Carlo wires per shape
    shapes : rows of ``target`` to fit (default all its rows)
    bounds : per-parameter (low, high) in display units, deg for ``*_rad`` and mm for
        ``*_mm`` (default :data:`DEFAULT_BOUNDS`)
    grid_points : int, coarse grid points per parameter before the local refinement
    progress : called with 1 after every Monte Carlo evaluation (e.g. ``tqdm.update``);
        a fit makes ``grid_points ** p`` grid evaluations plus the refinement's
    label : str, names the fitted table

    Returns
    -------
    NoiseFit
    """
    if not isinstance(rng, np.random.Generator):
        raise InvalidValueError("rng: expected a numpy.random.Generator, e.g. "
                                "numpy.random.default_rng(seed)")
    params = _check_parameters(parameters)
    target = paper_table_i() if target is None else target
    names = target.shapes if shapes is None else tuple(shapes)
    target = target.subset(names)
    points = check_int("grid_points", grid_points, low=2, high=50)
    box = _check_bounds(params, bounds)
    sigma_info = None
    if wire_theta_sigma_rad is None:
        sigma_info = chord_implied_wire_sigma()
        wire_theta_sigma_rad = sigma_info.sigma_rad
    base = ExecutionNoise(wire_theta_sigma_rad=wire_theta_sigma_rad, feed_sigma_mm=feed_sigma_mm)
    entropy = int(rng.integers(0, 2**63 - 1))
    true = chord_root_theta_rad() if true_theta_rad is None else true_theta_rad
    tasks = make_tasks(base, shapes=names, plan_theta_rad=plan_theta_rad, true_theta_rad=true,
                       n_wires=n_wires, entropy=entropy)
    objective = _Objective(tasks, base, params, progress)
    goal = target.vector()

    def residual(u: np.ndarray) -> np.ndarray:
        return objective.vector(u) - goal

    axes = [np.linspace(lo, hi, points) for lo, hi in box]
    grid_rms = np.empty([points] * len(params))
    for idx in itertools.product(range(points), repeat=len(params)):
        u = np.array([axes[i][j] for i, j in enumerate(idx)])
        grid_rms[idx] = math.sqrt(np.mean(residual(u) ** 2))
    best = np.unravel_index(int(np.argmin(grid_rms)), grid_rms.shape)
    lo = np.array([b[0] for b in box])
    hi = np.array([b[1] for b in box])
    u0 = np.array([axes[i][j] for i, j in enumerate(best)])
    # least_squares needs a strictly feasible start
    u0 = np.clip(u0, lo + 1e-6 * (hi - lo), hi - 1e-6 * (hi - lo))
    from scipy import optimize  # noqa: PLC0415 - scipy on first use, not at import

    result = optimize.least_squares(residual, u0, bounds=(lo, hi), method="trf",
                                    jac="3-point", diff_step=1e-2, x_scale=hi - lo,
                                    xtol=1e-8, ftol=1e-10, gtol=1e-10, max_nfev=200)
    u_opt = result.x
    m, p = goal.size, len(params)
    jac = np.asarray(result.jac)
    s2 = float(2 * result.cost / max(m - p, 1))
    jtj = jac.T @ jac
    if np.linalg.matrix_rank(jtj) == p:
        se = np.sqrt(np.clip(np.diag(np.linalg.inv(jtj)) * s2, 0, None))
    else:
        se = np.full(p, np.nan)
    cosine = None
    if p == 2:
        norms = np.linalg.norm(jac, axis=0)
        if np.all(norms > 0):
            cosine = float(jac[:, 0] @ jac[:, 1] / (norms[0] * norms[1]))
    span = hi - lo
    at_bound = tuple(bool(v <= a + 1e-3 * s or v >= b - 1e-3 * s)
                     for v, a, b, s in zip(u_opt, lo, hi, span, strict=True))
    noise, measurement = objective.unpack(u_opt)
    table = collect(make_tasks(noise, shapes=names, plan_theta_rad=plan_theta_rad,
                               true_theta_rad=true, n_wires=n_wires, entropy=entropy,
                               measurement_sigma_mm=measurement), label=label)
    resid = table.vector(names) - goal
    return NoiseFit(
        noise=noise, measurement_sigma_mm=measurement, parameters=params,
        values=np.array([_from_display(q, x) for q, x in zip(params, u_opt, strict=True)]),
        std_errors=np.array([_from_display(q, x) for q, x in zip(params, se, strict=True)]),
        at_bound=at_bound,
        bounds=tuple((_from_display(q, a), _from_display(q, b))
                     for q, (a, b) in zip(params, box, strict=True)),
        wire_sigma=sigma_info, target=target, table=table, residuals_mm=resid,
        residual_rms_mm=float(math.sqrt(np.mean(resid**2))),
        grid={"parameters": list(params), "units": ["deg" if q.endswith("_rad") else "mm"
                                                    for q in params],
              "axes": [a.tolist() for a in axes], "rms_mm": grid_rms.tolist()},
        jacobian_cosine=cosine, n_evaluations=objective.evaluations, success=bool(result.success),
        message=str(result.message),
    )


def table_rms(simulated: ErrorTable | SimulatedTable, target: ErrorTable) -> float:
    """RMS, mm, over the target's 3 x S numbers of simulated minus target."""
    sim = simulated.expected_table() if isinstance(simulated, SimulatedTable) else simulated
    diff = sim.vector(target.shapes) - target.vector()
    return float(math.sqrt(np.mean(diff**2)))

"""Reproduce the seed paper's Table I by simulating open-loop execution.

The paper planned its four planar shapes (C, S, Angled, Hook) with theta = 6.89 deg per
pinch, shaped them on real wire and measured planar joint errors in photographs. Here
the same command sequences are predicted at the planning theta and executed on simulated
wires whose mean bend per pinch is the chord root (7.263 deg), with the execution-noise
model of :mod:`plancore.execution`: the wire-to-wire spread fixed by the calibration
chord's 0.21 mm, and the per-pinch and roll scatter fitted to Table I.

Pure numpy/scipy; figures are in :mod:`plancore.plots`.
"""

from ._batch import StandardDraws, chain_points_batch, execute_batch, realise
from ._camera import CAMERA_NORMAL, camera_plane_errors, joint_errors
from ._fit import (
    DEFAULT_BOUNDS,
    FIT_PARAMETERS,
    MEASUREMENT,
    NoiseFit,
    fit_execution_noise,
    table_rms,
)
from ._reference import (
    FEED_SIGMA_MM,
    PAPER_CHORD_MM,
    PAPER_CHORD_SD_MM,
    PAPER_CHORD_TRIALS,
    PAPER_SOURCE,
    PAPER_THETA_DEG,
    PAPER_THETA_RAD,
    TABLE_SHAPES,
    ErrorTable,
    paper_table_i,
)
from ._report import format_fit, format_table_i
from ._simulate import (
    ShapeStats,
    ShapeTask,
    SimulatedTable,
    bias_only_table,
    chord_root_theta_rad,
    collect,
    make_tasks,
    run_shape_task,
    shape_seed,
    simulate_table,
)
from ._wire_sigma import WireSigma, chord_derivative, chord_implied_wire_sigma

__all__ = [
    "CAMERA_NORMAL",
    "DEFAULT_BOUNDS",
    "FEED_SIGMA_MM",
    "FIT_PARAMETERS",
    "MEASUREMENT",
    "PAPER_CHORD_MM",
    "PAPER_CHORD_SD_MM",
    "PAPER_CHORD_TRIALS",
    "PAPER_SOURCE",
    "PAPER_THETA_DEG",
    "PAPER_THETA_RAD",
    "TABLE_SHAPES",
    "ErrorTable",
    "NoiseFit",
    "ShapeStats",
    "ShapeTask",
    "SimulatedTable",
    "StandardDraws",
    "WireSigma",
    "bias_only_table",
    "camera_plane_errors",
    "chain_points_batch",
    "chord_derivative",
    "chord_implied_wire_sigma",
    "chord_root_theta_rad",
    "collect",
    "execute_batch",
    "fit_execution_noise",
    "format_fit",
    "format_table_i",
    "joint_errors",
    "make_tasks",
    "paper_table_i",
    "realise",
    "run_shape_task",
    "shape_seed",
    "simulate_table",
    "table_rms",
]

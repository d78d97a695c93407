"""Closed-loop shaping: measure the bent part, learn this wire, re-plan what is left.

The paper's conclusion proposes it: open-loop shaping leaves 0.3-0.7 mm per joint, so
measure the tip as it is bent, calibrate the wire online and correct the remaining
segments. Pure math (numpy); the camera and robot sides live in ``robot``.

- :mod:`._measurement`: a camera frame of the bent part (3D or camera plane, noise);
- :mod:`._shapefit`: the bent part's actual bends and rolls fitted to the frames;
- :mod:`._posterior`: Bayesian bend per pinch and spread of this wire;
- :mod:`._replan`: warm-started re-plan of the segments not yet bent;
- :mod:`._trim`: the next trim (a light pinch at its own roll), by look-ahead;
- :mod:`._controller`: the loop, segment by segment, with corrective pinches and trims;
- :mod:`._wiresim`, :mod:`._simulate`: simulated wires and the paired benchmark.
"""

from ._chain import chain_with_orientation, compose
from ._controller import (
    ClosedLoopController,
    ClosedLoopOptions,
    CycleReport,
    ImplausibleMeasurementError,
    SegmentCommand,
)
from ._measurement import MODES, Measurement, project, simulate_measurement
from ._posterior import SpreadPrior, WirePosterior, theta_posterior
from ._replan import ReplanResult, pinch_batch, pinch_once, replan_remaining
from ._shapefit import FitResult, fit_bent_part
from ._simulate import (
    PairResult,
    PairTask,
    bias_backlash_model,
    fitted_model,
    run_closed_loop,
    run_pair_task,
)
from ._trim import best_trim, trim_rolls
from ._wiresim import ExecutionModel, SimWire, WireDraws, execute_open_loop

__all__ = [
    "MODES",
    "ClosedLoopController",
    "ClosedLoopOptions",
    "CycleReport",
    "ExecutionModel",
    "FitResult",
    "ImplausibleMeasurementError",
    "Measurement",
    "PairResult",
    "PairTask",
    "ReplanResult",
    "SegmentCommand",
    "SimWire",
    "SpreadPrior",
    "WireDraws",
    "WirePosterior",
    "best_trim",
    "bias_backlash_model",
    "chain_with_orientation",
    "compose",
    "execute_open_loop",
    "fit_bent_part",
    "fitted_model",
    "pinch_batch",
    "pinch_once",
    "project",
    "replan_remaining",
    "run_closed_loop",
    "run_pair_task",
    "simulate_measurement",
    "theta_posterior",
    "trim_rolls",
]

"""The runners-up of a planning run, on the hardware grid, for a choice by another criterion.

The count search ends with several count vectors, each with polished rolls (with a
lumen: the best few kept inside by the penalised polish); the planner keeps the best by
the fit. :func:`runners_up` puts the others on the hardware grid as the winner is (rolls
on the roll grid, the global roll about the shaft continuous), so that
:mod:`plancore.robust` can rank them by what the executed wire does. Units mm and rad.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._errors import TipplanError
from ..kinematics import forward_points
from ..types import CommandSequence
from ._align import rz
from ._rounding import Candidate, Problem, snap_to_grid

# runners-up kept per run (the winner not counted)
MAX_RUNNERS_UP = 6
# coordinate-descent passes of their rolls on the grid (the winner gets up to 50; a pass
# gains at most a grid step, 0.04 deg on the shipped profile)
_SNAP_PASSES = 3


@dataclass(frozen=True)
class Alternative:
    """One runner-up plan of a run, in its own plan frame.

    Attributes
    ----------
    commands : CommandSequence
        Counts, rolls on the hardware grid (rad, plan frame), feeds (mm), segment 1 first.
    global_roll_rad : float, rad
        Its roll gamma about the shaft (plan frame = working frame turned by -gamma).
    target_working_mm : (n+1, 3) float, mm
        The resampled target it was planned against, in the run's working frame.
    fit_rms_mm : float, mm
        RMS of the model's joints against that target (base left out).
    """

    commands: CommandSequence
    global_roll_rad: float
    target_working_mm: np.ndarray
    fit_rms_mm: float

    @property
    def target_plan_mm(self) -> np.ndarray:
        """The target in this plan's frame, (n+1, 3) mm."""
        return self.target_working_mm @ rz(-self.global_roll_rad).T


def runners_up(run: Any, candidates: Iterable[Candidate], feeds: np.ndarray,
               target: np.ndarray, winner_counts: Iterable[int], *,
               limit: int = MAX_RUNNERS_UP) -> tuple[Alternative, ...]:
    """Up to ``limit`` distinct count vectors other than the winner's, on the grid.

    Parameters
    ----------
    run : the planner's ``_Run`` (kernels, theta, M, limits, options)
    candidates : polished candidates, best first (working frame, on ``feeds``)
    feeds : (n,) float, mm, the feeds they were polished on
    target : (n+1, 3) float, mm, working frame, the target they were polished against
    winner_counts : (n,) int, the plan the run returns (left out)
    limit : int

    Returns
    -------
    tuple of Alternative, in the order given
    """
    feeds = np.asarray(feeds, dtype=float)
    problem = Problem(run.kernels, target, feeds, run.theta, run.m)  # the fit alone
    seen = {np.asarray(list(winner_counts), dtype=int).tobytes()}
    out: list[Alternative] = []
    for cand in candidates:
        counts = np.asarray(cand.counts, dtype=int)
        if len(out) >= limit or counts.tobytes() in seen:
            continue
        seen.add(counts.tobytes())
        snapped = snap_to_grid(problem, counts, cand.rolls, run.limits.roll_step_rad,
                               free_gauge=run.opt.free_gauge, max_passes=_SNAP_PASSES)
        commands = CommandSequence(tuple(float(r) for r in snapped.rolls),
                                   tuple(int(c) for c in counts),
                                   tuple(float(f) for f in feeds))
        try:
            commands.check_limits(run.limits)
        except TipplanError:
            continue
        pts = forward_points(snapped.rolls + snapped.gamma, counts * run.theta, feeds)
        rms = float(np.sqrt(np.mean(np.sum((pts[1:] - target[1:]) ** 2, axis=1))))
        out.append(Alternative(commands, float(snapped.gamma), np.array(target, dtype=float),
                               rms))
    return tuple(out)

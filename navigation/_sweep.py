"""Roll sweeps and torque windows: which proximal rolls take a tip to the target.

:func:`roll_sweep` pushes one tip at ``n_rolls`` evenly spaced proximal rolls (in parallel
processes when ``jobs`` > 1); :class:`TorqueWindow` summarises which succeed: the fraction,
and the arcs of consecutive successful rolls (each roll standing for +-half a step).
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from plancore.mechanics import WireMechanics

from ._insertion import SimSettings
from ._run import RunLimits, RunResult, Strategy, push_run, strategy_run
from ._scene import NavigationScene

DEFAULT_ROLLS = 12


@dataclass(frozen=True)
class TorqueWindow:
    """Which proximal rolls succeed.

    rolls_rad : (k,) the rolls tried; success : (k,) bool
    """

    rolls_rad: np.ndarray
    success: np.ndarray

    @property
    def fraction(self) -> float:
        return float(np.mean(self.success)) if len(self.success) else 0.0

    def arcs_deg(self) -> list[tuple[float, float]]:
        """Arcs (start, end) in degrees, clockwise from start to end (end < start when the
        arc passes 0), of consecutive successful rolls, each roll widened by half a step on
        either side; ``[(0, 360)]`` when every roll succeeds."""
        k = len(self.success)
        if k == 0 or not self.success.any():
            return []
        step = 360.0 / k
        deg = np.rad2deg(self.rolls_rad)
        if self.success.all():
            return [(0.0, 360.0)]
        first_fail = int(np.argmin(self.success))
        order = [(first_fail + i) % k for i in range(k)]
        arcs, run = [], []
        for i in order + [first_fail]:
            if self.success[i]:
                run.append(i)
            elif run:
                lo = (deg[run[0]] - step / 2) % 360.0
                arcs.append((round(float(lo), 2), round(float((lo + step * len(run)) % 360.0), 2)))
                run = []
        return arcs

    def best_roll_rad(self) -> float | None:
        """The middle of the widest arc (the roll to push at), or None."""
        arcs = self.arcs_deg()
        if not arcs:
            return None
        lo, hi = max(arcs, key=lambda a: (a[1] - a[0]) % 360.0 or 360.0)
        width = (hi - lo) % 360.0 or 360.0
        return float(np.deg2rad((lo + width / 2) % 360.0))

    def to_dict(self) -> dict:
        return {"fraction": round(self.fraction, 4), "arcs_deg": self.arcs_deg(),
                "rolls_deg": np.round(np.rad2deg(self.rolls_rad), 2).tolist(),
                "success": [bool(x) for x in self.success],
                "best_roll_deg": None if self.best_roll_rad() is None
                else round(float(np.rad2deg(self.best_roll_rad())), 2)}


@dataclass
class SweepResult:
    """A tip's runs at every roll, and its torque window."""

    name: str
    runs: list[RunResult]
    window: TorqueWindow
    meta: dict = field(default_factory=dict)

    @property
    def cpu_s(self) -> float:
        return float(sum(r.cpu_s for r in self.runs))

    def summary(self) -> dict:
        return {"name": self.name, "torque_window": self.window.to_dict(),
                "peak_contact_n": round(max(r.peak_contact_n for r in self.runs), 4),
                "peak_tip_n": round(max(r.peak_tip_n for r in self.runs), 4),
                "cpu_s": round(self.cpu_s, 3),
                "runs": [r.summary() for r in self.runs], **self.meta}


_WORKER_SCENE: list = []


def _init_worker(scene: NavigationScene) -> None:
    _WORKER_SCENE[:] = [scene]


def _one(args: tuple) -> RunResult:
    scene, tip, mech, roll, limits, settings, mode, strategy, pieces = args
    scene = scene if scene is not None else _WORKER_SCENE[0]
    if mode == "strategy":
        return strategy_run(scene, tip, mech, roll, strategy, limits, settings, **pieces)
    return push_run(scene, tip, mech, roll, limits, settings, **pieces)


def run_many(scene: NavigationScene | None, items: list[tuple], jobs: int,
             progress: Callable[[int], None] | None = None) -> list[RunResult]:
    """Runs of ``items`` = (scene or None, tip, mechanics, roll, limits, settings, mode,
    strategy, wire pieces) in order; ``None`` scenes use ``scene``, which worker processes
    receive once (the field is megabytes: it is not sent with every run)."""
    out: list[RunResult] = []
    if jobs <= 1 or len(items) <= 1:
        for it in items:
            out.append(_one((it[0] or scene, *it[1:])))
            if progress:
                progress(1)
        return out
    with ProcessPoolExecutor(max_workers=min(jobs, len(items)), initializer=_init_worker,
                             initargs=(scene,)) as pool:
        for r in pool.map(_one, items):
            out.append(r)
            if progress:
                progress(1)
    return out


def default_jobs() -> int:
    """Worker processes for sweeps: the CPUs this process may use."""
    try:
        return max(len(os.sched_getaffinity(0)), 1)
    except AttributeError:  # not on Linux
        return max(os.cpu_count() or 1, 1)


def roll_sweep(scene: NavigationScene, tip_points: np.ndarray, mechanics: WireMechanics,
               n_rolls: int = DEFAULT_ROLLS, name: str = "tip", jobs: int = 1,
               limits: RunLimits | None = None, settings: SimSettings | None = None,
               mode: str = "push", strategy: Strategy | None = None,
               progress: Callable[[int], None] | None = None,
               rolls_rad: np.ndarray | None = None) -> SweepResult:
    """Push ``tip_points`` (base frame, mm) at ``n_rolls`` proximal rolls.

    Parameters
    ----------
    mode : "push" (fixed roll, the torque window) or "strategy" (a clinician's recovery
        moves from each starting roll)
    jobs : worker processes (1: in this process)
    progress : called with 1 after each run
    rolls_rad : the rolls to try instead of ``n_rolls`` evenly spaced ones
    """
    rolls = (np.asarray(rolls_rad, float) if rolls_rad is not None
             else np.arange(n_rolls) * (2 * np.pi / n_rolls))
    work = [(None, np.asarray(tip_points, float), mechanics, float(r), limits, settings,
             mode, strategy, {}) for r in rolls]
    runs = run_many(scene, work, jobs, progress)
    win = TorqueWindow(rolls, np.array([r.success for r in runs], dtype=bool))
    return SweepResult(name, runs, win)


def progress_bar(total: int, desc: str):
    """A tqdm bar on stderr, shown only on a terminal."""
    from tqdm import tqdm  # noqa: PLC0415

    return tqdm(total=total, desc=desc, unit="run", file=sys.stderr, disable=None,
                leave=False)

"""A navigation study of one target: every candidate tip swept over the proximal rolls.

:func:`navigate_tips` is what ``plan-tip navigate`` and ``plan-tip --navigate`` call; a
Python user can call it with their own tips. The result carries every run (with the wire
at every saved step, for the 3D page) and :meth:`NavigationStudy.to_dict` every number.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from plancore.mechanics import WireMechanics

from ._insertion import SimSettings
from ._run import RunLimits
from ._scene import NavigationScene
from ._sweep import DEFAULT_ROLLS, SweepResult, progress_bar, roll_sweep
from ._tips import CandidateTip


@dataclass
class NavigationStudy:
    """The scene, the tips and their sweeps."""

    scene: NavigationScene
    mechanics: WireMechanics
    tips: list[CandidateTip]
    sweeps: list[SweepResult]
    cpu_s: float = 0.0
    wall_s: float = 0.0
    meta: dict = field(default_factory=dict)

    def table_rows(self) -> list[dict]:
        """One row per tip: window, success per roll, peak forces, run time."""
        rows = []
        for tip, sw in zip(self.tips, self.sweeps, strict=True):
            per_roll = "".join("+" if r.success else _mark(r.outcome) for r in sw.runs)
            rows.append({"tip": tip.name, "window_pct": round(100 * sw.window.fraction, 1),
                         "arcs_deg": sw.window.arcs_deg(), "per_roll": per_roll,
                         "peak_contact_n": max(r.peak_contact_n for r in sw.runs),
                         "peak_tip_n": max(r.peak_tip_n for r in sw.runs),
                         "cpu_s": sw.cpu_s,
                         "nominal_roll_deg": None if tip.nominal_roll_rad is None
                         else float(np.rad2deg(tip.nominal_roll_rad)) % 360.0})
        return rows

    def to_dict(self, frames: bool = True) -> dict:
        """Every number; with ``frames`` the wire (mm, 0.01 mm) at every saved step."""
        sc = self.scene
        return {"format": "tipplan.navigation", "version": 1, "scene": {
                    "name": sc.name, "insertion": sc.insertion,
                    "clamp_point_mm": np.round(sc.clamp_point, 4).tolist(),
                    "clamp_frame": np.round(sc.clamp_frame, 6).tolist(),
                    "target": sc.route.target_name,
                    "target_origin_mm": round(sc.route.origin_s, 3),
                    "success_depth_mm": sc.route.success_depth_mm,
                    "push_limit_mm": round(sc.push_limit_mm, 3),
                    "field": {"source": sc.field.source, **sc.field.stats}},
                "wire": self.mechanics.to_dict(),
                "roll_convention": "proximal roll 0 = the orientation the plan was made for "
                                   "(the target base frame's x carried back along the path "
                                   "to the insertion point); positive = clockwise seen "
                                   "from the proximal end looking along the wire",
                "tips": [{"name": t.name, "family": t.family,
                          "points_mm": np.round(t.points, 4).tolist(),
                          "nominal_roll_deg": None if t.nominal_roll_rad is None
                          else round(float(np.rad2deg(t.nominal_roll_rad)) % 360.0, 2),
                          **t.meta, **_with_frames(s.summary(), s, frames)}
                         for t, s in zip(self.tips, self.sweeps, strict=True)],
                "cpu_s": round(self.cpu_s, 3), "wall_s": round(self.wall_s, 3), **self.meta}


def _with_frames(summary: dict, sweep: SweepResult, frames: bool) -> dict:
    if frames:
        for row, run in zip(summary["runs"], sweep.runs, strict=True):
            row["frames"] = [{"s_mm": round(f.s, 2),
                              "roll_deg": round(float(np.rad2deg(f.roll_rad)), 2),
                              "wire_mm": np.round(f.wire, 2).tolist(),
                              "contact_points_mm": np.round(f.contact_points, 2).tolist(),
                              "contact_forces_n": np.round(f.contact_forces, 4).tolist()}
                             for f in run.frames]
    return summary


_MARKS = {"wrong_branch": "w", "stalled": "s", "buckled": "b", "force_limit": "f",
          "left_region": "l", "not_reached": "n", "timeout": "t"}


def _mark(outcome: str) -> str:
    return _MARKS.get(outcome, "?")


def navigate_tips(scene: NavigationScene, tips: list[CandidateTip], mechanics: WireMechanics,
                  n_rolls: int = DEFAULT_ROLLS, jobs: int = 1, mode: str = "push",
                  limits: RunLimits | None = None, settings: SimSettings | None = None,
                  progress: bool = True) -> NavigationStudy:
    """Sweep every tip over ``n_rolls`` proximal rolls in ``scene``."""
    t0 = (0.0, time.perf_counter())
    sweeps = []
    with progress_bar(len(tips) * n_rolls, "navigate") if progress else _Null() as bar:
        for tip in tips:
            sw = roll_sweep(scene, tip.points, mechanics, n_rolls, tip.name, jobs, limits,
                            settings, mode, progress=bar.update)
            sweeps.append(sw)
    # CPU of every run, wherever it ran (worker processes' time is not this process's)
    return NavigationStudy(scene, mechanics, tips, sweeps, sum(s.cpu_s for s in sweeps),
                           time.perf_counter() - t0[1])


class _Null:
    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        return None

    def update(self, n: int = 1) -> None:
        return None


TIP_CHOICES = ("planned", "helix", "straight", "C", "S", "Angled", "Hook", "J")


def comparison_tips(target_base: np.ndarray, wire, calibration, limits,
                    planned: CandidateTip | None, which: tuple[str, ...] = TIP_CHOICES
                    ) -> list[CandidateTip]:
    """The tips ``plan-tip navigate`` compares, in table order (see :mod:`._tips`)."""
    from ._tips import helix_tip, standard_tips, straight_tip  # noqa: PLC0415

    unknown = sorted(set(which) - set(TIP_CHOICES))
    if unknown:
        from ._errors import NavigationInputError  # noqa: PLC0415

        raise NavigationInputError(f"--tips: unknown tip(s) {', '.join(unknown)}; choose from "
                                   f"{', '.join(TIP_CHOICES)}")
    out: list[CandidateTip] = []
    if "planned" in which and planned is not None:
        out.append(planned)
    if "helix" in which:
        out.append(helix_tip(wire, calibration))
    if "straight" in which:
        out.append(straight_tip(wire.tip_length_mm))
    fams = tuple(f for f in ("C", "S", "Angled", "Hook", "J") if f in which)
    if fams:
        out += standard_tips(target_base, wire, calibration, limits, fams)
    return out


def study_for_target(target, planned: CandidateTip | None, *, wire, calibration, limits,
                     mechanics: WireMechanics, start: str | float | None = None,
                     n_rolls: int = DEFAULT_ROLLS, jobs: int = 1, mode: str = "push",
                     tips: tuple[str, ...] = TIP_CHOICES, field_source: str = "mesh",
                     progress: bool = True) -> NavigationStudy:
    """Navigate the planned tip and the comparison tips on an anatomy target.

    Parameters
    ----------
    target : anatomy.AnatomyTarget; planned : the planned tip (None: compare the others)
    wire, calibration, limits : plancore values the standard tips and the helix are made
        with; mechanics : the wire's stiffness, friction and force limit
    start : insertion point (:func:`navigation.scene_from_target`)
    n_rolls, jobs, mode : the sweep (``mode`` "push" or "strategy")
    tips : which of :data:`TIP_CHOICES`
    field_source : "mesh" or "centerlines"
    """
    from ._anatomy import scene_from_target  # noqa: PLC0415

    t0 = time.perf_counter()
    scene = scene_from_target(target, start=start, field_source=field_source)
    cands = comparison_tips(target.base_frame_points, wire, calibration, limits, planned,
                            tips)
    study = navigate_tips(scene, cands, mechanics, n_rolls, jobs, mode, progress=progress)
    study.meta["field_build"] = dict(scene.field.stats)
    study.meta["mode"] = mode
    study.cpu_s += float(scene.field.stats.get("cpu_s", 0.0))
    study.wall_s = time.perf_counter() - t0
    return study

"""Both engines on the same tube, wire and roll, to the same inserted length.

The production engine (:class:`navigation.WireInVessel`, the quasi-static rod) is driven the
way :func:`navigation.push_run` drives it (steps of ``SimSettings.step_mm``, the route's
status after every step) but not stopped at the outcome, so that both engines are compared
at the same inserted length: the first decisive status on the way (``success`` or
``wrong_branch`` and its branch: push_run's outcome) and the distal end at the end.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from plancore.kinematics import forward_points
from plancore.mechanics import WireMechanics

from .._insertion import SimSettings
from .._run import new_wire
from .._scene import NavigationScene
from ._walls import WallPieces
from .mujoco_flex import FlexRun, FlexSettings, mujoco_push_run

# the criteria of the issue: the same branch on at least 11 of 12 rolls, tip within 0.5 mm
TIP_TOLERANCE_MM = 0.5


def note_wire() -> tuple[np.ndarray, WireMechanics]:
    """The shared note's test wire: a 0.64 mm wire, shaft EI 47 and distal 20 mm EI 1
    N mm^2 (GJ = EI / 1.3), friction 0.05, with a J tip (the distal three of ten 2 mm
    segments bent by 14.5 deg each, towards -y at roll 0). Returns (tip points (11, 3)
    mm, mechanics)."""
    n = 10
    theta = np.zeros(n)
    theta[:3] = np.deg2rad(2 * 7.263)
    tip = np.asarray(forward_points(np.zeros(n), theta, np.full(n, 2.0)), dtype=float)
    mech = WireMechanics(diameter_mm=0.64, tip_length_mm=20.0, ei_shaft_n_mm2=47.0,
                         ei_tip_n_mm2=1.0, gj_shaft_n_mm2=47.0 / 1.3,
                         gj_tip_n_mm2=1.0 / 1.3, friction=0.05, tip_force_limit_n=5.0,
                         name="shared note test wire")
    return tip, mech


@dataclass
class ProductionPush:
    """The production engine pushed to an inserted length.

    tip : (3,) mm; wire : (k, 3) mm from the clamp to the distal end; inserted_mm
    status, branch : the route's status of the final distal end and its branch
    first_status : the first ``success`` / ``wrong_branch`` on the way (status, branch,
        inserted mm) -- push_run's outcome -- or None
    trajectory : (m, 4) [inserted mm, x, y, z] of the distal end after every step
    cpu_s, wall_s
    """

    tip: np.ndarray
    wire: np.ndarray
    inserted_mm: float
    status: str
    branch: str
    first_status: tuple[str, str, float] | None
    trajectory: np.ndarray
    cpu_s: float
    wall_s: float


def production_push(scene: NavigationScene, tip_points: np.ndarray, mechanics: WireMechanics,
                    roll_rad: float, insert_mm: float,
                    settings: SimSettings | None = None) -> ProductionPush:
    """Push the production engine's wire to ``insert_mm`` (mm) at roll ``roll_rad``."""
    from threadpoolctl import threadpool_limits  # noqa: PLC0415

    t_cpu, t_wall = time.process_time(), time.perf_counter()
    with threadpool_limits(1):
        wire = new_wire(scene, tip_points, mechanics, roll_rad, settings)
        traj, first = [], None
        while wire.s < insert_mm - 1e-9:
            wire.push(min(wire.settings.step_mm, insert_mm - wire.s))
            tip = wire.tip
            traj.append([wire.s, *tip])
            status, where = scene.route.status(tip)
            if first is None and status != "en_route":
                first = (status, where["branch_name"], float(wire.s))
        points = wire.wire_points()
    status, where = scene.route.status(points[-1])
    return ProductionPush(points[-1].copy(), points, float(wire.s), status,
                          where["branch_name"], first, np.asarray(traj),
                          time.process_time() - t_cpu, time.perf_counter() - t_wall)


def outcome_of(first: tuple[str, str, float] | None, status: str, branch: str) -> str:
    """``status:branch`` of a run: its first decisive status, else its final one."""
    if first is not None:
        return f"{first[0]}:{first[1]}"
    return f"{status}:{branch}"


def compare_roll(scene: NavigationScene, tip_points: np.ndarray, mechanics: WireMechanics,
                 roll_rad: float, insert_mm: float, flex: FlexSettings | None = None,
                 walls: WallPieces | None = None,
                 settings: SimSettings | None = None) -> tuple[dict, ProductionPush, FlexRun]:
    """Both engines at one roll; a row of numbers (JSON-ready) and both runs."""
    prod = production_push(scene, tip_points, mechanics, roll_rad, insert_mm, settings)
    mj = mujoco_push_run(scene, tip_points, mechanics, roll_rad, insert_mm, flex, walls)
    a = outcome_of(prod.first_status, prod.status, prod.branch)
    b = outcome_of(mj.first_status, mj.status, mj.branch)
    row = {
        "roll_deg": round(float(np.rad2deg(roll_rad)), 3),
        "insert_mm": round(insert_mm, 3),
        "production": a,
        "mujoco": b,
        "same_branch": a == b,
        "production_decided_mm": None if prod.first_status is None
        else round(prod.first_status[2], 2),
        "mujoco_decided_mm": None if mj.first_status is None else round(mj.first_status[2], 2),
        "tip_distance_mm": round(float(np.linalg.norm(prod.tip - mj.tip)), 4),
        "production_tip_mm": np.round(prod.tip, 4).tolist(),
        "mujoco_tip_mm": np.round(mj.tip, 4).tolist(),
        "mujoco_inserted_mm": round(mj.inserted_mm, 3),
        "mujoco_outside_mm": round(mj.max_outside_mm, 4),
        "production_cpu_s": round(prod.cpu_s, 3),
        "mujoco_cpu_s": round(mj.cpu_s, 3),
        "production_wall_s": round(prod.wall_s, 3),
        "mujoco_wall_s": round(mj.wall_s, 3),
    }
    return row, prod, mj

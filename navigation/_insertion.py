"""Pushing and turning the wire: quasi-static insertion, one equilibrium per step.

:class:`WireInVessel` holds the one piece of state the simulation has (the wire's shape,
how much of it is out of the catheter, the proximal roll, the friction history) and offers
the clinician's moves: :meth:`push`, :meth:`pull`, :meth:`turn`. Each move is taken in
steps of ``step_mm`` (or ``turn_step_rad``); every step solves for static equilibrium
(:func:`navigation._newton.solve_equilibrium`) warm-started from the step before, with
Coulomb friction lagged by one step (each contact point's friction opposes the way it
slid during the previous step, at the previous step's normal force, regularised below a
slip of ``slip_mm``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ._chain import ChainLayout, carry_state, layout, sample_grid
from ._field import DistanceField
from ._newton import Equilibrium, NewtonSettings, solve_equilibrium
from ._rod import chain
from ._wire import WireModel

TIP_FORCE_ZONE_MM = 1.0


@dataclass(frozen=True)
class SimSettings:
    """Numerical settings of the insertion (mm, N, rad)."""

    step_mm: float = 0.5
    turn_step_rad: float = np.deg2rad(15.0)
    contact_stiffness_n_per_mm: float = 200.0
    contact_smoothing_mm: float = 0.02
    slip_mm: float = 0.01
    newton: NewtonSettings = field(default_factory=NewtonSettings)
    save_every_mm: float = 1.0
    start_mm: float = 1.0


@dataclass
class WireFrame:
    """A saved step: inserted length s (mm), roll (rad), the wire polyline from the clamp
    to the distal end (k, 3) mm, contact points (c, 3) mm and their forces (c,) N."""

    s: float
    roll_rad: float
    wire: np.ndarray
    contact_points: np.ndarray
    contact_forces: np.ndarray


class WireInVessel:
    """A wire being pushed and turned through a vessel (the simulation's only state).

    Parameters
    ----------
    model : the wire (rest shape, stiffness); field : the lumen's signed distance
    clamp_point : (3,) mm, the catheter exit; clamp_frame : (3, 3), columns x, y, z with
        z the direction the wire leaves the catheter and x the material x axis at roll 0
    roll_rad : proximal roll to start at
    settings : numerical settings
    """

    def __init__(self, model: WireModel, field: DistanceField, clamp_point: np.ndarray,
                 clamp_frame: np.ndarray, roll_rad: float = 0.0,
                 settings: SimSettings | None = None) -> None:
        self.settings = settings or SimSettings()
        self.model = model
        self.field = field
        self.clamp_point = np.asarray(clamp_point, dtype=float)
        self.clamp_frame = np.asarray(clamp_frame, dtype=float)
        self.roll_rad = float(roll_rad)
        self.grid = sample_grid(model)
        self.s = self.settings.start_mm
        self.layout: ChainLayout = layout(model, self.s, self.grid)
        self.q = np.zeros(3 * len(self.layout.lengths))
        n = len(self.grid)
        self._pos = np.full((n, 3), np.nan)
        self._slide = np.zeros((n, 3))
        self._normal_force = np.zeros(n)
        self._normal = np.zeros((n, 3))
        self.frames: list[WireFrame] = []
        # fixed external point forces on the sample grid (N; tests and load cases)
        self.loads = np.zeros((n, 3))
        self.iterations = 0
        self.steps = 0
        self.unconverged = 0
        self.peak_contact_n = 0.0
        self.peak_tip_n = 0.0
        self.max_penetration_mm = 0.0
        self.eq: Equilibrium = self._solve()
        self._save()

    # -- geometry -------------------------------------------------------------------
    def _clamp_rotation(self) -> np.ndarray:
        c, s = np.cos(self.roll_rad), np.sin(self.roll_rad)
        return self.clamp_frame @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    def wire_points(self) -> np.ndarray:
        """The wire from the clamp to the distal end (k, 3) mm."""
        _R, o, _ax = chain(self.q, self.layout.rest, self.layout.lengths, self._clamp_rotation(),
                           self.clamp_point)
        return o

    @property
    def tip(self) -> np.ndarray:
        return self.wire_points()[-1]

    # -- moves ------------------------------------------------------------------------
    def push(self, length_mm: float) -> None:
        """Feed ``length_mm`` of wire (steps of ``step_mm``)."""
        self._move(abs(length_mm))

    def pull(self, length_mm: float) -> None:
        """Withdraw ``length_mm`` of wire (never below the first step)."""
        self._move(-min(abs(length_mm), self.s - self.settings.start_mm))

    def turn(self, angle_rad: float) -> None:
        """Roll the proximal end by ``angle_rad`` (steps of ``turn_step_rad``)."""
        n = max(int(np.ceil(abs(angle_rad) / self.settings.turn_step_rad)), 1)
        for _ in range(n):
            self.roll_rad += angle_rad / n
            self._step()

    def _move(self, length_mm: float) -> None:
        n = int(np.ceil(abs(length_mm) / self.settings.step_mm - 1e-9))
        for _ in range(n):
            new_s = self.s + length_mm / n
            if new_s > self.model.node_sigma[-1] - 2 * self.model.shaft_piece_mm:
                self.model = self.model.extend(new_s + 50.0)
                self.grid = sample_grid(self.model)
                self._grow_history()
            new = layout(self.model, new_s, self.grid)
            self.q = carry_state(self.q, self.layout, new, self.model)
            self.layout, self.s = new, new_s
            self._step()

    def _grow_history(self) -> None:
        n_old, n = len(self._pos), len(self.grid)
        self._pos = np.vstack([self._pos, np.full((n - n_old, 3), np.nan)])
        self._slide = np.vstack([self._slide, np.zeros((n - n_old, 3))])
        self._normal_force = np.r_[self._normal_force, np.zeros(n - n_old)]
        self._normal = np.vstack([self._normal, np.zeros((n - n_old, 3))])
        self.loads = np.vstack([self.loads, np.zeros((n - n_old, 3))])

    # -- one equilibrium ----------------------------------------------------------------
    def _friction(self) -> np.ndarray:
        idx = self.layout.sample_index
        mu = self.model.mechanics.friction
        slide, n = self._slide[idx], self._normal[idx]
        tang = slide - np.einsum("ij,ij->i", slide, n)[:, None] * n
        mag = np.linalg.norm(tang, axis=1)
        unit = tang / np.maximum(mag, self.settings.slip_mm)[:, None]
        return -mu * self._normal_force[idx][:, None] * unit + self.loads[idx]

    def _args(self, f_ext: np.ndarray) -> tuple:
        L, st = self.layout, self.settings
        f = self.field
        return (L.rest, L.lengths, self._clamp_rotation(), self.clamp_point, L.kb, L.kt, L.piece,
                L.offset, np.ascontiguousarray(f_ext), f.blocks, f.table, f.origin, f.spacing_mm,
                f.outside_mm, self.model.mechanics.radius_mm, st.contact_stiffness_n_per_mm,
                st.contact_smoothing_mm)

    def _solve(self) -> Equilibrium:
        eq = solve_equilibrium(self.q, self._args(self._friction()), self.settings.newton)
        self.q = eq.q
        self.iterations += eq.iterations
        self.steps += 1
        self.unconverged += not eq.converged
        idx = self.layout.sample_index
        prev = self._pos[idx]
        moved = np.where(np.isnan(prev), 0.0, eq.points - prev)
        self._slide[idx] = moved
        self._pos[idx] = eq.points
        self._normal_force[idx] = eq.force
        self._normal[idx] = eq.normal
        self.peak_contact_n = max(self.peak_contact_n, float(eq.force.max(initial=0.0)))
        tip_zone = self.grid[idx] <= TIP_FORCE_ZONE_MM
        self.peak_tip_n = max(self.peak_tip_n, float(eq.force[tip_zone].max(initial=0.0)))
        self.max_penetration_mm = max(self.max_penetration_mm,
                                      float(-eq.clearance.min(initial=0.0)))
        return eq

    def _step(self) -> None:
        self.eq = self._solve()
        last = self.frames[-1] if self.frames else None
        if (last is None or abs(self.s - last.s) >= self.settings.save_every_mm - 1e-9
                or abs(self.roll_rad - last.roll_rad) > 1e-9):
            self._save()

    def _save(self) -> None:
        eq = self.eq
        hit = eq.force > 1e-4
        self.frames.append(WireFrame(self.s, self.roll_rad, self.wire_points(),
                                     eq.points[hit], eq.force[hit]))

    def resolve(self) -> None:
        """Solve again in place (after changing :attr:`loads`)."""
        self._step()

    def tip_force_n(self) -> float:
        """Contact force (N) on the distal ``TIP_FORCE_ZONE_MM`` now."""
        zone = self.grid[self.layout.sample_index] <= TIP_FORCE_ZONE_MM
        return float(self.eq.force[zone].max(initial=0.0))

    def in_region(self) -> bool:
        """Whether the whole wire is inside the field's grid (the cropped region)."""
        return bool(np.all(self.field.sample(self.eq.points, hessian=False).in_grid))

    def stats(self) -> dict:
        return {"steps": self.steps, "newton_iterations": self.iterations,
                "unconverged_steps": self.unconverged}


def timed() -> tuple[float, float]:
    """(CPU, wall) clocks now."""
    return time.process_time(), time.perf_counter()

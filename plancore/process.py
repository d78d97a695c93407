"""Step-by-step simulation of the robot's shaping process, independent of the chain formula.

The robot shapes distal first. Lab frame: origin at the bend point (the Stabilizer edge),
+z along the shaft towards the tip, the Carriage's pinch always bends about lab +x.
Rolling the Drive Nozzle to ``phi`` turns the wire by ``-phi`` in the lab, so the fixed
pinch axis lies at angle ``+phi`` in the wire's material frame, matching model.md's
``B_k = Rz(phi_k) Rx(theta_k) Rz(-phi_k)``. After the last cycle the result is expressed
in the material frame (as if the nozzle were back at roll 0).

Used by tests to check the chain formula, and by the virtual robot to execute steps.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


def _rot_x(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _rot_z(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@dataclass
class WireProcessState:
    """The protruding, shaped part of the wire during shaping, in the lab frame.

    Attributes
    ----------
    points : (j, 3) float, mm
        Joints from the bend point (row 0, at the origin) to the tip (last row).
    nozzle_roll : float, rad
        Current absolute nozzle angle.
    """

    points: np.ndarray = field(default_factory=lambda: np.zeros((1, 3)))
    nozzle_roll: float = 0.0

    def feed(self, length: float) -> None:
        """Advance the wire by ``length`` mm; a new joint appears at the bend point."""
        moved = self.points + np.array([0.0, 0.0, length])
        self.points = np.vstack([np.zeros((1, 3)), moved])

    def roll_to(self, angle: float) -> None:
        """Turn the nozzle to the absolute angle ``angle`` (rad); the wire turns by -delta."""
        turn = -(angle - self.nozzle_roll)
        self.points = self.points @ _rot_z(turn).T
        self.nozzle_roll = angle

    def pinch(self, theta: float) -> None:
        """Bend everything distal to the bend point by ``theta`` rad about lab +x."""
        self.points = self.points @ _rot_x(theta).T

    def in_material_frame(self) -> np.ndarray:
        """(j, 3) points base first, rotated back to nozzle roll 0."""
        return self.points @ _rot_z(self.nozzle_roll).T


def simulate_shaping(phi: np.ndarray, theta: np.ndarray, feeds: np.ndarray) -> np.ndarray:
    """Run the roll-bend-advance cycles k = 1..n and return the final shape.

    Parameters
    ----------
    phi : (n,) absolute nozzle rolls, rad, segment 1 first
    theta : (n,) bend of each segment, rad
    feeds : (n,) segment lengths delta_k, mm

    Returns
    -------
    (n+1, 3) polyline, mm, base first, in the material frame at roll 0.
    """
    phi, theta, feeds = (np.asarray(a, dtype=float) for a in (phi, theta, feeds))
    state = WireProcessState()
    state.feed(feeds[0])  # the tip protrudes delta_1 before the first bend
    for k in range(phi.shape[0]):
        state.roll_to(phi[k])
        state.pinch(theta[k])
        if k + 1 < phi.shape[0]:
            state.feed(feeds[k + 1])
    return state.in_material_frame()

"""Mechanical properties of the wire for simulated navigation (stiffness, friction, limits).

Plain data shared by the robot profile (which reads them from its ``[wire]`` section) and
the navigation simulation (which uses them); each value carries where it came from.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

from ._errors import check_finite_scalar


@dataclass(frozen=True)
class WireMechanics:
    """Bending and twisting stiffness, wall friction and the tip force limit of a wire.

    Attributes
    ----------
    diameter_mm : outer diameter, mm
    tip_length_mm : length of the (softer) shapeable tip, mm
    ei_shaft_n_mm2, ei_tip_n_mm2 : bending stiffness EI of the shaft and the tip, N mm^2
    gj_shaft_n_mm2, gj_tip_n_mm2 : twisting stiffness GJ, N mm^2
    friction : Coulomb coefficient against the vessel wall
    tip_force_limit_n : tip force against the wall above which a run is stopped, N
    stiffness_source, friction_source, force_limit_source : where each value comes from
    name : the wire's name
    """

    diameter_mm: float
    tip_length_mm: float
    ei_shaft_n_mm2: float
    ei_tip_n_mm2: float
    gj_shaft_n_mm2: float
    gj_tip_n_mm2: float
    friction: float
    tip_force_limit_n: float
    stiffness_source: str = ""
    friction_source: str = ""
    force_limit_source: str = ""
    name: str = ""

    def __post_init__(self) -> None:
        for key in ("diameter_mm", "tip_length_mm", "ei_shaft_n_mm2", "ei_tip_n_mm2",
                    "gj_shaft_n_mm2", "gj_tip_n_mm2", "tip_force_limit_n"):
            object.__setattr__(self, key, check_finite_scalar(f"wire.{key}",
                                                              getattr(self, key), low=1e-9))
        object.__setattr__(self, "friction",
                           check_finite_scalar("wire.friction", self.friction, low=0.0))

    @property
    def radius_mm(self) -> float:
        return 0.5 * self.diameter_mm

    def to_dict(self) -> dict:
        return asdict(self)

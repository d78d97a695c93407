"""The phantom's layout with its lengths, angles and radii as parameters.

The construction is the bundled phantom's (:mod:`anatomy.phantom._layout`, whose side
builder this module drives): the same anchor points (basilar tip at the origin, PComm and
ophthalmic origins on the ICA), the same siphon "turtle" legs and the same vessel set;
what the bundled phantom fixes is a parameter here. With :func:`phantom_parameters` it
reproduces ``cow_layout`` (a test checks the exact centerlines agree). Each side is built
in the left half (x < 0) from its own parameters; the right side's is mirrored. RAS, mm;
angles in the parameter dict are degrees (they are people's numbers), converted here.
"""

from __future__ import annotations

import math
from dataclasses import fields
from functools import lru_cache
from typing import Any

import numpy as np

from ..phantom._layout import (
    _ACOM_RADIUS_MM,
    _AJ,
    _BASILAR_RADIUS_MM,
    _M1,
    _O,
    _PC,
    _PJ,
    _SIPHON_LEGS,
    _TE,
    _VB,
    ACHA_PAST_PCOM_MM,
    InvalidAnatomyError,
    Junction,
    Layout,
    SideRadii,
    Vessel,
    _both_sides,
    _ica_polyline,
    _phantom_radii,
    _rotate_towards,
    _side,
    _siphon_preset,
    _unit,
    cow_layout,
    pca_curve,
)

# ACHA_PAST_PCOM_MM and InvalidAnatomyError live with the side builder and are re-exported
__all__ = ["ACHA_PAST_PCOM_MM", "EXPECTED_PORTS", "InvalidAnatomyError", "phantom_parameters",
           "phantom_shared_parameters", "population_layout", "side_layout"]

EXPECTED_PORTS = 13  # 6 per side (ICA, MCA, ACA, PCA, ophthalmic, AChA) + basilar
# the "a1" landmark (inside the lumen) lies this far along the A1, as a fraction of its
# length from the ICA terminus: the end of the path ica_a1, whose last bifurcation is the
# terminus (so the tip window ends 5 mm into the A1, not past the ACoA)
A1_LANDMARK_FRACTION = 0.6
# the P2's drawn length is met to this tolerance, mm
P2_LENGTH_TOL_MM = 1e-6


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.arccos(np.clip(_unit(a) @ _unit(b), -1.0, 1.0)))


@lru_cache(maxsize=1)
def _phantom_terminus_on_curve() -> tuple[float, float, float]:
    """Where the phantom's A1 leaves its ICA: the curve point nearest the terminus corner."""
    ica = cow_layout().vessel("ica").curve
    return tuple(float(x) for x in ica.point(ica.nearest_s(_TE)))


def phantom_parameters(siphon: str = "U", pcom: str = "normal") -> dict[str, Any]:
    """The parameters of the bundled phantom (``cow_layout(siphon, None, pcom)``), one side."""
    d_in = _unit(_PC - _O)  # direction of the ICA arriving at the PComm origin
    c7 = _TE - _PC
    r = _phantom_radii(pcom)
    return {
        "siphon": siphon, "pcom_variant": pcom,
        "genu_radius_factor": 1.0, "s_offset_mm": _siphon_preset("S")[2],
        **_SIPHON_LEGS,
        "ica_bend_at_pcom_deg": math.degrees(_angle(d_in, c7)),
        "c7_length_mm": float(np.linalg.norm(c7)),
        "mca_takeoff_deg": math.degrees(_angle(c7, _M1 - _TE)),
        "m1_length_mm": float(np.linalg.norm(_M1 - _TE)),
        "a1_length_mm": float(np.linalg.norm(_AJ - np.array(_phantom_terminus_on_curve()))),
        "aca_takeoff_deg": math.degrees(_angle(c7, _AJ - np.array(
            _phantom_terminus_on_curve()))),
        "p2_length_mm": _p2_length(pca_curve(_PJ), _PJ),
        "pcom_length_mm": float(np.linalg.norm(_PJ - _PC)),
        "ica_cavernous_diameter_mm": 2.0 * r.ica_cavernous,
        "ica_terminus_diameter_mm": 2.0 * r.ica_terminus,
        "m1_diameter_mm": 2.0 * r.m1, "a1_diameter_mm": 2.0 * r.a1,
        "pcom_diameter_mm": 2.0 * r.pcom, "p1_diameter_mm": 2.0 * r.p1,
        "p2_diameter_mm": 2.0 * r.p2, "ophthalmic_diameter_mm": 2.0 * r.ophthalmic,
        "acha_diameter_mm": 2.0 * r.acha,
    }


def phantom_shared_parameters() -> dict[str, float]:
    """The bundled phantom's per-patient parameters (basilar, ACoA)."""
    return {"basilar_length_mm": float(np.linalg.norm(_VB)),
            "basilar_diameter_mm": 2.0 * _BASILAR_RADIUS_MM,
            "acom_span_mm": -2.0 * float(_AJ[0]), "acom_diameter_mm": 2.0 * _ACOM_RADIUS_MM}


def _a1_direction(te: np.ndarray, c: np.ndarray, length: float, span: float,
                  takeoff_rad: float) -> np.ndarray:
    """A1 direction at ``takeoff_rad`` from the C7 direction ``c``, turned about ``c`` out
    of the plane of ``c`` and the phantom's A1 by the least azimuth that puts the A1/A2
    junction ``span / 2`` left of the midline (x = -span / 2).

    Raises
    ------
    InvalidAnatomyError
        When no azimuth reaches the midline.
    """
    ref = _AJ - np.array(_phantom_terminus_on_curve())
    p = ref - (ref @ c) * c
    p /= np.linalg.norm(p)
    q = np.cross(c, p)
    ca, sa = math.cos(takeoff_rad), math.sin(takeoff_rad)
    m = ((-0.5 * span - te[0]) / length - ca * c[0]) / sa
    R = math.hypot(p[0], q[0])
    if abs(m) > R:
        raise InvalidAnatomyError(f"an A1 of {length:.1f} mm at "
                                  f"{math.degrees(takeoff_rad):.0f} deg cannot reach the "
                                  "midline")
    base, half = math.atan2(q[0], p[0]), math.acos(m / R)
    psi = min((base + half, base - half), key=lambda t: abs(math.remainder(t, 2 * math.pi)))
    return ca * c + sa * (math.cos(psi) * p + math.sin(psi) * q)


def _p2_length(curve: Any, p1p2: np.ndarray) -> float:
    return float(curve.length - curve.nearest_s(p1p2))


def _p2_scale(p1p2: np.ndarray, length_mm: float) -> float:
    """The factor on the phantom's P2 course that makes the P2 ``length_mm`` long."""
    scale = 1.0
    for _ in range(30):
        got = _p2_length(pca_curve(p1p2, scale), p1p2)
        if abs(got - length_mm) <= P2_LENGTH_TOL_MM:
            return scale
        scale *= length_mm / got
    raise InvalidAnatomyError(f"no P2 course of {length_mm:.1f} mm")


def side_layout(params: dict[str, Any], span_mm: float) -> tuple[
        list[Vessel], list[Junction], dict[str, np.ndarray], dict[str, float]]:
    """One side (built at x < 0): vessels, junctions, landmarks and derived quantities.

    Raises
    ------
    InvalidAnatomyError
        When the parameters do not make a valid side (fillets overlap, a derived length
        outside its range is left to the caller).
    """
    siphon = params["siphon"]
    genu0, pitch_deg, _ = _siphon_preset(siphon)
    s_offset = params["s_offset_mm"] if siphon == "S" else 0.0
    # C7 leaves the PComm origin bent by the sampled angle, in the phantom's plane
    c = _rotate_towards(-_unit(_O - _PC), _TE - _PC,
                        math.radians(params["ica_bend_at_pcom_deg"]))
    TE = _PC + params["c7_length_mm"] * c
    M1 = TE + params["m1_length_mm"] * _rotate_towards(
        c, _M1 - _TE, math.radians(params["mca_takeoff_deg"]))
    pts, corner_r = _ica_polyline(
        genu0 * params["genu_radius_factor"], pitch_deg, s_offset, TE, M1,
        **{k: params[k] for k in _SIPHON_LEGS})
    PJ = _PC + params["pcom_length_mm"] * _unit(_PJ - _PC)
    a1_len = params["a1_length_mm"]

    takeoff = math.radians(params["aca_takeoff_deg"])

    def a1_end(te_on: np.ndarray) -> np.ndarray:
        return te_on + a1_len * _a1_direction(te_on, c, a1_len, span_mm, takeoff)

    radii = SideRadii(**{f.name: 0.5 * params[f"{f.name}_diameter_mm"]
                         for f in fields(SideRadii)})
    vessels, junctions, landmarks, arcs = _side(pts, corner_r, TE, PJ, a1_end, radii,
                                                _p2_scale(PJ, params["p2_length_mm"]))
    te_on = next(j.position for j in junctions if j.name == "ica-terminus")
    aca = next(v for v in vessels if v.name == "aca").curve
    s_aj = aca.nearest_s(next(j.position for j in junctions if j.name == "a1-a2"))
    landmarks["a1"] = aca.point(A1_LANDMARK_FRACTION * s_aj)
    derived = {"p1_length_mm": arcs["p1_length_mm"], "p2_length_mm": arcs["p2_length_mm"],
               "aca_takeoff_deg": math.degrees(_angle(c, a1_end(te_on) - te_on)),
               "pcom_origin_to_terminus_mm": arcs["pcom_origin_to_terminus_mm"]}
    return vessels, junctions, landmarks, derived


def population_layout(left: dict[str, Any], right: dict[str, Any],
                      shared: dict[str, float]) -> tuple[Layout, dict[str, float]]:
    """Both sides, the basilar and the ACoA; returns the layout and derived quantities
    (``left_*``, ``right_*``, ``acom_length_mm``)."""
    span = shared["acom_span_mm"]
    lv, lj, lm, ld = side_layout(left, span)
    rv, rj, rm, rd = side_layout(right, span)
    vessels, junctions, landmarks, balls = _both_sides(
        (lv, lj, lm), (rv, rj, rm), shared["basilar_length_mm"] * _unit(_VB),
        0.5 * shared["basilar_diameter_mm"], 0.5 * shared["acom_diameter_mm"])
    derived = {f"left_{k}": v for k, v in ld.items()}
    derived.update({f"right_{k}": v for k, v in rd.items()})
    derived["acom_length_mm"] = float(next(v for v in vessels if v.name == "acom").curve.length)
    layout = Layout(vessels, junctions, landmarks, balls,
                    {"left": dict(left), "right": dict(right), "shared": dict(shared)})
    return layout, derived

"""The phantom's layout with its lengths, angles and radii as parameters.

The construction is the bundled phantom's (:mod:`anatomy.phantom._layout`): the same
anchor points (basilar tip at the origin, PComm and ophthalmic origins on the ICA), the
same siphon "turtle" legs and the same vessel set; what the bundled phantom fixes is a
parameter here. With :func:`phantom_parameters` it reproduces ``cow_layout`` (a test
checks the exact centerlines agree). Each side is built in the left half (x < 0) from its
own parameters; the right side's is mirrored. RAS, mm; angles in the parameter dict are
degrees (they are people's numbers), converted here.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import Any

import numpy as np

from ..phantom._curves import FilletCurve
from ..phantom._layout import Junction, Layout, Vessel, _mirror, _mirrored_vessel, _unit

# the bundled phantom's anchor points (left side), see anatomy.phantom._layout
_PJ0 = np.array([-5.5, 0.8, 4.3])  # P1/P2 junction
_O = np.array([-10.0, 16.5, 0.5])  # ophthalmic origin
_PC = np.array([-11.0, 12.0, 7.0])  # PComm origin on the ICA
_TE0 = np.array([-14.0, 13.5, 13.0])  # ICA terminus
_AJ0 = np.array([-1.25, 18.5, 15.0])  # A1/A2 junction
_M10 = np.array([-29.2, 11.9, 17.8])  # M1 end
_VB0 = np.array([0.0, -8.0, -27.0])  # vertebrobasilar junction
_P2_KNEE = np.array([-12.0, -5.0, 5.5])
_P2_END = np.array([-16.0, -14.0, 6.0])
_PRESETS = {"U": (4.0, 0.0), "V": (2.8, 8.0), "C": (5.0, -12.0), "S": (4.0, 0.0)}
# the anterior choroidal leaves this far (mm, along the ICA) past the PComm origin (Uz 2005)
ACHA_PAST_PCOM_MM = 2.4
EXPECTED_PORTS = 13  # 6 per side (ICA, MCA, ACA, PCA, ophthalmic, AChA) + basilar


class InvalidAnatomyError(ValueError):
    """A parameter draw that does not make a valid anatomy (reason in the message)."""


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.arccos(np.clip(_unit(a) @ _unit(b), -1.0, 1.0)))


def _in_plane(a: np.ndarray, towards: np.ndarray, angle_rad: float) -> np.ndarray:
    """Unit vector at ``angle_rad`` from unit ``a`` in the plane of ``a`` and ``towards``."""
    perp = towards - (a @ towards) * a
    perp /= np.linalg.norm(perp)
    return math.cos(angle_rad) * a + math.sin(angle_rad) * perp


@lru_cache(maxsize=1)
def _phantom_terminus_on_curve() -> tuple[float, float, float]:
    """Where the phantom's A1 leaves its ICA: the curve point nearest the terminus corner."""
    from ..phantom._layout import cow_layout  # noqa: PLC0415

    ica = cow_layout().vessel("ica").curve
    return tuple(float(x) for x in ica.point(ica.nearest_s(_TE0)))


def phantom_parameters(siphon: str = "U", pcom: str = "normal") -> dict[str, Any]:
    """The parameters of the bundled phantom (``cow_layout(siphon, None, pcom)``), one side."""
    d_in = _unit(_PC - _O)  # direction of the ICA arriving at the PComm origin
    c7 = _TE0 - _PC
    return {
        "siphon": siphon, "pcom_variant": pcom,
        "genu_radius_factor": 1.0, "s_offset_mm": 3.0, "cavernous_horizontal_mm": 20.0,
        "petrous_horizontal_mm": 20.0, "petrous_vertical_mm": 14.0, "petrous_genu_deg": 105.0,
        "ica_bend_at_pcom_deg": math.degrees(_angle(d_in, c7)),
        "c7_length_mm": float(np.linalg.norm(c7)),
        "mca_takeoff_deg": math.degrees(_angle(c7, _M10 - _TE0)),
        "m1_length_mm": float(np.linalg.norm(_M10 - _TE0)),
        "a1_length_mm": float(np.linalg.norm(_AJ0 - np.array(_phantom_terminus_on_curve()))),
        "pcom_length_mm": float(np.linalg.norm(_PJ0 - _PC)),
        "ica_cavernous_diameter_mm": 4.9, "ica_terminus_diameter_mm": 3.6,
        "m1_diameter_mm": 3.0, "a1_diameter_mm": 2.0,
        "pcom_diameter_mm": {"normal": 1.4, "hypoplastic": 0.8, "fetal": 2.1}[pcom],
        "p1_diameter_mm": {"normal": 2.0, "hypoplastic": 2.0, "fetal": 1.4}[pcom],
        "p2_diameter_mm": 2.3, "ophthalmic_diameter_mm": 1.4, "acha_diameter_mm": 0.9,
    }


def phantom_shared_parameters() -> dict[str, float]:
    """The bundled phantom's per-patient parameters (basilar, ACoA)."""
    return {"basilar_length_mm": float(np.linalg.norm(_VB0)), "basilar_diameter_mm": 3.2,
            "acom_span_mm": 2.5, "acom_diameter_mm": 1.2}


def _a1_direction(te: np.ndarray, c: np.ndarray, length: float, span: float) -> np.ndarray:
    """A1 direction in the plane of the C7 direction ``c`` and the phantom's A1, chosen so
    that the A1/A2 junction lies ``span / 2`` left of the midline (x = -span / 2)."""
    ref = _AJ0 - np.array(_phantom_terminus_on_curve())
    p = ref - (ref @ c) * c
    p /= np.linalg.norm(p)
    A, B = c[0], p[0]
    k = (-0.5 * span - te[0]) / length
    R = math.hypot(A, B)
    if abs(k) > R:
        raise InvalidAnatomyError(f"an A1 of {length:.1f} mm cannot reach the midline")
    base, half = math.atan2(B, A), math.acos(k / R)
    a0 = _angle(c, ref)
    a = min((base + half, base - half), key=lambda t: abs(math.remainder(t - a0, 2 * math.pi)))
    return math.cos(a) * c + math.sin(a) * p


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
    genu0, pitch_deg = _PRESETS[siphon]
    genu_r = genu0 * params["genu_radius_factor"]
    s_offset = params["s_offset_mm"] if siphon == "S" else 0.0
    d = _unit(_O - _PC)
    h = _unit([0.0, -math.cos(math.radians(pitch_deg)), -math.sin(math.radians(pitch_deg))])
    phi_genu = math.acos(float(np.clip(d @ h, -1, 1)))
    G1 = _O + genu_r * math.tan(phi_genu / 2.0) * d
    G2 = G1 + params["cavernous_horizontal_mm"] * h
    G3 = G2 + 10.0 * _unit([0.0, -0.2, -1.0])
    ph = _unit([-0.6, -0.7, -0.1])
    G4 = G3 + params["petrous_horizontal_mm"] * ph
    pv = _in_plane(ph, np.array([0.0, 0.0, -1.0]),
                   math.radians(180.0 - params["petrous_genu_deg"]))
    P0 = G4 + params["petrous_vertical_mm"] * pv
    # C7 leaves the PComm origin bent by the sampled angle, in the phantom's plane
    c = _in_plane(-d, _TE0 - _PC, math.radians(params["ica_bend_at_pcom_deg"]))
    TE = _PC + params["c7_length_mm"] * c
    M1 = TE + params["m1_length_mm"] * _in_plane(c, _M10 - _TE0,
                                                 math.radians(params["mca_takeoff_deg"]))
    pts, radii = [P0, G4, G3, G2], [5.0, 4.0, 4.0]
    if s_offset:
        up = np.array([0.0, 0.0, s_offset])
        pts += [G1 + 14.0 * h + up, G1 + 9.0 * h]
        radii += [2.5, 2.5]
    pts += [G1, _PC, TE, M1]
    radii += [genu_r, 3.0, 3.0]
    try:
        ica_curve = FilletCurve(np.array(pts), radii)
    except ValueError as exc:
        raise InvalidAnatomyError(f"ICA: {exc}") from None
    s_O, s_PC, s_TE = (ica_curve.nearest_s(q) for q in (_O, _PC, TE))
    L = ica_curve.length
    r_cav = 0.5 * params["ica_cavernous_diameter_mm"]
    r_te = 0.5 * params["ica_terminus_diameter_mm"]
    r_m1 = 0.5 * params["m1_diameter_mm"]
    s_ach = s_PC + ACHA_PAST_PCOM_MM
    if s_ach > s_TE - 1.0:
        raise InvalidAnatomyError("the anterior choroidal would leave past the ICA terminus")
    ica = Vessel("ica", ica_curve, [(0.0, r_cav), (s_O, r_cav), (s_TE, r_te),
                                    (s_TE + 3.0, r_m1), (L, r_m1)], start="port", end="port")
    pc_on = ica_curve.point(s_PC)
    te_on = ica_curve.point(s_TE)
    o_on = ica_curve.point(s_O)

    PJ = _PC + params["pcom_length_mm"] * _unit(_PJ0 - _PC)
    try:
        p_curve = FilletCurve(np.array([np.zeros(3), PJ, _P2_KNEE, _P2_END]), [3.0, 6.0])
    except ValueError as exc:
        raise InvalidAnatomyError(f"PCA: {exc}") from None
    s_PJ = p_curve.nearest_s(PJ)
    r_p1, r_p2 = 0.5 * params["p1_diameter_mm"], 0.5 * params["p2_diameter_mm"]
    pca = Vessel("pca", p_curve, [(0.0, r_p1), (s_PJ - 1.0, r_p1), (s_PJ + 1.0, r_p2),
                                  (p_curve.length, r_p2)], start="inside", end="port")
    pj_on = p_curve.point(s_PJ)
    pcom_curve = FilletCurve(np.array([pc_on, pj_on]), [])
    r_pcom = 0.5 * params["pcom_diameter_mm"]
    pcomv = Vessel("pcom", pcom_curve, [(0.0, r_pcom), (pcom_curve.length, r_pcom)],
                   start="inside", end="inside")

    a1 = _a1_direction(te_on, c, params["a1_length_mm"], span_mm)
    AJ = te_on + params["a1_length_mm"] * a1
    a_curve = FilletCurve(np.array([te_on, AJ, AJ + 11.0 * _unit([-0.25, 0.45, 0.86])]), [1.5])
    s_AJ = a_curve.nearest_s(AJ)
    r_a1 = 0.5 * params["a1_diameter_mm"]
    aca = Vessel("aca", a_curve, [(0.0, r_a1), (a_curve.length, r_a1)], start="inside",
                 end="port")
    aj_on = a_curve.point(s_AJ)

    oph_curve = FilletCurve(np.array([o_on, o_on + 9.0 * _unit([0.15, 1.0, 0.45])]), [])
    r_oph = 0.5 * params["ophthalmic_diameter_mm"]
    oph = Vessel("ophthalmic", oph_curve, [(0.0, r_oph), (oph_curve.length, r_oph)])
    ach_on = ica_curve.point(s_ach)
    ach_curve = FilletCurve(np.array([ach_on, ach_on + 7.0 * _unit([-0.5, -1.0, 0.2])]), [])
    r_ach = 0.5 * params["acha_diameter_mm"]
    ach = Vessel("acha", ach_curve, [(0.0, r_ach), (ach_curve.length, r_ach)])

    vessels = [ica, pca, pcomv, aca, oph, ach]
    junctions = [
        Junction("ophthalmic-origin", o_on, float(ica.radius(s_O))),
        Junction("pcom-origin", pc_on, float(ica.radius(s_PC))),
        Junction("acha-origin", ach_on, float(ica.radius(s_ach))),
        Junction("ica-terminus", te_on, float(ica.radius(s_TE))),
        Junction("p1-p2", pj_on, r_p2),
        Junction("a1-a2", aj_on, r_a1),
    ]
    landmarks = {
        "ica": ica_curve.point(0.0),
        "pcom": pcom_curve.point(0.5 * pcom_curve.length),
        "mca": ica_curve.point(L),
        "aca": a_curve.point(a_curve.length),
        "pca": p_curve.point(p_curve.length),
        "ophthalmic": oph_curve.point(oph_curve.length),
        "acha": ach_curve.point(ach_curve.length),
    }
    derived = {"p1_length_mm": float(s_PJ), "p2_length_mm": float(p_curve.length - s_PJ),
               "aca_takeoff_deg": math.degrees(_angle(c, a1)),
               "pcom_origin_to_terminus_mm": float(s_TE - s_PC)}
    return vessels, junctions, landmarks, derived


def population_layout(left: dict[str, Any], right: dict[str, Any],
                      shared: dict[str, float]) -> tuple[Layout, dict[str, float]]:
    """Both sides, the basilar and the ACoA; returns the layout and derived quantities
    (``left_*``, ``right_*``, ``acom_length_mm``)."""
    span = shared["acom_span_mm"]
    lv, lj, lm, ld = side_layout(left, span)
    rv, rj, rm, rd = side_layout(right, span)
    right_vessels = [_mirrored_vessel(v) for v in rv]
    junctions = list(lj) + [Junction(j.name + "-r", _mirror(j.position), j.radius) for j in rj]
    landmarks = dict(lm)
    landmarks.update({k + "-r": _mirror(p) for k, p in rm.items()})
    VB = shared["basilar_length_mm"] * _unit(_VB0)
    r_bas = 0.5 * shared["basilar_diameter_mm"]
    bas_curve = FilletCurve(np.array([VB, np.zeros(3)]), [])
    basilar = Vessel("basilar", bas_curve, [(0.0, r_bas), (bas_curve.length, r_bas)],
                     start="port", end="inside")
    aj_l = next(j for j in lj if j.name == "a1-a2").position
    aj_r = _mirror(next(j for j in rj if j.name == "a1-a2").position)
    acom_curve = FilletCurve(np.array([aj_l, aj_r]), [])
    r_acom = 0.5 * shared["acom_diameter_mm"]
    acom = Vessel("acom", acom_curve, [(0.0, r_acom), (acom_curve.length, r_acom)],
                  start="inside", end="inside")
    tip_ball = (np.zeros(3), 1.1 * r_bas)
    junctions.append(Junction("basilar-tip", np.zeros(3), tip_ball[1]))
    landmarks["basilar"] = VB
    landmarks["acom"] = acom_curve.point(0.5 * acom_curve.length)
    derived = {f"left_{k}": v for k, v in ld.items()}
    derived.update({f"right_{k}": v for k, v in rd.items()})
    derived["acom_length_mm"] = float(acom_curve.length)
    layout = Layout(lv + right_vessels + [basilar, acom], junctions, landmarks, [tip_ball],
                    {"left": dict(left), "right": dict(right), "shared": dict(shared)})
    return layout, derived

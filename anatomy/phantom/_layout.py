"""The parametric Circle of Willis region: vessel curves, radii, junctions, landmarks.

Frame: RAS (+x to the patient's right, +y anterior, +z superior), mm, origin at the
basilar tip. The left side (x < 0) is built and mirrored for the right. The side builder
(:func:`_ica_polyline`, :func:`_side`, :func:`_both_sides`) is shared with the
parameterised population layout (:mod:`anatomy.population._layout`), which moves the
anchor points and radii the phantom fixes here. The layout is a
design choice, not a published model; its lengths, angles and radii are typical values
from the literature:

- Diameters: ICA petrous/cavernous (Baz, Medicina 2021;57:832; Rai, JNIS 2013;5:371;
  Mathew & Lakshmi, IJCAP), ICA terminus 3.6 mm (Rai 2013), ophthalmic 1.38 mm (Baz, Exp
  Ther Med 2021, 10.3892/etm.2021.11035), PComm 1.4-1.6 mm (Pedroza, Neurosurgery
  1987;20:228; Dzierzanowski, Folia Morphol 2014), anterior choroidal 0.94 mm (Uz, Folia
  Morphol 2005;64:269), M1 3.1 mm (Rai 2013; Umansky, J Neurosurg 1984), A1 1.9-2.06 mm
  and ACoA 1.1 mm (Lee & Rhee, JKNS; Folia Morphol 2018, 10.5603/FM.a2018.0095), P1
  1.8-2.2 mm and P2 2.32 mm (Vitosevic, Turk Neurosurg 2019; Uz, Neurosurg Rev
  2019;42:155), basilar 3.1-3.6 mm (Rai, JNIS 2013;5:597).
- Lengths: PComm 12.5-15 mm (Pedroza; Dzierzanowski), A1 13.9-15.3 mm, ACoA 1.7-3 mm
  (Lee & Rhee; Folia Morphol 2018), M1 15-16 mm (Umansky), P1 6.8 mm and P2 20 mm (Uz
  2019), basilar 27-34 mm (Rai 2013b; Vitosevic), petrous vertical 12 mm and horizontal
  20 mm, petrous genu 105 deg (Keshelava, Neuroanatomy 2009;8:46), cavernous ICA 35.9 mm
  (Mathew), C7 about 7 mm with the anterior choroidal 2.4 mm past the PComm (Uz 2005).
- Angles: ICA bend at the PComm origin 48 deg (3DRA, JNIS), PComm-C7 127 deg and A1-A2
  120 deg (Vos et al., MRA), MCA takeoff 44 deg and ACA about 100 deg at the ICA
  terminus, basilar bifurcation 103 deg (Tutuncu, J Neurosurg 2014;121:1401); siphon
  shapes U/V/C/S (Zhou 2015, doi 10.3969/j.issn.2095-4344.2015.15.015) and mean siphon
  curvature 0.34 /mm (Chueh, AJNR 2009;30:1159).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ._curves import FilletCurve

SIPHON_TYPES = ("U", "V", "C", "S")
PCOM_VARIANTS = ("normal", "hypoplastic", "fetal")


@dataclass
class Vessel:
    """One swept tube: its exact centerline curve and radius profile.

    radius_knots : (s mm, r mm) pairs, linear in between
    start, end : "port" (an open cut end) or "inside" (hidden inside another vessel)
    """

    name: str
    curve: FilletCurve
    radius_knots: list[tuple[float, float]]
    start: str = "inside"
    end: str = "port"

    def radius(self, s: np.ndarray | float) -> np.ndarray:
        k = np.array(self.radius_knots, dtype=float)
        return np.interp(s, k[:, 0], k[:, 1])


@dataclass
class Junction:
    """Where vessels meet: position (3,) mm and the largest radius there (mm)."""

    name: str
    position: np.ndarray
    radius: float


@dataclass
class Layout:
    """The whole phantom. balls: (centre (3,), radius) spheres added to the union."""

    vessels: list[Vessel]
    junctions: list[Junction]
    landmarks: dict[str, np.ndarray]
    balls: list[tuple[np.ndarray, float]] = field(default_factory=list)
    parameters: dict = field(default_factory=dict)

    def vessel(self, name: str) -> Vessel:
        return next(v for v in self.vessels if v.name == name)


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def _rotate_towards(a: np.ndarray, b: np.ndarray, angle: float) -> np.ndarray:
    """Unit vector at ``angle`` (rad) from ``a`` in the plane of ``a`` and ``b``."""
    perp = b - (a @ b) * a
    perp /= np.linalg.norm(perp)
    return np.cos(angle) * a + np.sin(angle) * perp


def _siphon_preset(siphon: str) -> tuple[float, float, float]:
    """(genu radius mm, cavernous pitch deg, S-bend offset mm) per siphon type."""
    presets = {"U": (4.0, 0.0, 0.0), "V": (2.8, 8.0, 0.0), "C": (5.0, -12.0, 0.0),
               "S": (4.0, 0.0, 3.0)}
    return presets[siphon]


class InvalidAnatomyError(ValueError):
    """A geometry that does not make a valid anatomy (reason in the message)."""


def _fixed(x: float, y: float, z: float) -> np.ndarray:
    """A read-only point (3,) mm: the anchors are shared by every layout built."""
    p = np.array([x, y, z], dtype=float)
    p.flags.writeable = False
    return p


# The phantom's anchor points (left side, mm). The ophthalmic and PComm origins are shared
# by every layout built here (the siphon is built proximally from them); the others are
# the phantom's values of points a parameterised layout moves.
_O = _fixed(-10.0, 16.5, 0.5)  # ophthalmic origin
_PC = _fixed(-11.0, 12.0, 7.0)  # PComm origin on the ICA
_PJ = _fixed(-5.5, 0.8, 4.3)  # P1/P2 junction, where the PComm joins
_TE = _fixed(-14.0, 13.5, 13.0)  # ICA terminus
_AJ = _fixed(-1.25, 18.5, 15.0)  # A1/A2 junction (ACoA end)
_M1 = _fixed(-29.2, 11.9, 17.8)  # M1 end
_P2_KNEE = _fixed(-12.0, -5.0, 5.5)
_P2_END = _fixed(-16.0, -14.0, 6.0)
_VB = _fixed(0.0, -8.0, -27.0)  # vertebrobasilar junction (the basilar's port)
# the phantom's siphon legs (mm, deg), arguments of _ica_polyline
_SIPHON_LEGS = {"cavernous_horizontal_mm": 20.0, "petrous_horizontal_mm": 20.0,
                "petrous_vertical_mm": 14.0, "petrous_genu_deg": 105.0}
_BASILAR_RADIUS_MM = 1.6
_ACOM_RADIUS_MM = 0.6
# the anterior choroidal leaves this far (mm, along the ICA) past the PComm origin (Uz 2005)
ACHA_PAST_PCOM_MM = 2.4


@dataclass(frozen=True)
class SideRadii:
    """Lumen radii (mm) of one side's vessels."""

    ica_cavernous: float
    ica_terminus: float
    m1: float
    p1: float
    p2: float
    pcom: float
    a1: float
    ophthalmic: float
    acha: float


def _phantom_radii(pcom: str) -> SideRadii:
    pcom_r, p1_r = {"normal": (0.7, 1.0), "hypoplastic": (0.4, 1.0),
                    "fetal": (1.05, 0.7)}[pcom]
    return SideRadii(ica_cavernous=2.45, ica_terminus=1.8, m1=1.5, p1=p1_r, p2=1.15,
                     pcom=pcom_r, a1=1.0, ophthalmic=0.7, acha=0.45)


def _ica_polyline(genu_r: float, pitch_deg: float, s_offset_mm: float, terminus: np.ndarray,
                  m1_end: np.ndarray, *, cavernous_horizontal_mm: float,
                  petrous_horizontal_mm: float, petrous_vertical_mm: float,
                  petrous_genu_deg: float) -> tuple[np.ndarray, list[float]]:
    """The ICA's control points (k, 3) mm, carotid canal to M1 end, and corner radii (mm).

    The siphon is built proximally from the ophthalmic origin ("turtle" legs), then the
    supraclinoid ICA runs through the PComm origin and the terminus to the M1 end.
    """
    d = _unit(_O - _PC)  # going proximally from O: anterior and down
    h = _unit([0.0, -np.cos(np.radians(pitch_deg)), -np.sin(np.radians(pitch_deg))])
    phi_genu = np.arccos(np.clip(d @ h, -1, 1))
    G1 = _O + genu_r * np.tan(phi_genu / 2.0) * d  # genu corner: its arc ends exactly at O
    G2 = G1 + cavernous_horizontal_mm * h  # horizontal cavernous, to the posterior bend
    G3 = G2 + 10.0 * _unit([0.0, -0.2, -1.0])  # posterior vertical (C4 ascending) segment
    ph = _unit([-0.6, -0.7, -0.1])
    G4 = G3 + petrous_horizontal_mm * ph  # petrous horizontal segment, to the petrous genu
    pv = _rotate_towards(ph, np.array([0.0, 0.0, -1.0]),
                         np.radians(180.0 - petrous_genu_deg))
    P0 = G4 + petrous_vertical_mm * pv  # petrous vertical to the carotid canal (the port)
    pts = [P0, G4, G3, G2]
    radii = [5.0, 4.0, 4.0]
    if s_offset_mm:
        # S type: the horizontal segment climbs and drops back onto its line 9 mm before
        # the genu, so that the genu (and its arc ending at O) is unchanged
        up = np.array([0.0, 0.0, s_offset_mm])
        pts += [G1 + 14.0 * h + up, G1 + 9.0 * h]
        radii += [2.5, 2.5]
    pts += [G1, _PC, terminus, m1_end]
    radii += [genu_r, 3.0, 3.0]
    return np.array(pts), radii


def p2_course(p1p2: np.ndarray, scale: float = 1.0) -> tuple[np.ndarray, list[float]]:
    """The P2's control points after the P1/P2 junction (knee, end) and the knee's fillet
    radius: the phantom's course from ``p1p2``, lengthened by ``scale``."""
    knee = p1p2 + scale * (_P2_KNEE - _PJ)
    end = p1p2 + scale * (_P2_END - _PJ)
    return np.array([knee, end]), [6.0 * scale]


def pca_curve(p1p2: np.ndarray, p2_scale: float = 1.0) -> FilletCurve:
    """P1 + P2 from the basilar tip (the origin) through ``p1p2``.

    Raises
    ------
    InvalidAnatomyError
        When the fillets do not fit their legs.
    """
    p2_pts, p2_r = p2_course(p1p2, p2_scale)
    try:
        return FilletCurve(np.vstack([np.zeros(3), p1p2, p2_pts]), [3.0, *p2_r])
    except ValueError as exc:
        raise InvalidAnatomyError(f"PCA: {exc}") from None


def _side(ica_pts: np.ndarray, ica_corner_r: list[float], terminus: np.ndarray,
          p1p2: np.ndarray, a1_end: Callable[[np.ndarray], np.ndarray], r: SideRadii,
          p2_scale: float = 1.0
          ) -> tuple[list[Vessel], list[Junction], dict[str, np.ndarray], dict[str, float]]:
    """One side (built at x < 0): vessels, junctions, landmarks and arc lengths (mm).

    ica_pts, ica_corner_r : from :func:`_ica_polyline`; terminus : (3,) its corner there
    p1p2 : (3,) P1/P2 junction; a1_end : A1/A2 junction from where the A1 leaves the ICA
    (the curve point nearest the terminus corner), both (3,) mm
    p2_scale : the P2's course lengthened by this factor (:func:`p2_course`)

    Raises
    ------
    InvalidAnatomyError
        When fillets overlap or the anterior choroidal would leave past the terminus.
    """
    try:
        ica_curve = FilletCurve(ica_pts, ica_corner_r)
    except ValueError as exc:
        raise InvalidAnatomyError(f"ICA: {exc}") from None
    s_O, s_PC, s_TE = (ica_curve.nearest_s(q) for q in (_O, _PC, terminus))
    L = ica_curve.length
    s_ach = s_PC + ACHA_PAST_PCOM_MM
    if s_ach > s_TE - 1.0:
        raise InvalidAnatomyError("the anterior choroidal would leave past the ICA terminus")
    ica = Vessel("ica", ica_curve, [(0.0, r.ica_cavernous), (s_O, r.ica_cavernous),
                                    (s_TE, r.ica_terminus), (s_TE + 3.0, r.m1), (L, r.m1)],
                 start="port", end="port")
    pc_on = ica_curve.point(s_PC)
    te_on = ica_curve.point(s_TE)
    o_on = ica_curve.point(s_O)

    p_curve = pca_curve(p1p2, p2_scale)  # P1 + P2 from the basilar tip
    s_PJ = p_curve.nearest_s(p1p2)
    pca = Vessel("pca", p_curve, [(0.0, r.p1), (s_PJ - 1.0, r.p1), (s_PJ + 1.0, r.p2),
                                  (p_curve.length, r.p2)], start="inside", end="port")
    pj_on = p_curve.point(s_PJ)
    pcom_curve = FilletCurve(np.array([pc_on, pj_on]), [])
    pcomv = Vessel("pcom", pcom_curve, [(0.0, r.pcom), (pcom_curve.length, r.pcom)],
                   start="inside", end="inside")

    # A1 + A2 from the terminus
    AJ = a1_end(te_on)
    a_curve = FilletCurve(np.array([te_on, AJ, AJ + 11.0 * _unit([-0.25, 0.45, 0.86])]),
                          [1.5])
    s_AJ = a_curve.nearest_s(AJ)
    aca = Vessel("aca", a_curve, [(0.0, r.a1), (a_curve.length, r.a1)], start="inside",
                 end="port")
    aj_on = a_curve.point(s_AJ)

    oph_curve = FilletCurve(np.array([o_on, o_on + 9.0 * _unit([0.15, 1.0, 0.45])]), [])
    oph = Vessel("ophthalmic", oph_curve, [(0.0, r.ophthalmic),
                                           (oph_curve.length, r.ophthalmic)])
    ach_on = ica_curve.point(s_ach)
    ach_curve = FilletCurve(np.array([ach_on, ach_on + 7.0 * _unit([-0.5, -1.0, 0.2])]), [])
    ach = Vessel("acha", ach_curve, [(0.0, r.acha), (ach_curve.length, r.acha)])

    vessels = [ica, pca, pcomv, aca, oph, ach]
    junctions = [
        Junction("ophthalmic-origin", o_on, float(ica.radius(s_O))),
        Junction("pcom-origin", pc_on, float(ica.radius(s_PC))),
        Junction("acha-origin", ach_on, float(ica.radius(s_ach))),
        Junction("ica-terminus", te_on, float(ica.radius(s_TE))),
        Junction("p1-p2", pj_on, r.p2),
        Junction("a1-a2", aj_on, r.a1),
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
    arcs = {"p1_length_mm": float(s_PJ), "p2_length_mm": float(p_curve.length - s_PJ),
            "pcom_origin_to_terminus_mm": float(s_TE - s_PC)}
    return vessels, junctions, landmarks, arcs


def _left_side(siphon: str, genu_radius_mm: float | None, pcom: str) -> tuple[
        list[Vessel], list[Junction], dict[str, np.ndarray]]:
    genu_r, pitch_deg, s_offset = _siphon_preset(siphon)
    if genu_radius_mm is not None:
        genu_r = float(genu_radius_mm)
    pts, corner_r = _ica_polyline(genu_r, pitch_deg, s_offset, _TE, _M1, **_SIPHON_LEGS)
    vessels, junctions, landmarks, _ = _side(pts, corner_r, _TE, _PJ, lambda _te: _AJ,
                                             _phantom_radii(pcom))
    return vessels, junctions, landmarks


def _mirror(p: np.ndarray) -> np.ndarray:
    return np.asarray(p, dtype=float) * np.array([-1.0, 1.0, 1.0])


def _mirrored_vessel(v: Vessel) -> Vessel:
    curve = _refillet(v.curve, _mirror(v.curve.control_points))
    return Vessel(v.name + "-r", curve, list(v.radius_knots), v.start, v.end)


def _refillet(curve: FilletCurve, pts: np.ndarray) -> FilletCurve:
    # same corner radii as the original (mirroring keeps lengths and angles)
    corner_r = []
    arcs = iter(pc for pc in curve.pieces if pc.kind == "arc")
    cp = curve.control_points
    for i in range(1, len(cp) - 1):
        a, b = _unit(cp[i] - cp[i - 1]), _unit(cp[i + 1] - cp[i])
        corner_r.append(next(arcs).radius if np.arccos(np.clip(a @ b, -1, 1)) > 1e-9 else 0.0)
    return FilletCurve(pts, corner_r)


def _both_sides(left: tuple[list[Vessel], list[Junction], dict[str, np.ndarray]],
                right: tuple[list[Vessel], list[Junction], dict[str, np.ndarray]],
                basilar_origin: np.ndarray, basilar_radius_mm: float, acom_radius_mm: float
                ) -> tuple[list[Vessel], list[Junction], dict[str, np.ndarray],
                           list[tuple[np.ndarray, float]]]:
    """Both sides (each built at x < 0; the right one is mirrored), the basilar from
    ``basilar_origin`` (3,) mm to the tip at the origin and the ACoA between the A1/A2
    junctions: vessels, junctions, landmarks and balls of a :class:`Layout`."""
    (lv, lj, lm), (rv, rj, rm) = left, right
    junctions = list(lj) + [Junction(j.name + "-r", _mirror(j.position), j.radius) for j in rj]
    landmarks = dict(lm)
    landmarks.update({k + "-r": _mirror(p) for k, p in rm.items()})
    bas_curve = FilletCurve(np.array([basilar_origin, np.zeros(3)]), [])
    basilar = Vessel("basilar", bas_curve, [(0.0, basilar_radius_mm),
                                            (bas_curve.length, basilar_radius_mm)],
                     start="port", end="inside")
    aj_l = next(j for j in lj if j.name == "a1-a2").position
    aj_r = _mirror(next(j for j in rj if j.name == "a1-a2").position)
    acom_curve = FilletCurve(np.array([aj_l, aj_r]), [])
    acom = Vessel("acom", acom_curve, [(0.0, acom_radius_mm),
                                       (acom_curve.length, acom_radius_mm)],
                  start="inside", end="inside")
    # the basilar tip: a sphere a little wider than the basilar, where both P1s leave
    tip_ball = (np.zeros(3), 1.1 * basilar_radius_mm)
    junctions.append(Junction("basilar-tip", np.zeros(3), tip_ball[1]))
    landmarks["basilar"] = np.array(basilar_origin, dtype=float)  # a copy, not a constant
    landmarks["acom"] = acom_curve.point(0.5 * acom_curve.length)
    vessels = list(lv) + [_mirrored_vessel(v) for v in rv] + [basilar, acom]
    return vessels, junctions, landmarks, [tip_ball]


def cow_layout(siphon: str = "U", genu_radius_mm: float | None = None,
               pcom: str = "normal") -> Layout:
    """The Circle of Willis phantom's geometry, both sides.

    Parameters
    ----------
    siphon : "U" (default, the most common shape), "V", "C" or "S": the carotid siphon
    genu_radius_mm : anterior genu bend radius (default per siphon type, 4 mm for U)
    pcom : "normal" (PComm 1.4 mm diameter), "hypoplastic" (< 1 mm) or "fetal"
        (PComm larger than P1)

    Vessels: ``ica`` (petrous, cavernous and supraclinoid ICA continuing into M1),
    ``pca`` (P1 + P2), ``pcom``, ``aca`` (A1 + A2), ``ophthalmic``, ``acha`` (anterior
    choroidal), their ``-r`` mirror images, ``basilar`` and ``acom``.
    """
    if siphon not in SIPHON_TYPES:
        raise ValueError(f"siphon = {siphon!r}; allowed: {', '.join(SIPHON_TYPES)}")
    if pcom not in PCOM_VARIANTS:
        raise ValueError(f"pcom = {pcom!r}; allowed: {', '.join(PCOM_VARIANTS)}")
    side = _left_side(siphon, genu_radius_mm, pcom)
    vessels, junctions, landmarks, balls = _both_sides(side, side, _VB, _BASILAR_RADIUS_MM,
                                                       _ACOM_RADIUS_MM)
    return Layout(vessels, junctions, landmarks, balls,
                  {"siphon": siphon, "genu_radius_mm": genu_radius_mm, "pcom": pcom})

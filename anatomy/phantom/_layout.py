"""The parametric Circle of Willis region: vessel curves, radii, junctions, landmarks.

Frame: RAS (+x to the patient's right, +y anterior, +z superior), mm, origin at the
basilar tip. The left side (x < 0) is built and mirrored for the right. The layout is a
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


def _left_side(siphon: str, genu_radius_mm: float | None, pcom: str) -> tuple[
        list[Vessel], list[Junction], dict[str, np.ndarray]]:
    genu_r, pitch_deg, s_offset = _siphon_preset(siphon)
    if genu_radius_mm is not None:
        genu_r = float(genu_radius_mm)
    T = np.zeros(3)
    PJ = np.array([-5.5, 0.8, 4.3])  # P1/P2 junction, where the PComm joins
    O = np.array([-10.0, 16.5, 0.5])  # ophthalmic origin
    PC = np.array([-11.0, 12.0, 7.0])  # PComm origin on the ICA
    TE = np.array([-14.0, 13.5, 13.0])  # ICA terminus
    AJ = np.array([-1.25, 18.5, 15.0])  # A1/A2 junction (ACoA end)
    M1 = np.array([-29.2, 11.9, 17.8])  # M1 end

    # the siphon, built proximally from the ophthalmic origin ("turtle" legs)
    d = _unit(O - PC)  # going proximally from O: anterior and down
    h = _unit([0.0, -np.cos(np.radians(pitch_deg)), -np.sin(np.radians(pitch_deg))])
    phi_genu = np.arccos(np.clip(d @ h, -1, 1))
    G1 = O + genu_r * np.tan(phi_genu / 2.0) * d  # genu corner: its arc ends exactly at O
    G2 = G1 + 20.0 * h  # horizontal cavernous segment, to the posterior bend
    v = _unit([0.0, -0.2, -1.0])
    G3 = G2 + 10.0 * v  # posterior vertical (C4 ascending) segment
    ph = _unit([-0.6, -0.7, -0.1])
    G4 = G3 + 20.0 * ph  # petrous horizontal segment, to the petrous genu
    pv = _rotate_towards(ph, np.array([0.0, 0.0, -1.0]), np.radians(75.0))
    P0 = G4 + 14.0 * pv  # petrous vertical segment to the carotid canal (the port)
    ica_pts = [P0, G4, G3, G2]
    ica_r = [5.0, 4.0, 4.0]
    if s_offset:
        # S type: the horizontal segment climbs and drops back onto its line 9 mm before
        # the genu, so that the genu (and its arc ending at O) is unchanged
        up = np.array([0.0, 0.0, s_offset])
        ica_pts += [G1 + 14.0 * h + up, G1 + 9.0 * h]
        ica_r += [2.5, 2.5]
    ica_pts += [G1, PC, TE, M1]
    ica_r += [genu_r, 3.0, 3.0]
    ica_curve = FilletCurve(np.array(ica_pts), ica_r)
    s_O = ica_curve.nearest_s(O)
    s_PC = ica_curve.nearest_s(PC)
    s_TE = ica_curve.nearest_s(TE)
    L = ica_curve.length
    ica = Vessel("ica", ica_curve, [(0.0, 2.45), (s_O, 2.45), (s_TE, 1.8),
                                    (s_TE + 3.0, 1.5), (L, 1.5)], start="port", end="port")
    pc_on = ica_curve.point(s_PC)
    te_on = ica_curve.point(s_TE)
    o_on = ica_curve.point(s_O)

    # P1 + P2 from the basilar tip
    p_curve = FilletCurve(np.array([T, PJ, [-12.0, -5.0, 5.5], [-16.0, -14.0, 6.0]]),
                          [3.0, 6.0])
    s_PJ = p_curve.nearest_s(PJ)
    pcom_r, p1_r = {"normal": (0.7, 1.0), "hypoplastic": (0.4, 1.0),
                    "fetal": (1.05, 0.7)}[pcom]
    pca = Vessel("pca", p_curve, [(0.0, p1_r), (s_PJ - 1.0, p1_r), (s_PJ + 1.0, 1.15),
                                  (p_curve.length, 1.15)], start="inside", end="port")
    pj_on = p_curve.point(s_PJ)
    pcom_curve = FilletCurve(np.array([pc_on, pj_on]), [])
    pcomv = Vessel("pcom", pcom_curve, [(0.0, pcom_r), (pcom_curve.length, pcom_r)],
                   start="inside", end="inside")

    # A1 + A2 from the terminus
    a2_dir = _unit([-0.25, 0.45, 0.86])
    a_curve = FilletCurve(np.array([te_on, AJ, AJ + 11.0 * a2_dir]), [1.5])
    s_AJ = a_curve.nearest_s(AJ)
    aca = Vessel("aca", a_curve, [(0.0, 1.0), (a_curve.length, 1.0)], start="inside",
                 end="port")
    aj_on = a_curve.point(s_AJ)

    oph_curve = FilletCurve(np.array([o_on, o_on + 9.0 * _unit([0.15, 1.0, 0.45])]), [])
    oph = Vessel("ophthalmic", oph_curve, [(0.0, 0.7), (oph_curve.length, 0.7)])
    s_ach = s_PC + 2.4
    ach_on = ica_curve.point(s_ach)
    ach_curve = FilletCurve(np.array([ach_on, ach_on + 7.0 * _unit([-0.5, -1.0, 0.2])]), [])
    ach = Vessel("acha", ach_curve, [(0.0, 0.45), (ach_curve.length, 0.45)])

    vessels = [ica, pca, pcomv, aca, oph, ach]
    junctions = [
        Junction("ophthalmic-origin", o_on, float(ica.radius(s_O))),
        Junction("pcom-origin", pc_on, float(ica.radius(s_PC))),
        Junction("acha-origin", ach_on, float(ica.radius(s_ach))),
        Junction("ica-terminus", te_on, float(ica.radius(s_TE))),
        Junction("p1-p2", pj_on, 1.15),
        Junction("a1-a2", aj_on, 1.0),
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
    left, junc, marks = _left_side(siphon, genu_radius_mm, pcom)
    right = [_mirrored_vessel(v) for v in left]
    junctions = list(junc) + [Junction(j.name + "-r", _mirror(j.position), j.radius)
                              for j in junc]
    landmarks = dict(marks)
    landmarks.update({k + "-r": _mirror(p) for k, p in marks.items()})
    VB = np.array([0.0, -8.0, -27.0])
    bas_curve = FilletCurve(np.array([VB, np.zeros(3)]), [])
    basilar = Vessel("basilar", bas_curve, [(0.0, 1.6), (bas_curve.length, 1.6)],
                     start="port", end="inside")
    aj_l = next(j for j in junc if j.name == "a1-a2").position
    acom_curve = FilletCurve(np.array([aj_l, _mirror(aj_l)]), [])
    acom = Vessel("acom", acom_curve, [(0.0, 0.6), (acom_curve.length, 0.6)],
                  start="inside", end="inside")
    # the basilar tip: a sphere a little wider than the basilar, where P1 and P1 leave
    tip_ball = (np.zeros(3), 1.1 * 1.6)
    junctions.append(Junction("basilar-tip", np.zeros(3), tip_ball[1]))
    landmarks["basilar"] = VB
    landmarks["acom"] = acom_curve.point(0.5 * acom_curve.length)
    return Layout(left + right + [basilar, acom], junctions, landmarks, [tip_ball],
                  {"siphon": siphon, "genu_radius_mm": genu_radius_mm, "pcom": pcom})

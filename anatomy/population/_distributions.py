"""The distributions a virtual patient's parameters are drawn from, with their sources.

Every parameter is drawn from the distribution in :data:`SIDE_PARAMETERS` (one draw per
side, left and right independent) or :data:`SHARED_PARAMETERS` (one per patient). Three
kinds:

- ``truncnorm(mean, sd, low, high)``: published mean +- SD, truncated to [low, high]
  (mean +- 2 SD unless a tighter physical bound applies);
- ``triangular(low, mode, high)``: published "mean (range)": mode at the mean, support
  the published range;
- ``categorical``: published frequencies (or, where none were found, a stated design
  choice).

Diameters are drawn in the order of :data:`SIDE_PARAMETERS` with the anatomical bounds
of :data:`DIAMETER_BOUNDS`: a vessel is never wider than the one it leaves or joins (the
ICA terminus no wider than the cavernous ICA, the M1 no wider than the terminus, a
normal PComm no wider than the P1 or the P2 it joins); each such diameter is drawn from
its own distribution truncated further at the bound (conditional truncation), which
makes them positively correlated. A fetal PComm is exempt (it is wider than its P1 by
definition and feeds the P2).

Lengths and diameters in mm, angles in degrees (this table is for people); the layout
converts to radians. Parameters the literature does not give are marked "design
choice" with the reason; :data:`WEAK_SOURCES` flags those whose source is a summary or
unconfirmed. Geometric checks of derived quantities (P1 length, ACoA length) and of the
mesh's topology reject a draw, which is then redrawn from the next state of the same
generator (:func:`anatomy.population.sample_patient`); the accepted population is
therefore the stated distributions conditioned on a valid anatomy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import stats

SIPHON_FREQUENCIES = {"U": 0.357, "V": 0.307, "C": 0.272, "S": 0.064}
# not in the collected sources: a design choice, so that every variant is represented
PCOM_FREQUENCIES = {"normal": 0.65, "hypoplastic": 0.20, "fetal": 0.15}


@dataclass(frozen=True)
class Distribution:
    """One parameter's distribution.

    kind : "truncnorm" (args mean, sd), "triangular" (args low, mode, high), "uniform"
        (args low, high)
    low, high : support (the range every draw lies in)
    unit : "mm", "deg" or "" ; source : where the numbers come from
    """

    name: str
    kind: str
    args: tuple[float, ...]
    low: float
    high: float
    unit: str
    source: str

    def draw(self, rng: np.random.Generator, high: float | None = None) -> float:
        """One value in [low, high] (``high``: a tighter upper bound, for a truncated
        normal or a uniform, e.g. a diameter no wider than its parent's)."""
        hi = self.high if high is None else min(self.high, float(high))
        if hi < self.low:
            raise ValueError(f"{self.name}: upper bound {hi:g} below the support's low end "
                             f"{self.low:g}")
        if self.kind == "truncnorm":
            mean, sd = self.args
            a, b = (self.low - mean) / sd, (hi - mean) / sd
            return float(stats.truncnorm.rvs(a, b, loc=mean, scale=sd, random_state=rng))
        if self.kind == "triangular":
            if hi < self.high:
                raise ValueError(f"{self.name}: a triangular draw takes no tighter bound")
            return float(rng.triangular(*self.args))
        if self.kind == "uniform":
            return float(rng.uniform(self.args[0], min(self.args[1], hi)))
        raise ValueError(f"unknown distribution kind {self.kind!r}")

    def describe(self) -> str:
        """One line for the report: the distribution and its support."""
        a = self.args
        if self.kind == "truncnorm":
            d = f"N({a[0]:g}, {a[1]:g}^2) truncated to [{self.low:g}, {self.high:g}]"
        elif self.kind == "triangular":
            d = f"triangular({a[0]:g}, mode {a[1]:g}, {a[2]:g})"
        else:
            d = f"uniform({a[0]:g}, {a[1]:g})"
        return f"{d} {self.unit}".strip()


def _tn(name: str, mean: float, sd: float, unit: str, source: str, low: float | None = None,
        high: float | None = None) -> Distribution:
    lo = mean - 2 * sd if low is None else low
    hi = mean + 2 * sd if high is None else high
    return Distribution(name, "truncnorm", (mean, sd), lo, hi, unit, source)


def _tri(name: str, lo: float, mode: float, hi: float, unit: str, source: str) -> Distribution:
    return Distribution(name, "triangular", (lo, mode, hi), lo, hi, unit, source)


def _uni(name: str, lo: float, hi: float, unit: str, source: str) -> Distribution:
    return Distribution(name, "uniform", (lo, hi), lo, hi, unit, source)


_ZHOU = "Zhou 2015, doi 10.3969/j.issn.2095-4344.2015.15.015"
_KESH = "Keshelava, Neuroanatomy 2009;8:46 (cadaver)"

# per side: (left, right) where the source gives sides separately, else one for both
SIDE_PARAMETERS: dict[str, tuple[Distribution, Distribution]] = {}


def _side(d_left: Distribution, d_right: Distribution | None = None) -> None:
    SIDE_PARAMETERS[d_left.name] = (d_left, d_right or d_left)


_side(_tn("genu_radius_factor", 1.0, 0.15, "", "design choice: x the siphon type's preset "
          "genu radius (U 4.0, V 2.8, C 5.0, S 4.0 mm); Chueh AJNR 2009;30:1159 mean "
          "curvature 0.34/mm implies about 2.9 mm", 0.7, 1.3))
_side(_uni("s_offset_mm", 2.0, 4.0, "mm", "design choice: height of the S-type climb of "
           "the horizontal cavernous segment (phantom 3 mm)"))
_side(_tn("cavernous_horizontal_mm", 20.0, 2.3, "mm", "cavernous ICA 35.9 +- 4.6 mm "
          "(Mathew & Lakshmi, IJCAP; half its SD on the horizontal piece)", 16.0, 24.0))
_side(_tri("petrous_horizontal_mm", 18.0, 20.0, 22.0, "mm", _KESH))
_side(_tri("petrous_vertical_mm", 10.0, 12.0, 15.0, "mm", _KESH))
_side(_tri("petrous_genu_deg", 95.0, 105.0, 110.0, "deg", _KESH))
_side(_tn("ica_bend_at_pcom_deg", 48.1, 13.7, "deg", "alpha_ICA@PCOM, healthy controls "
          "(JNIS, 3DRA)"))
_side(_tri("c7_length_mm", 5.0, 7.0, 9.0, "mm", "C7 about 7 mm (AChA 2.4 distal to the "
           "PComm, 4.7 before the bifurcation; neurosurgerywiki, Uz 2005); range a design "
           "choice"))
_side(_tn("mca_takeoff_deg", 43.7, 9.4, "deg", "Phi_MCA at the ICA terminus (summary on "
          "lifeboat.com; primary paper not confirmed)"))
_side(_tn("aca_takeoff_deg", 100.0, 10.7, "deg", "Phi_ACA = Phi_MCA+ACA 143.7 - Phi_MCA "
          "43.7, SD 10.7 of the sum (summary on lifeboat.com; primary paper not "
          "confirmed)"))
_side(_tn("m1_length_mm", 15.7, 1.3, "mm", "Umansky, J Neurosurg 1984 (left)"),
      _tn("m1_length_mm", 15.0, 1.1, "mm", "Umansky, J Neurosurg 1984 (right)"))
_side(_tri("a1_length_mm", 13.4, 15.3, 19.0, "mm", "Lee & Rhee, JKNS"))
_side(_tri("p2_length_mm", 11.0, 20.1, 26.0, "mm", "P2 20.1 (11-26) mm, Uz, Neurosurg Rev "
           "2019;42:155"))
_side(_tn("pcom_length_mm", 12.5, 1.7, "mm", "Pedroza, Neurosurgery 1987;20:228 (left)"),
      _tn("pcom_length_mm", 12.7, 3.2, "mm", "Pedroza, Neurosurgery 1987;20:228 (right)",
          8.0, 19.1))
_side(_tn("ica_cavernous_diameter_mm", 4.92, 0.63, "mm", "siphon lumen, " + _ZHOU))
_side(_tn("ica_terminus_diameter_mm", 3.6, 0.4, "mm", "Rai, JNIS 2013;5:371; <= the "
          "cavernous ICA"))
_side(_tn("m1_diameter_mm", 3.1, 0.4, "mm", "Rai, JNIS 2013;5:371; <= the ICA terminus"))
_side(_tri("a1_diameter_mm", 1.45, 1.9, 2.5, "mm", "Lee & Rhee, JKNS"))
_side(_tn("p1_diameter_mm", 1.80, 0.58, "mm", "Vitosevic, Turk Neurosurg 2019 (left)",
          1.2, 2.96),
      _tn("p1_diameter_mm", 1.87, 0.54, "mm", "Vitosevic, Turk Neurosurg 2019 (right)",
          1.2, 2.95))
_side(_tri("p2_diameter_mm", 1.3, 2.32, 3.1, "mm", "Uz, Neurosurg Rev 2019;42:155"))
# after the P1 and P2: a normal PComm is no wider than either (DIAMETER_BOUNDS)
_side(_tn("pcom_diameter_normal_mm", 1.45, 0.5, "mm", "Dzierzanowski, Folia Morphol 2014 "
          "(1.40 +- 0.49 ICA end, 1.49 +- 0.51 P1 end); >= 1 mm (else hypoplastic), "
          "<= P1 and P2", 1.0,
          2.45))
_side(_uni("pcom_diameter_hypoplastic_mm", 0.7, 1.0, "mm", "hypoplastic: < 1 mm "
           "(definition); >= 0.7 mm a design choice so that a 0.64 mm wire fits"))
_side(_tn("pcom_diameter_fetal_mm", 1.87, 0.54, "mm", "fetal: PComm >= P1, drawn like a "
          "P1 (Vitosevic, Turk Neurosurg 2019)", 1.3, 2.95))
_side(_uni("fetal_p1_fraction", 0.5, 0.95, "", "fetal: P1 diameter / PComm diameter "
           "(design choice, < 1 by definition)"))
_side(_tn("ophthalmic_diameter_mm", 1.38, 0.24, "mm", "Baz, Exp Ther Med 2021 "
          "(10.3892/etm.2021.11035)"))
_side(_tri("acha_diameter_mm", 0.7, 0.94, 1.2, "mm", "Uz, Folia Morphol 2005;64:269"))
SHARED_PARAMETERS: dict[str, Distribution] = {d.name: d for d in (
    _tn("basilar_length_mm", 27.3, 5.7, "mm", "Rai, JNIS 2013;5:597"),
    _tn("basilar_diameter_mm", 3.1, 0.5, "mm", "Rai, JNIS 2013;5:597 (distal)"),
    _tri("acom_span_mm", 1.0, 1.73, 3.4, "mm", "ACoA length 1.73 (1.0-3.4) mm, Lee & Rhee, "
         "JKNS: the left-right distance of the A1/A2 junctions"),
    _tri("acom_diameter_mm", 0.70, 1.1, 1.45, "mm", "Lee & Rhee, JKNS"),
)}

# a diameter drawn no wider than these (drawn before it): name -> its bounding vessels
DIAMETER_BOUNDS: dict[str, tuple[str, ...]] = {
    "ica_terminus_diameter_mm": ("ica_cavernous_diameter_mm",),
    "m1_diameter_mm": ("ica_terminus_diameter_mm",),
    "pcom_diameter_normal_mm": ("p1_diameter_mm", "p2_diameter_mm"),
}

# derived quantities a draw must satisfy (else it is redrawn): name -> (low, high, source)
DERIVED_RANGES: dict[str, tuple[float, float, str]] = {
    "p1_length_mm": (3.0, 12.0, "P1 6.8 (3-12) mm, Uz 2019"),
    "acom_length_mm": (1.0, 6.0, "ACoA 1.73 (1.0-3.4) mm (Lee & Rhee), widened to 6 mm for "
                       "left-right asymmetry of the A1s"),
}

# parameters whose source is weak (a summary, an unconfirmed primary paper) or absent
# (a design choice): name -> what is wrong with it; docs/cohort.md lists them
WEAK_SOURCES: dict[str, str] = {
    "pcom_variant": "design choice: no frequencies in the collected sources",
    "genu_radius_factor": "design choice (only a mean curvature is published)",
    "s_offset_mm": "design choice",
    "cavernous_horizontal_mm": "weak: half the SD of the whole cavernous length, a design "
                               "choice",
    "ica_bend_at_pcom_deg": "weak: a JNIS 3DRA study whose title was not confirmed",
    "c7_length_mm": "weak: neurosurgerywiki (primary unverified); range a design choice",
    "mca_takeoff_deg": "weak: a summary page (lifeboat.com), primary paper not confirmed",
    "aca_takeoff_deg": "weak: a summary page (lifeboat.com), primary paper not confirmed",
    "pcom_diameter_hypoplastic_mm": "design choice below the 1 mm definition",
    "fetal_p1_fraction": "design choice",
    "pcom_diameter_fetal_mm": "design choice: a fetal PComm drawn like a P1",
    "acom_length_mm": "design choice: the published range widened for A1 asymmetry",
}


def draw_categorical(freqs: dict[str, float], rng: np.random.Generator) -> str:
    """One key of ``freqs`` with probability proportional to its value."""
    keys = list(freqs)
    p = np.array([freqs[k] for k in keys], dtype=float)
    return keys[int(rng.choice(len(keys), p=p / p.sum()))]


def distribution_table() -> list[dict[str, str]]:
    """Rows (parameter, applies to, distribution, source, evidence) for the report and the
    docs."""
    rows = [{"parameter": "siphon", "applies": "per side",
             "distribution": "categorical " + ", ".join(f"{k} {v:.3f}" for k, v in
                                                        SIPHON_FREQUENCIES.items()),
             "source": _ZHOU + " (CTA, n = 70)"},
            {"parameter": "pcom_variant", "applies": "per side",
             "distribution": "categorical " + ", ".join(f"{k} {v:.2f}" for k, v in
                                                        PCOM_FREQUENCIES.items()),
             "source": "design choice (no frequencies in the collected sources)"}]
    for r in rows:
        r["evidence"] = _evidence(r["parameter"])
    for name, (left, right) in SIDE_PARAMETERS.items():
        if left == right:
            rows.append({"parameter": name, "applies": "per side",
                         "distribution": left.describe(), "source": left.source,
                         "evidence": _evidence(name)})
        else:
            for side, d in (("left", left), ("right", right)):
                rows.append({"parameter": name, "applies": side,
                             "distribution": d.describe(), "source": d.source,
                             "evidence": _evidence(name)})
    for d in SHARED_PARAMETERS.values():
        rows.append({"parameter": d.name, "applies": "per patient",
                     "distribution": d.describe(), "source": d.source,
                     "evidence": _evidence(d.name)})
    for name, (lo, hi, src) in DERIVED_RANGES.items():
        rows.append({"parameter": name, "applies": "derived (checked)",
                     "distribution": f"accepted in [{lo:g}, {hi:g}]", "source": src,
                     "evidence": _evidence(name)})
    return rows


def _evidence(name: str) -> str:
    """"published", or what is weak about the parameter's source."""
    extra = DIAMETER_BOUNDS.get(name)
    bound = f"; drawn <= {' and '.join(extra)}" if extra else ""
    return WEAK_SOURCES.get(name, "published") + bound

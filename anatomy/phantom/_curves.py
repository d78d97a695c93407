"""Exact centerline curves: polylines whose corners are rounded by circular arcs.

A curve of straight pieces and arcs is C1-continuous, its curvature is known in closed
form (0 or 1/R), and its point at any arc length is exact: a ground truth to test
centerline extraction against.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class _Piece:
    kind: str  # "line" or "arc"
    length: float
    start: np.ndarray  # line: start point; arc: centre
    a: np.ndarray  # line: unit direction; arc: unit tangent at the arc's start
    n: np.ndarray  # arc: unit vector from the start point towards the centre
    radius: float = 0.0


class FilletCurve:
    """A polyline through ``points`` with corner ``i`` rounded by an arc of radius ``radii[i]``.

    Parameters
    ----------
    points : (k, 3) float, mm, control points; the curve starts at the first and ends at
        the last, and is tangent to every leg
    radii : (k - 2,) float, mm, fillet radius at each interior corner (0 = sharp)

    Raises
    ------
    ValueError
        When two fillets on one leg overlap (a radius too large for the leg).
    """

    def __init__(self, points: np.ndarray, radii: np.ndarray | list[float]) -> None:
        p = np.asarray(points, dtype=float)
        r = np.asarray(radii, dtype=float)
        if len(p) < 2 or len(r) != max(len(p) - 2, 0):
            raise ValueError("FilletCurve needs k >= 2 points and k - 2 corner radii")
        legs = np.diff(p, axis=0)
        leg_len = np.linalg.norm(legs, axis=1)
        dirs = legs / leg_len[:, None]
        cut = np.zeros((len(legs), 2))  # length taken by the fillet at each leg end
        arcs = []
        for i in range(1, len(p) - 1):
            a, b = dirs[i - 1], dirs[i]
            phi = float(np.arccos(np.clip(a @ b, -1.0, 1.0)))
            if phi < 1e-9 or r[i - 1] <= 0:
                arcs.append(None)
                continue
            t = r[i - 1] * np.tan(phi / 2.0)
            cut[i - 1, 1] = t
            cut[i, 0] = t
            n = b - (a @ b) * a
            n /= np.linalg.norm(n)
            start = p[i] - t * a
            arcs.append(_Piece("arc", r[i - 1] * phi, start + r[i - 1] * n, a, n, r[i - 1]))
        if np.any(cut.sum(axis=1) > leg_len + 1e-9):
            bad = int(np.argmax(cut.sum(axis=1) - leg_len))
            raise ValueError(f"fillets overlap on leg {bad} (length {leg_len[bad]:.2f} mm)")
        pieces = []
        for i in range(len(legs)):
            s0 = p[i] + cut[i, 0] * dirs[i]
            length = leg_len[i] - cut[i].sum()
            if length > 1e-12:
                pieces.append(_Piece("line", float(length), s0, dirs[i], np.zeros(3)))
            if i < len(arcs) and arcs[i] is not None:
                pieces.append(arcs[i])
        self.pieces = pieces
        self._cum = np.concatenate([[0.0], np.cumsum([pc.length for pc in pieces])])
        self.control_points = p

    @property
    def length(self) -> float:
        return float(self._cum[-1])

    def _locate(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        s = np.clip(np.asarray(s, dtype=float), 0.0, self.length)
        k = np.clip(np.searchsorted(self._cum, s, side="right") - 1, 0, len(self.pieces) - 1)
        return k, s - self._cum[k]

    def _arrays(self) -> tuple[np.ndarray, ...]:
        """Per-piece arrays (is_arc, start, a, n, radius) for vectorized evaluation."""
        if not hasattr(self, "_arr"):
            pcs = self.pieces
            self._arr = (np.array([pc.kind == "arc" for pc in pcs]),
                         np.array([pc.start for pc in pcs]), np.array([pc.a for pc in pcs]),
                         np.array([pc.n for pc in pcs]),
                         np.array([pc.radius if pc.kind == "arc" else 1.0 for pc in pcs]))
        return self._arr

    def point(self, s: np.ndarray | float) -> np.ndarray:
        """Point(s) at arc length ``s`` (mm): (3,) or (m, 3)."""
        ss = np.atleast_1d(s)
        k, u = self._locate(ss)
        arc, start, a, n, r = (x[k] for x in self._arrays())
        th = (u / r)[:, None]
        rr = r[:, None]
        out = np.where(arc[:, None], start + rr * (-n * np.cos(th) + a * np.sin(th)),
                       start + u[:, None] * a)
        return out[0] if np.ndim(s) == 0 else out

    def tangent(self, s: np.ndarray | float) -> np.ndarray:
        """Unit tangent(s) at arc length ``s``."""
        ss = np.atleast_1d(s)
        k, u = self._locate(ss)
        arc, _start, a, n, r = (x[k] for x in self._arrays())
        th = (u / r)[:, None]
        out = np.where(arc[:, None], n * np.sin(th) + a * np.cos(th), a)
        return out[0] if np.ndim(s) == 0 else out

    def curvature(self, s: np.ndarray | float) -> np.ndarray:
        """Curvature 1/mm at arc length ``s`` (0 on straight pieces)."""
        ss = np.atleast_1d(s)
        k, _ = self._locate(ss)
        out = np.array([0.0 if self.pieces[kk].kind == "line" else 1.0 / self.pieces[kk].radius
                        for kk in k])
        return out[0] if np.ndim(s) == 0 else out

    def nearest_s(self, point: np.ndarray, step: float = 0.01) -> float:
        """Arc length of the curve point nearest to ``point`` (to ``step`` mm, refined)."""
        q = np.asarray(point, dtype=float)
        s = np.linspace(0.0, self.length, max(int(self.length / step), 2) + 1)
        d = np.linalg.norm(self.point(s) - q, axis=1)
        best = float(s[int(np.argmin(d))])
        # refine: move along the tangent to the foot of the perpendicular (exact on lines,
        # quadratically convergent on arcs)
        for _ in range(8):
            best = float(np.clip(best + (q - self.point(best)) @ self.tangent(best), 0.0,
                                 self.length))
        return best

"""A vessel wall of convex ring pieces around centerline branches (for a rigid-body engine).

Each branch's lumen (a tube of the branch's radius around its centerline) is walled by
boxes: ``sectors`` pieces around the circumference, one ring every ``length_mm`` along the
centerline, ``thickness_mm`` thick, their inner faces tangent to the lumen (so the lumen is
a polygon whose inscribed circle is the tube: its corners lie ``r (1 / cos(pi / sectors) -
1)`` outside it, 0.013 mm for r = 1.5 mm and 24 sectors). Pieces that would reach into
another branch's lumen (at a junction) are cut down and dropped, so branches stay open into
each other. Pure numpy (and scipy's k-d tree): no engine needed to build or check the
pieces. Units: mm.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# a piece is kept if no sample of it is deeper than this inside another lumen (mm)
DROP_TOLERANCE_MM = 0.05
_OVERLAP_MM = 0.1


@dataclass(frozen=True)
class WallPieces:
    """Boxes walling the lumen.

    Attributes
    ----------
    centers : (p, 3) float, mm, box centres
    rotations : (p, 3, 3) float, box axes as columns: radial (outwards), around, along
    half_sizes : (p, 3) float, mm, half extents along those axes
    dropped : how many pieces (or parts of pieces) were dropped at junctions
    """

    centers: np.ndarray
    rotations: np.ndarray
    half_sizes: np.ndarray
    dropped: int

    def __len__(self) -> int:
        return len(self.centers)

    def sample_points(self, per_axis: int = 3) -> np.ndarray:
        """(p, per_axis**3, 3) points spread over each box (corners included), mm."""
        g = np.linspace(-1.0, 1.0, per_axis)
        unit = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
        local = unit[None, :, :] * self.half_sizes[:, None, :]
        return self.centers[:, None, :] + np.einsum("pij,pkj->pki", self.rotations, local)


def _resample(points: np.ndarray, radii: np.ndarray, step: float
              ) -> tuple[np.ndarray, np.ndarray]:
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))]
    n = max(int(np.ceil(s[-1] / step - 1e-9)), 1)
    si = np.linspace(0.0, s[-1], n + 1)
    pts = np.stack([np.interp(si, s, points[:, k]) for k in range(3)], axis=1)
    return pts, np.interp(si, s, radii)


def _transported_normals(tangents: np.ndarray) -> np.ndarray:
    """A first normal at each tangent, parallel-transported from the first (m, 3)."""
    t0 = tangents[0]
    a = np.eye(3)[int(np.argmin(np.abs(t0)))]
    n = a - (a @ t0) * t0
    n /= np.linalg.norm(n)
    out = [n]
    for t_prev, t in zip(tangents[:-1], tangents[1:], strict=True):
        n = n - (n @ t) * t
        norm = np.linalg.norm(n)
        n = n / norm if norm > 1e-12 else np.cross(t, np.cross(n, t_prev))
        out.append(n / np.linalg.norm(n))
    return np.asarray(out)


def lumen_depth(points: np.ndarray, lines: list[tuple[np.ndarray, np.ndarray]],
                sample_mm: float = 0.05) -> np.ndarray:
    """How deep ``points`` (..., 3) mm are inside the union of tubes ``lines``.

    Each line is (centers (m, 3), radii (m,)); its tube is the union of the spheres
    centred along it (resampled every ``sample_mm``, which the exact swept tube exceeds by
    at most ``r - sqrt(r^2 - sample_mm^2 / 4)``, 0.0002 mm for r = 1.5). Returns (...,)
    mm, positive inside: ``max_i r_i - |x - c_i|``.
    """
    from scipy.spatial import cKDTree  # noqa: PLC0415

    p = np.asarray(points, dtype=float)
    flat = p.reshape(-1, 3)
    c, r = zip(*(_resample(np.asarray(ci, float), np.asarray(ri, float), sample_mm)
                 for ci, ri in lines), strict=True)
    centers, radii = np.vstack(c), np.concatenate(r)
    tree = cKDTree(centers)
    # the best sphere is among those within (nearest distance + radius spread)
    d0, _ = tree.query(flat)
    spread = float(radii.max() - radii.min())
    best = np.full(len(flat), -np.inf)
    if spread < 1e-12:
        best = radii[0] - d0
    else:
        for i, near in enumerate(tree.query_ball_point(flat, d0 + spread + 1e-9)):
            best[i] = np.max(radii[near] - np.linalg.norm(centers[near] - flat[i], axis=1))
    return best.reshape(p.shape[:-1])


def ring_pieces(lines: list[tuple[np.ndarray, np.ndarray]], sectors: int = 12,
                length_mm: float = 1.0, thickness_mm: float = 1.0,
                drop_tolerance_mm: float = DROP_TOLERANCE_MM,
                min_piece_mm: float = 0.125) -> WallPieces:
    """Ring pieces walling the tubes ``lines`` (list of (centers (m, 3) mm, radii (m,) mm)).

    Every piece is a box: its inner face is tangent to the tube at its sector's middle
    angle, it is long enough along the centerline to meet its neighbours on the outer
    side of a bend (plus a 0.1 mm overlap) and wide enough to meet them around the
    circumference at its outer face. A piece with a sample point more than
    ``drop_tolerance_mm`` inside any tube (its own included, which only happens where a
    tube bends tighter than its radius plus the wall) is cut in eight, recursively, and
    the parts still reaching into a lumen once smaller than ``min_piece_mm`` (along and
    around) are dropped: junctions stay open, with holes in the wall no larger than that.
    """
    centers, rots, halves = [], [], []
    angles = 2.0 * np.pi * (np.arange(sectors) + 0.5) / sectors
    half_angle = np.pi / sectors
    for c_in, r_in in lines:
        pts, radii = _resample(np.asarray(c_in, float), np.asarray(r_in, float), length_mm)
        seg = np.diff(pts, axis=0)
        seg_len = np.linalg.norm(seg, axis=1)
        t = seg / seg_len[:, None]
        n1 = _transported_normals(t)
        n2 = np.cross(t, n1)
        mid = 0.5 * (pts[:-1] + pts[1:])
        r_mid = 0.5 * (radii[:-1] + radii[1:])
        for a in angles:
            u = np.cos(a) * n1 + np.sin(a) * n2
            w = np.cross(t, u)
            # along-length need: the arc on the outer side of a bend, from the neighbours' u
            u_prev = np.vstack([u[:1], 0.5 * (u[:-1] + u[1:])])
            u_next = np.vstack([0.5 * (u[:-1] + u[1:]), u[-1:]])
            need = []
            for off in (0.0, thickness_mm):
                p0 = pts[:-1] + (radii[:-1, None] + off) * u_prev
                p1 = pts[1:] + (radii[1:, None] + off) * u_next
                need.append(np.abs(np.einsum("ij,ij->i", p1 - p0, t)))
            half_len = 0.5 * np.maximum(np.maximum(*need), seg_len) + _OVERLAP_MM
            half_w = (r_mid + thickness_mm) * np.tan(half_angle) + _OVERLAP_MM
            centers.append(mid + (r_mid + 0.5 * thickness_mm)[:, None] * u)
            rots.append(np.stack([u, w, t], axis=2))
            halves.append(np.stack([np.full(len(mid), 0.5 * thickness_mm), half_w, half_len],
                                   axis=1))
    pieces = WallPieces(np.vstack(centers), np.vstack(rots), np.vstack(halves), 0)
    return _clear_of_lumens(pieces, lines, drop_tolerance_mm, min_piece_mm)


def _split(p: WallPieces) -> WallPieces:
    """Every box cut in two along each axis (8 children per box)."""
    signs = np.array([[a, b, c] for a in (-1, 1) for b in (-1, 1) for c in (-1, 1)], float)
    half = np.repeat(0.5 * p.half_sizes, 8, axis=0)
    rots = np.repeat(p.rotations, 8, axis=0)
    offs = np.tile(signs, (len(p), 1)) * half
    centers = np.repeat(p.centers, 8, axis=0) + np.einsum("pij,pj->pi", rots, offs)
    return WallPieces(centers, rots, half, 0)


def _clear_of_lumens(pieces: WallPieces, lines: list[tuple[np.ndarray, np.ndarray]],
                     tolerance: float, min_piece_mm: float) -> WallPieces:
    """Keep the pieces clear of every lumen; split the others until they are or until
    they are smaller than ``min_piece_mm`` (then drop them)."""
    kept: list[WallPieces] = []
    dropped = 0
    todo = pieces
    while len(todo):
        depths = lumen_depth(todo.sample_points(4), lines)
        depth = depths.max(axis=1)
        ok = depth <= tolerance
        kept.append(WallPieces(todo.centers[ok], todo.rotations[ok], todo.half_sizes[ok], 0))
        bad = ~ok
        # a piece wholly inside a lumen, or one already small, is dropped
        small = (2.0 * todo.half_sizes[:, 1:].max(axis=1) <= min_piece_mm + 1e-9) \
            | (depths.min(axis=1) > tolerance)
        drop = bad & small
        dropped += int(drop.sum())
        again = bad & ~small
        todo = _split(WallPieces(todo.centers[again], todo.rotations[again],
                                 todo.half_sizes[again], 0)) if again.any() else \
            WallPieces(np.zeros((0, 3)), np.zeros((0, 3, 3)), np.zeros((0, 3)), 0)
    return WallPieces(np.vstack([k.centers for k in kept]),
                      np.vstack([k.rotations for k in kept]),
                      np.vstack([k.half_sizes for k in kept]), dropped)

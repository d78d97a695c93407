"""The bent part's actual bends and rolls, fitted to every camera frame so far.

Unknowns: the bend of each pinch group ``g`` (rad; flat prior, so that the fit is the
likelihood the wire estimate needs) and the material-frame roll ``psi_s`` of every bent
segment (rad; prior ``N(phi_s, sigma_r^2)`` around the commanded roll). A frame taken
after j segments sees, in the lab frame, ``Rz(-psi_j) D_j(psi, g)``: the chain of
segments j..1 turned by the nozzle's actual roll. A common roll offset of all psi is
invisible to the camera (the nozzle's own error); the roll prior fixes that gauge.

Maximum a posteriori by Levenberg-Marquardt with forward-difference Jacobians (a
handful of parameters and residuals: microseconds per evaluation, batched), warm
started from the previous cycle's fit. The Gauss-Newton covariance of ``g`` is what
the wire estimate uses as the measurement covariance.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._chain import chain_with_orientation, rot_z
from ._measurement import MODE_AXES, Measurement

_FD_STEP = 1e-6


@dataclass(frozen=True)
class FitResult:
    """MAP estimate of the bent part.

    Attributes
    ----------
    group_bends_rad : (G,) float, rad
    rolls_rad : (j,) float, rad, material-frame rolls of segments 1..j
    bends_rad : (j,) float, rad, total bend of each segment (sum of its groups)
    group_cov : (G, G) float, rad^2, covariance of ``group_bends_rad``
    distal_mm : (j+1, 3) float, mm, the bent part in the straight wire's frame, row 0
        the bend point, last row the tip
    rms_residual : float, RMS of the normalised camera residuals (1 = as expected)
    iterations : int
    """

    group_bends_rad: np.ndarray
    rolls_rad: np.ndarray
    bends_rad: np.ndarray
    group_cov: np.ndarray
    distal_mm: np.ndarray
    rms_residual: float
    iterations: int


def _segment_bends(x_groups: np.ndarray, group_segments: np.ndarray, n_groups: int,
                   n_segments: int) -> np.ndarray:
    """(P, G) group bends -> (P, j) segment bends using the first ``n_groups`` groups."""
    out = np.zeros((x_groups.shape[0], n_segments))
    for gi in range(n_groups):
        s = int(group_segments[gi])
        if s < n_segments:
            out[:, s] += x_groups[:, gi]
    return out


def fit_bent_part(measurements: list[tuple[Measurement, int]], group_segments: np.ndarray,
                  commanded_rolls_rad: np.ndarray, feeds_mm: np.ndarray, *,
                  roll_sigma_rad: float, x0: np.ndarray | None = None,
                  max_iterations: int = 30) -> FitResult:
    """Fit group bends and segment rolls to the camera frames.

    Parameters
    ----------
    measurements : list of (Measurement, groups applied when it was taken)
    group_segments : (G,) int, segment index (0 = segment 1) of each pinch group
    commanded_rolls_rad : (j,) float, rad, commanded rolls of the bent segments
    feeds_mm : (j,) float, mm, their lengths
    roll_sigma_rad : float, rad, prior sd of each actual roll around its command
    x0 : (G + j,) float, optional, start (default: groups at 0.1 rad, commanded rolls)
    max_iterations : int

    Returns
    -------
    FitResult
    """
    gseg = np.asarray(group_segments, dtype=int)
    n_g = gseg.size
    phi = np.asarray(commanded_rolls_rad, dtype=float)
    j = phi.size
    feeds = np.asarray(feeds_mm, dtype=float)
    dim = n_g + j
    x = np.concatenate([np.full(n_g, 0.1), phi]) if x0 is None else np.array(x0, dtype=float)
    sig_r = max(float(roll_sigma_rad), 1e-6)

    def residuals(xb: np.ndarray) -> np.ndarray:
        parts = []
        for meas, n_applied in measurements:
            jt = meas.segments_bent
            bends = _segment_bends(xb[:, :n_g], gseg, n_applied, jt)
            rolls = xb[:, n_g:n_g + jt]
            pts, _ = chain_with_orientation(rolls, bends, feeds[:jt])
            lab = np.einsum("bij,bkj->bki", rot_z(-rolls[:, jt - 1]), pts[:, 1:])
            pred = lab[..., list(MODE_AXES[meas.mode])]
            parts.append(((pred - meas.points_mm[None]) / meas.sigma_mm).reshape(xb.shape[0], -1))
        parts.append((xb[:, n_g:] - phi[None]) / sig_r)
        return np.concatenate(parts, axis=1)

    def jacobian(xv: np.ndarray, r0: np.ndarray) -> np.ndarray:
        batch = np.repeat(xv[None], dim, axis=0) + _FD_STEP * np.eye(dim)
        return ((residuals(batch) - r0[None]) / _FD_STEP).T

    r = residuals(x[None])[0]
    cost = float(r @ r)
    lam = 1e-3
    iterations = 0
    jac = jacobian(x, r)
    for _ in range(max_iterations):
        iterations += 1
        a = jac.T @ jac
        grad = jac.T @ r
        step = np.linalg.solve(a + lam * np.diag(np.diag(a)) + 1e-12 * np.eye(dim), -grad)
        trial = x + step
        r_new = residuals(trial[None])[0]
        c_new = float(r_new @ r_new)
        if c_new < cost:
            x, r, cost = trial, r_new, c_new
            lam = max(lam / 3, 1e-9)
            jac = jacobian(x, r)
            if np.max(np.abs(step)) < 1e-9:
                break
        else:
            lam *= 5
            if lam > 1e8:
                break
    a = jac.T @ jac
    cov = np.linalg.pinv(a + 1e-12 * np.eye(dim))
    rolls = x[n_g:]
    bends = _segment_bends(x[None, :n_g], gseg, n_g, j)[0]
    distal, _ = chain_with_orientation(rolls[None], bends[None], feeds[:j])
    n_cam = r.size - j
    rms = float(np.sqrt(np.mean(r[:n_cam] ** 2))) if n_cam > 0 else 0.0
    return FitResult(x[:n_g].copy(), rolls.copy(), bends, cov[:n_g, :n_g], distal[0], rms,
                     iterations)

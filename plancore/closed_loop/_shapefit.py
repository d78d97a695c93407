"""The bent part's actual bends and rolls, fitted to every camera frame so far.

Unknowns: the bend of each pinch group ``g`` (rad; flat prior, so that the fit is the
likelihood the wire estimate needs) and the material-frame roll ``psi_u`` of every bent
unit (rad; prior ``N(phi_u, sigma_r^2)`` around the commanded roll). A *unit* is one
roll of the nozzle followed by pinches: a segment's own roll and pinches, or a trim
(pinches at a light level after a roll of their own on the same segment), which acts as
a segment of zero length just proximal to its segment (it bends at the same joint, after
the segment's own pinches). A frame taken after u units sees, in the lab frame,
``Rz(-psi_u) D_u(psi, g)``: the chain of units u..1 turned by the nozzle's actual roll.
A common roll offset of all psi is invisible to the camera (the nozzle's own error); the
roll prior fixes that gauge.

Maximum a posteriori by Levenberg-Marquardt with forward-difference Jacobians (a
handful of parameters and residuals: microseconds per evaluation, batched), warm
started from the previous cycle's fit. The Gauss-Newton covariance of ``g`` is what
the wire estimate uses as the measurement covariance.

The fit also tests the camera's **scale**: the segment lengths are known (the stage
fed them), so a camera whose mm are off (a mis-calibrated mm per pixel) sees a wire of
the wrong length. With the measurement model ``meas = s * pred(x) + noise`` the score
step at ``s = 1`` gives the scale error ``s - 1 = -(j' P r) / (j' P j)`` with standard
deviation ``(j' P j)^(-1/2)``, where ``j = pred / sigma`` is the residuals' derivative in
``s`` and ``P`` projects out what the bends and rolls can absorb (the columns of the
fit's Jacobian): the generalised least-squares estimate of a common scale of every
frame so far, to first order.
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
    rolls_rad : (u,) float, rad, material-frame rolls of units 1..u (u = j without trims)
    bends_rad : (u,) float, rad, total bend of each unit (sum of its groups)
    group_cov : (G, G) float, rad^2, covariance of ``group_bends_rad``
    distal_mm : (j+1, 3) float, mm, the bent part in the straight wire's frame, row 0
        the bend point, then the j joints (a trim adds none), last row the tip
    rms_residual : float, RMS of the normalised camera residuals (1 = as expected)
    iterations : int
    scale_error : float, estimated scale of the frames minus 1 (0.05: they read 5 % long)
    scale_sd : float, its standard deviation (inf when the frames cannot tell)
    param_cov : (G+u, G+u) float, covariance of all fitted parameters (group bends, then
        unit rolls; rad^2), or None
    """

    group_bends_rad: np.ndarray
    rolls_rad: np.ndarray
    bends_rad: np.ndarray
    group_cov: np.ndarray
    distal_mm: np.ndarray
    rms_residual: float
    iterations: int
    scale_error: float = 0.0
    scale_sd: float = float("inf")
    param_cov: np.ndarray | None = None


def _unit_bends(x_groups: np.ndarray, group_units: np.ndarray, n_groups: int,
                n_units: int) -> np.ndarray:
    """(P, G) group bends -> (P, u) unit bends using the first ``n_groups`` groups."""
    out = np.zeros((x_groups.shape[0], n_units))
    for gi in range(n_groups):
        s = int(group_units[gi])
        if s < n_units:
            out[:, s] += x_groups[:, gi]
    return out


def _joint_rows(joint_units: np.ndarray) -> np.ndarray:
    """Rows of the chain's points (bend point first) that are joints, tip last."""
    u = joint_units.size
    # row r (1..u) of the chain is the distal end of unit u - r
    return np.array([0] + [r for r in range(1, u + 1) if joint_units[u - r]], dtype=int)


def fit_bent_part(measurements: list[tuple[Measurement, int] | tuple[Measurement, int, int]],
                  group_units: np.ndarray,
                  commanded_rolls_rad: np.ndarray, feeds_mm: np.ndarray, *,
                  roll_sigma_rad: float, x0: np.ndarray | None = None,
                  max_iterations: int = 30,
                  joint_units: np.ndarray | None = None) -> FitResult:
    """Fit group bends and unit rolls to the camera frames.

    Parameters
    ----------
    measurements : list of (Measurement, groups applied when it was taken[, units
        applied then]); without the third entry, units = the frame's segments (no trims)
    group_units : (G,) int, unit index (0 = segment 1) of each pinch group
    commanded_rolls_rad : (u,) float, rad, commanded rolls of the bent units
    feeds_mm : (u,) float, mm, their lengths (0 for a trim)
    roll_sigma_rad : float, rad, prior sd of each actual roll around its command
    x0 : (G + u,) float, optional, start (default: groups at 0.1 rad, commanded rolls)
    max_iterations : int
    joint_units : (u,) bool, optional, units that end at a joint (a segment's own unit;
        False for a trim); default all

    Returns
    -------
    FitResult
    """
    gseg = np.asarray(group_units, dtype=int)
    n_g = gseg.size
    phi = np.asarray(commanded_rolls_rad, dtype=float)
    j = phi.size
    feeds = np.asarray(feeds_mm, dtype=float)
    joints = (np.ones(j, dtype=bool) if joint_units is None
              else np.asarray(joint_units, dtype=bool))
    frames = [(m[0], int(m[1]), int(m[2]) if len(m) > 2 else m[0].segments_bent)
              for m in measurements]
    rows = {ut: _joint_rows(joints[:ut])[1:] for ut in {f[2] for f in frames}}
    dim = n_g + j
    x = np.concatenate([np.full(n_g, 0.1), phi]) if x0 is None else np.array(x0, dtype=float)
    sig_r = max(float(roll_sigma_rad), 1e-6)

    def residuals(xb: np.ndarray) -> np.ndarray:
        parts = []
        for meas, n_applied, ut in frames:
            bends = _unit_bends(xb[:, :n_g], gseg, n_applied, ut)
            rolls = xb[:, n_g:n_g + ut]
            pts, _ = chain_with_orientation(rolls, bends, feeds[:ut])
            lab = np.einsum("bij,bkj->bki", rot_z(-rolls[:, ut - 1]), pts[:, rows[ut]])
            pred = lab[..., list(MODE_AXES[meas.mode])]
            parts.append(((pred - meas.points_mm[None]) / meas.sigma_mm).reshape(xb.shape[0], -1))
        parts.append((xb[:, n_g:] - phi[None]) / sig_r)
        return np.concatenate(parts, axis=1)
    def jacobian(xv: np.ndarray, r0: np.ndarray) -> np.ndarray:
        batch = np.repeat(xv[None], dim, axis=0) + _FD_STEP * np.eye(dim)
        return ((residuals(batch) - r0[None]) / _FD_STEP).T

    measured = np.concatenate([m[0].points_mm.ravel() for m in frames]) if frames else np.zeros(0)
    sigmas = np.concatenate([np.full(m[0].points_mm.size, m[0].sigma_mm) for m in frames]
                            ) if frames else np.zeros(0)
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
    bends = _unit_bends(x[None, :n_g], gseg, n_g, j)[0]
    distal = distal_from_params(x[None], gseg, feeds[:j], joints)
    n_cam = r.size - j
    rms = float(np.sqrt(np.mean(r[:n_cam] ** 2))) if n_cam > 0 else 0.0
    scale, scale_sd = _scale_test(r, jac, cov, n_cam, measured, sigmas)
    return FitResult(x[:n_g].copy(), rolls.copy(), bends, cov[:n_g, :n_g], distal[0], rms,
                     iterations, scale, scale_sd, cov)


def distal_from_params(params: np.ndarray, group_units: np.ndarray, feeds_mm: np.ndarray,
                       joint_units: np.ndarray) -> np.ndarray:
    """The bent part for B parameter vectors (group bends, then unit rolls; rad).

    Returns (B, j+1, 3) float, mm: row 0 the bend point, then the joints, tip last, in
    the straight wire's frame (:attr:`FitResult.distal_mm` for each row of ``params``).
    """
    gseg = np.asarray(group_units, dtype=int)
    n_g = gseg.size
    x = np.atleast_2d(np.asarray(params, dtype=float))
    u = x.shape[1] - n_g
    bends = _unit_bends(x[:, :n_g], gseg, n_g, u)
    pts, _ = chain_with_orientation(x[:, n_g:], bends, np.asarray(feeds_mm, dtype=float)[:u])
    return pts[:, _joint_rows(np.asarray(joint_units, dtype=bool))]


def _scale_test(r: np.ndarray, jac: np.ndarray, cov: np.ndarray, n_cam: int,
                measured: np.ndarray, sigmas: np.ndarray) -> tuple[float, float]:
    """Score estimate of a common scale error of the frames and its sd (module docstring)."""
    if n_cam == 0:
        return 0.0, float("inf")
    # prediction per camera row: r = (pred - meas) / sigma
    j_s = np.zeros(r.size)
    j_s[:n_cam] = (r[:n_cam] * sigmas + measured) / sigmas
    p_js = j_s - jac @ (cov @ (jac.T @ j_s))
    info = float(j_s @ p_js)
    if not info > 1e-12:
        return 0.0, float("inf")
    return float(-(p_js @ r) / info), float(1.0 / np.sqrt(info))

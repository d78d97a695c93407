"""The paper's error measure: planar, in the camera plane, at the n joints.

The planar shapes of Table I bend about x at phi in {0, pi}, so they lie in the y-z plane
of the base frame; the photographs see that plane. The error at joint k is
``e_k = || P (p_meas_k - p_pred_k) ||`` with ``P`` the projection that removes the
component along the camera's line of sight (default x), base left out (it coincides by
construction: both shapes are in the same base frame, which is the paper's "aligned to a
common base frame").
"""

from __future__ import annotations

import numpy as np

from .._errors import InvalidValueError, check_points, check_vector
from ..metrics import ShapeErrors

#: the camera's line of sight in the base frame: it looks along x onto the y-z plane
CAMERA_NORMAL = np.array([1.0, 0.0, 0.0])


def _unit(normal: np.ndarray | None) -> np.ndarray:
    nrm = CAMERA_NORMAL if normal is None else check_vector("camera normal", normal, 3)
    size = float(np.linalg.norm(nrm))
    if size == 0:
        raise InvalidValueError("camera normal: must not be the zero vector")
    return nrm / size


def joint_errors(predicted: np.ndarray, measured: np.ndarray,
                 normal: np.ndarray | None = None) -> np.ndarray:
    """Camera-plane errors at the joints, batched.

    Parameters
    ----------
    predicted : (..., n+1, 3) float, mm, base first (broadcasts against ``measured``)
    measured : (..., n+1, 3) float, mm, base first, same base frame
    normal : (3,) float, optional, the line of sight (default x)

    Returns
    -------
    (..., n) float, mm: e at p_n .. p_1, ordered base to tip (tip last).
    """
    nrm = _unit(normal)
    diff = np.asarray(measured, dtype=float)[..., 1:, :] - np.asarray(predicted,
                                                                        dtype=float)[..., 1:, :]
    in_plane = diff - (diff @ nrm)[..., None] * nrm
    return np.linalg.norm(in_plane, axis=-1)


def camera_plane_errors(predicted: np.ndarray, measured: np.ndarray,
                        normal: np.ndarray | None = None) -> ShapeErrors:
    """The paper's e_k for one wire, with min, max, mean and RMS.

    Parameters
    ----------
    predicted : (n+1, 3) float, mm, base first
    measured : (n+1, 3) float, mm, base first, same base frame and joints (one per
        segment: a realised wire of the same command sequence)
    normal : (3,) float, optional, camera line of sight (default x: the y-z plane)

    Returns
    -------
    ShapeErrors with ``per_point`` ordered base to tip (k = n .. 1).
    """
    pred = check_points("predicted", predicted)
    meas = check_points("measured", measured)
    if pred.shape != meas.shape:
        raise InvalidValueError(f"measured: expected the predicted shape's {pred.shape} "
                                f"joints, got {meas.shape}")
    return ShapeErrors.from_per_point(joint_errors(pred, meas, normal))

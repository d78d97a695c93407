"""Frames that cannot be of this wire or this camera: the loop stops rather than act.

Checked before a frame is used (so before the next bend), each with its reason:

- **stated noise** (:func:`check_frame_noise`, before the frame is used at all): a frame
  states its ``sigma_mm``; the fit weighs it by that and the checks below are in units of
  it, so a frame stating 50 mm carries no information and passes every check. It must
  lie within ``sigma_range`` (x0.2-x5 by default) of the noise the loop was told the
  camera has, and below the wire's own ceiling: the movement one full pinch gives a
  joint one mean segment length past the bend point (``theta* x mean feed``, 0.25 mm on
  the paper's wire); a camera noisier than that cannot tell whether a pinch happened.
- **fit residual** (:func:`check_fit`): the shape fit's RMS normalised residual above
  ``max_fit_rms`` (wrong units, axes or segment order);
- **scale**: the segment lengths are known (the stage fed them), so the fit estimates a
  common scale of the frames (:mod:`._shapefit`); one off by more than ``max_scale_error``
  (2 %) and by more than ``scale_z`` (5) standard deviations is a mis-calibrated camera
  (mm per pixel). A 5 % error on 2 mm segments with 0.05 mm noise is flagged by the third
  frame;
- **mean bend**: over at least 3 full pinches outside ``plausible_bend_range`` x the
  calibration (a wire that slips, open jaws, a camera that does not see the wire).
"""

from __future__ import annotations

import math

import numpy as np

from .._errors import InvalidValueError
from ._measurement import Measurement
from ._shapefit import FitResult

STOP = ("; the job stops here with the wire held: check the wire, the jaws and the camera, "
        "then shape a new wire with --restart")


class ImplausibleMeasurementError(InvalidValueError):
    """The camera frames contradict the wire: the loop stops rather than act on them."""


def sigma_ceiling_mm(theta_rad: float, feeds_mm: np.ndarray) -> float:
    """The noisiest camera that can still see one pinch on this wire, mm.

    ``theta* x mean feed``: the movement of a joint one mean segment length past the bend
    point when the wire bends by one full pinch.
    """
    return float(theta_rad) * float(np.mean(feeds_mm))


def check_frame_noise(frame: Measurement, *, camera_sigma_mm: float | None,
                      sigma_range: tuple[float, float], ceiling_mm: float) -> None:
    """Refuse a frame whose stated noise is implausible for the camera or the wire.

    Raises :class:`ImplausibleMeasurementError` (nothing was used of the frame: fix the
    camera and take the frame again).
    """
    s = frame.sigma_mm
    again = ("; nothing of this frame was used and nothing was bent since: fix the camera's "
             "stated noise (or --camera-sigma if that is the camera's true noise), then "
             "delete or replace the frame and run the same command to continue")
    if camera_sigma_mm is not None:
        low, high = sigma_range[0] * camera_sigma_mm, sigma_range[1] * camera_sigma_mm
        if not low <= s <= high:
            raise ImplausibleMeasurementError(
                f"camera frame after segment {frame.segments_bent}: it states sigma_mm = "
                f"{s:g} mm, outside the plausible {low:g}-{high:g} mm for this camera "
                f"(x{sigma_range[0]:g}-x{sigma_range[1]:g} its {camera_sigma_mm:g} mm)"
                + again)
    if s > ceiling_mm:
        raise ImplausibleMeasurementError(
            f"camera frame after segment {frame.segments_bent}: it states sigma_mm = {s:g} "
            f"mm, more than one full pinch moves a joint of this wire ({ceiling_mm:.3g} mm): "
            "such a frame cannot tell whether a pinch happened" + again)


def check_fit(fit: FitResult, *, segment: int, max_fit_rms: float, max_scale_error: float,
              scale_z: float) -> None:
    """Stop on a fit that no wire of the planned segment lengths explains."""
    if fit.rms_residual > max_fit_rms:
        raise ImplausibleMeasurementError(
            f"camera frame after segment {segment}: it does not fit a wire of the planned "
            f"segment lengths (residual {fit.rms_residual:.1f} x the camera noise; units "
            f"mm? joints p_{segment} first, tip last? lab axes as in docs/closed_loop.md?)"
            + STOP)
    err, sd = fit.scale_error, fit.scale_sd
    if math.isfinite(sd) and abs(err) > max(scale_z * sd, max_scale_error):
        raise ImplausibleMeasurementError(
            f"camera frames up to segment {segment}: they read the wire "
            f"{100 * abs(err):.1f} +/- {100 * sd:.1f} % {'longer' if err > 0 else 'shorter'} "
            "than its known segment lengths (the stage fed them): the camera's scale (mm per "
            "pixel) is off; recalibrate it" + STOP)


def check_mean_bend(group_bends_rad: np.ndarray, group_counts: np.ndarray, *,
                    segment: int, prior_mean_rad: float,
                    bend_range: tuple[float, float]) -> None:
    """Stop when the full pinches so far (at least 3) bend implausibly on average."""
    pinches = int(np.sum(group_counts))
    if pinches < 3:
        return
    mean = float(np.sum(group_bends_rad)) / pinches
    low, high = bend_range
    if not low * prior_mean_rad <= mean <= high * prior_mean_rad:
        raise ImplausibleMeasurementError(
            f"camera frames after segment {segment}: the wire bent {math.degrees(mean):.2f} "
            f"deg per pinch on average over {pinches} pinches, where the calibration says "
            f"{math.degrees(prior_mean_rad):.2f} deg (plausible: {low:g}-{high:g} x): the "
            "wire slipped, the jaws did not close, or the camera does not see the wire"
            + STOP)

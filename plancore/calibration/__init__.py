"""Calibration of the bend per pinch: the chord equation, its uncertainty, servo curves."""

from ._chord import (
    ChordCalibration,
    calibrate_from_chord,
    calibrate_from_trials,
    polygon_chord,
    solve_chord,
)
from ._servo_curve import ServoCurve, fit_servo_curve

__all__ = [
    "ChordCalibration",
    "ServoCurve",
    "calibrate_from_chord",
    "calibrate_from_trials",
    "fit_servo_curve",
    "polygon_chord",
    "solve_chord",
]

"""Timing: where the camera is when. Arc length for constant speed, motion curves for eased speed.

u is the curve parameter in [0, 1], s the distance along the path (length units), t normalised time in
[0, 1], d = m(t) normalised distance. Without key times a frame at time t sits at s = m(t) · L, i.e. at
u = u(m(t) · L); with key times each interval between keys is eased on its own (see :mod:`.frames`).

Example::

    curve = make_curve([[0, 0, 0], [1, 0, 0], [1, 1, 0]], kind="catmull-rom")
    u = frame_parameters(curve, motion_curve("ease-in-out"), 5)   # (5,) curve parameter of each frame
    positions = curve(u)                                           # (5, 3)
"""

from flythrough.timing.arclength import ArcLength
from flythrough.timing.frames import frame_parameters, frame_times, parameters_at
from flythrough.timing.motion import (
    CSS_PRESETS,
    MOTION_CURVES,
    CubicBezier,
    KeyedMotion,
    MotionCurve,
    motion_curve,
    timing_curve,
)

__all__ = [
    "CSS_PRESETS",
    "MOTION_CURVES",
    "ArcLength",
    "CubicBezier",
    "KeyedMotion",
    "MotionCurve",
    "frame_parameters",
    "frame_times",
    "motion_curve",
    "parameters_at",
    "timing_curve",
]

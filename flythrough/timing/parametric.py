"""``timing = "parametric"``: the camera moves uniformly in the curve's parameter, not along its length.

The pacing of nerfstudio's viewer (its ``spline_t_from_t_sec``), of three.js ``Curve.getPoint`` and of most
animation tools: every channel is evaluated at the same spline parameter, so key i is passed at its key time
and in between the camera goes as fast as the spline's parameterisation makes it (faster on long segments,
slower where keys bunch up). Without key times the parameter is proportional to time. With key times
t_0 < ... < t_m it is the monotone cubic (PCHIP) through (t_i, u_i), u_i = i / S the key parameters, as the
viewer interpolates keyframe indices over its summed transition times; a loop is padded as the viewer pads it
(one key before the start at t_0 - (t_m - t_m-1), one after the end at t_m + (t_1 - t_0)), so the pace runs
on smoothly across the seam.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from flythrough.timing.motion import PARAMETRIC, Parametric

if TYPE_CHECKING:
    from scipy.interpolate import PchipInterpolator

__all__ = ["PARAMETRIC", "Parametric", "is_parametric", "parametric_parameters", "parametric_rate"]


def is_parametric(motion: object) -> bool:
    """Whether a motion curve is the parametric pacing."""
    return bool(getattr(motion, "parametric", False))


def _interpolator(key_u: np.ndarray, tau: np.ndarray, closed: bool) -> PchipInterpolator:
    from scipy.interpolate import PchipInterpolator  # here, not at the top: 0.5 s every spec check would pay

    if closed and len(tau) >= 3:
        tau = np.concatenate([[tau[0] - (tau[-1] - tau[-2])], tau, [tau[-1] + (tau[1] - tau[0])]])
        key_u = np.concatenate([[key_u[0] - (key_u[-1] - key_u[-2])], key_u, [key_u[-1] + (key_u[1] - key_u[0])]])
    return PchipInterpolator(tau, key_u)


def parametric_parameters(key_u: np.ndarray, tau: np.ndarray | None, t: np.ndarray, *, closed: bool) -> np.ndarray:
    """Curve parameters u (same shape as t) at normalised times t in [0, 1].

    key_u : (m,) the curve's key parameters; tau : (m,) the key times normalised to [0, 1], or None (u = t)
    """
    if tau is None:
        return np.clip(t, 0.0, 1.0)
    return np.clip(_interpolator(key_u, tau, closed)(t), key_u[0], key_u[-1])


def parametric_rate(key_u: np.ndarray, tau: np.ndarray | None, t: np.ndarray, *, closed: bool) -> np.ndarray:
    """du/dt (same shape as t) of :func:`parametric_parameters`, t normalised."""
    if tau is None:
        return np.ones_like(t)
    return _interpolator(key_u, tau, closed).derivative()(t)

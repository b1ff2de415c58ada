"""Frame parameters: which curve parameter u every frame of a shot sits at.

Without key times a frame at normalised time t sits at distance s = m(t) · L along the path (constant speed
for ``linear``). With key times the camera passes key i at ``key_times[i]``; between two keys the motion curve
eases that interval on its own: at local time f in [0, 1] of interval i the camera is at
s = s_i + m(f) · (s_{i+1} - s_i), so ``linear`` is constant speed within each interval (the speed changes at
the keys), ``ease-in-out`` stops at every key. Two equal consecutive keys are a hold: the position stays, and
u moves on linearly in time from one key parameter to the next, so channels sharing u (look-at, fov) still
move during the hold. ``timing = "parametric"`` moves uniformly in u instead (see :mod:`.parametric`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from flythrough.errors import TimingError
from flythrough.timing.arclength import ArcLength
from flythrough.timing.motion import MotionCurve, motion_curve, unit_interval
from flythrough.timing.parametric import is_parametric, parametric_parameters

Array = np.ndarray
#: Intervals shorter than this fraction of the path are holds.
HOLD_LENGTH = 1e-12


def frame_times(n_frames: int, *, closed: bool) -> Array:
    """Normalised time of every frame, (N,): k / (N - 1) for open paths, k / N for loops (no seam duplicate)."""
    if isinstance(n_frames, bool) or not isinstance(n_frames, int | np.integer) or n_frames < 1:
        raise TimingError(f"n_frames must be a positive integer, got {n_frames!r}")
    if n_frames == 1:
        return np.zeros(1)
    return np.arange(n_frames) / (n_frames if closed else n_frames - 1)


def frame_parameters(
    curve: object,
    m: MotionCurve | str,
    n_frames: int,
    closed: bool | None = None,
    key_times: Sequence[float] | Array | None = None,
) -> Array:
    """Curve parameter u of every frame, (N,), so the camera keeps the pace ``m`` sets.

    curve : a flythrough curve, or its :class:`ArcLength` (reuses the table)
    m : motion curve or its name (see :func:`~flythrough.timing.motion_curve`)
    closed : frame spacing of a loop (last frame one step before the first); None takes the curve's own
    key_times : (m,) seconds, strictly increasing, at which the camera passes each key of an interpolating
        curve (closed: one more, the return to key 0); the shot spans the first to the last
    """
    arc = curve if isinstance(curve, ArcLength) else ArcLength(curve)
    if closed is None:
        closed = bool(getattr(arc.curve, "closed", False))
    return parameters_at(arc, m, frame_times(n_frames, closed=bool(closed)), key_times=key_times)


def parameters_at(
    curve: object,
    m: MotionCurve | str,
    t: float | Array,
    *,
    key_times: Sequence[float] | Array | None = None,
) -> Array:
    """Curve parameter u at normalised times t (same shape as t), for channels that share one clock.

    Arguments as in :func:`frame_parameters`; t in [0, 1] spans the shot (first to last key time).
    """
    arc = curve if isinstance(curve, ArcLength) else ArcLength(curve)
    motion = m if isinstance(m, MotionCurve) else motion_curve(m)
    t = unit_interval(t, "t", "parameters_at")
    if is_parametric(motion):
        if key_times is None:
            return t[()]
        keys_u, _ = _keys(arc)
        tau = _normalised_key_times(key_times, len(keys_u))
        closed = bool(getattr(arc.curve, "closed", False))
        return parametric_parameters(keys_u, tau, t, closed=closed)[()]
    if key_times is None:
        return arc.u(motion(t) * arc.length)
    keys_u, keys_s = _keys(arc)
    tau = _normalised_key_times(key_times, len(keys_u))
    flat = t.ravel()
    i = np.clip(np.searchsorted(tau, flat, side="right") - 1, 0, len(tau) - 2)
    eased = motion((flat - tau[i]) / (tau[i + 1] - tau[i]))
    s = keys_s[i] + eased * (keys_s[i + 1] - keys_s[i])
    hold = keys_s[i + 1] - keys_s[i] <= HOLD_LENGTH * arc.length
    u = np.where(hold, keys_u[i] + eased * (keys_u[i + 1] - keys_u[i]), arc.u(np.minimum(s, arc.length)))
    return np.clip(u, keys_u[i], keys_u[i + 1]).reshape(t.shape)[()]


def _keys(arc: ArcLength) -> tuple[Array, Array]:
    """Key parameters and key arc lengths, or a TimingError for curves that do not pass their keys."""
    keys_u = getattr(arc.curve, "key_parameters", None)
    if keys_u is None:
        kind = getattr(arc.curve, "kind", type(arc.curve).__name__)
        raise TimingError(
            f"key_times need an interpolating curve (one that passes its keys); {kind!r} does not"
        )
    return np.asarray(keys_u, dtype=np.float64), np.asarray(arc.key_lengths)


def _normalised_key_times(key_times: Sequence[float] | Array, count: int) -> Array:
    """key_times scaled to [0, 1], or a TimingError naming the offending entry."""
    try:
        times = np.array(key_times, dtype=np.float64)
    except (TypeError, ValueError):
        raise TimingError(f"key_times must be numbers (seconds), got {key_times!r}") from None
    if times.ndim != 1 or len(times) != count:
        raise TimingError(
            f"key_times must give one time per key, {count} for this curve (a closed loop has one more, for"
            f" its return to key 0), got shape {times.shape}"
        )
    for i, time in enumerate(times):
        if not np.isfinite(time):
            raise TimingError(f"key_times[{i}] must be a finite number of seconds, got {time!r}")
        if i and time <= times[i - 1]:
            raise TimingError(
                f"key_times[{i}] = {time:g} s must come after key_times[{i - 1}] = {times[i - 1]:g} s"
            )
    return (times - times[0]) / (times[-1] - times[0])

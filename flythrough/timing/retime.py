"""Re-pacing under a turn-rate cap: a time warp that slows the camera where its view would turn too fast.

The original pacing maps normalised time t to normalised distance d = m(t), and the view turns at r(t) degrees
per second. A new clock tau with d tau / dt = w(t) = max(1 / c, r(t) / cap) turns the view at r / w <= cap
everywhere; elsewhere the camera runs up to c times its original speed, c chosen in [1, MAX_SPEEDUP] so the
shot keeps its duration. Where even c = MAX_SPEEDUP cannot pay for the slowing, the shot grows instead. w is
continuous and positive, so d(tau) = m(t(tau)) is monotone and C1 (as m is): the result is distance-time keys
for the PCHIP motion curve, sampled where r was.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flythrough.errors import TimingError

#: The most the camera speeds up elsewhere to keep the duration.
MAX_SPEEDUP = 2.0
#: The cap is aimed at with this headroom, for the interpolation between samples.
HEADROOM = 0.97


@dataclass(frozen=True)
class Paced:
    """Distance-time keys (K, 2) over [0, 1] x [0, 1], the new duration (seconds) and whether it grew."""

    keys: np.ndarray
    duration: float
    grew: bool


def capped_pacing(t: np.ndarray, d: np.ndarray, rate: np.ndarray, *, cap: float, duration: float) -> Paced | None:
    """The warp of the pacing (t, d = m(t)) sampled at (K,) increasing t in [0, 1] with turn rates (K,) deg/s.

    Returns None when the turn rate already stays within ``cap`` (deg/s) everywhere: nothing to re-pace.
    """
    if not cap > 0:
        raise TimingError(f"max_turn_rate must be a positive number of degrees per second, got {cap!r}")
    if (rate <= cap).all():
        return None
    target = HEADROOM * cap

    def seconds(speedup: float) -> np.ndarray:
        warp = np.maximum(1.0 / speedup, rate / target)
        steps = 0.5 * (warp[1:] + warp[:-1]) * np.diff(t) * duration
        return np.concatenate([[0.0], np.cumsum(steps)])

    speedup, grew = MAX_SPEEDUP, seconds(MAX_SPEEDUP)[-1] > duration
    if not grew:
        low, high = 1.0, MAX_SPEEDUP  # seconds() falls as the speed-up grows: bisect for the duration
        for _ in range(60):
            speedup = 0.5 * (low + high)
            low, high = (speedup, high) if seconds(speedup)[-1] > duration else (low, speedup)
        speedup = high
    clock = seconds(speedup)
    keys = np.column_stack([clock / clock[-1], d])
    keys[0], keys[-1] = (0.0, 0.0), (1.0, 1.0)
    return Paced(keys=keys, duration=float(clock[-1]) if grew else duration, grew=grew)

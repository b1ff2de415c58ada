"""How fast the view turns: the view direction's angular speed (deg/s) per frame, a cap, and re-pacing under it.

Position pacing says nothing about the view: on a short move past a near target the view whips round. The rate
at time t is the angle between the view directions at t - h and t + h over 2h (h = :data:`STEP` of the
duration, second-order one-sided at the ends): exact for a uniform pan, whose directions run along a great
circle at constant speed. ``[path] max_turn_rate`` caps it: frames above the cap are problems, judged by
``path.collisions`` like the scene checks; with ``[path] retime = true`` the shot is re-paced instead
(:mod:`flythrough.timing.retime`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flythrough.animation.camera import poses_at, shot_times
from flythrough.animation.runs import true_runs
from flythrough.errors import SpecError
from flythrough.limits import MAX_FRAMES
from flythrough.spec import Shot
from flythrough.timing import timing_curve
from flythrough.timing.retime import capped_pacing

#: Half-width of the central difference, as a fraction of the duration.
STEP = 1e-6
#: Samples of the turn rate over the shot for re-pacing (at least, and per frame).
RETIME_SAMPLES = 2001


@dataclass(frozen=True)
class TurnRate:
    """Turn rate of the view direction per frame, rate (N,) deg/s, and its maximum with time and frame."""

    rate: np.ndarray
    max: float
    time: float
    frame: int


def turn_rates(shot: Shot, time: np.ndarray) -> np.ndarray:
    """Turn rate (N,) in degrees per second of the view direction at the given seconds (increasing).

    Central differences of the angle inside the shot; at its ends the second-order one-sided form
    ``2 a(t, t + h) / h - a(t, t + 2h) / 2h``, so the first and last frames are as exact as the others.
    """
    time = np.asarray(time, dtype=np.float64)
    duration = shot.output.duration
    spacing = np.diff(time).min() if len(time) > 1 else duration
    h = min(STEP * duration, 0.2 * spacing)
    offsets = np.arange(-2, 3) * h
    samples = np.clip(time[:, None] + offsets[None, :], 0.0, duration)
    forward = -poses_at(shot, samples.ravel()).camera_to_world[:, :3, 2].reshape(len(time), 5, 3)

    def angle(i: int, j: int) -> np.ndarray:
        a, b = forward[:, i], forward[:, j]
        return np.arctan2(np.linalg.norm(np.cross(a, b), axis=1), np.einsum("ij,ij->i", a, b))

    central = angle(1, 3) / (2 * h)
    start = 2 * angle(2, 3) / h - angle(2, 4) / (2 * h)
    end = 2 * angle(1, 2) / h - angle(0, 2) / (2 * h)
    rate = np.where(time - h < 0.0, start, np.where(time + h > duration, end, central))
    return np.degrees(rate)


def frame_turn_rates(shot: Shot) -> TurnRate:
    """The turn rate at every frame, and where it peaks."""
    time = shot_times(shot)
    rate = turn_rates(shot, time)
    frame = int(np.argmax(rate))
    return TurnRate(rate=rate, max=float(rate[frame]), time=float(time[frame]), frame=frame)


def violations(shot: Shot, turning: TurnRate) -> list[str]:
    """One problem per run of frames turning faster than ``[path] max_turn_rate`` (none without a cap)."""
    cap = shot.path.max_turn_rate
    if cap is None:
        return []
    time = shot_times(shot)
    problems = []
    for start, stop in true_runs(turning.rate > cap):
        peak = float(turning.rate[start:stop].max())
        problems.append(f"path.max_turn_rate: the view turns at up to {peak:.4g} deg/s, above the cap of {cap:g}, "
                        f"from t = {time[start]:.3f} s to {time[stop - 1]:.3f} s (frames {start}-{stop - 1}); "
                        "slow the camera there, or set [path] retime = true")
    return problems


@dataclass(frozen=True)
class TurnReport:
    """The turn rate per frame and what it breaks, judged by ``path.collisions`` as the scene checks are:
    "error" makes the frames above ``max_turn_rate`` errors, "warn" warnings, "allow" silent."""

    rate: TurnRate
    errors: tuple[str, ...]
    warnings: tuple[str, ...]


def turn_report(shot: Shot, *, written: Shot | None = None) -> TurnReport:
    """The turn rates of ``shot`` (as flown, see :func:`paced`) and its problems; ``written`` (the shot as the
    spec gives it) adds a note when re-pacing changed it, and whether its duration was kept or grew."""
    rate = frame_turn_rates(shot)
    found = violations(shot, rate)
    policy = shot.path.collisions
    warnings = found if policy == "warn" else []
    if written is not None and shot is not written:
        grew = shot.output.duration != written.output.duration
        change = (f"the duration grew from {written.output.duration:.6g} s to {shot.output.duration:.6g} s "
                  f"({shot.output.frames} frames): the cap costs more than running up to 2x faster elsewhere saves"
                  if grew else f"the duration is kept ({shot.output.duration:.6g} s)")
        warnings = [f"path.retime: re-paced under max_turn_rate = {shot.path.max_turn_rate:g} deg/s; {change}",
                    *warnings]
    return TurnReport(rate=rate, errors=tuple(found if policy == "error" else ()), warnings=tuple(warnings))


def paced(shot: Shot) -> Shot:
    """The shot as it is flown: re-paced under ``max_turn_rate`` when ``[path] retime = true``, else itself."""
    path = shot.path
    if not path.retime:  # (the spec has checked that a retimed path has a cap, no key times and synced keys)
        return shot
    samples = max(RETIME_SAMPLES, 4 * shot.output.frames)
    t = np.linspace(0.0, 1.0, samples)
    d = timing_curve(path.timing if path.timing is not None else "constant")(t)
    result = capped_pacing(t, np.asarray(d, dtype=np.float64), turn_rates(shot, t * shot.output.duration),
                           cap=path.max_turn_rate, duration=shot.output.duration)
    if result is None:
        return shot
    frames = shot.output.frames
    if result.grew:
        exact = result.duration * shot.output.fps  # a derived size: the same limit as a written duration
        if not exact <= MAX_FRAMES:
            raise SpecError(shot.source, [
                f"path.retime: re-pacing under max_turn_rate = {path.max_turn_rate:g} deg/s would make the shot "
                f"{result.duration:.6g} s long ({exact:.6g} frames at {shot.output.fps:g} fps), more than the "
                f"{MAX_FRAMES} frames one shot may have; raise max_turn_rate or slow the camera where it turns"])
        frames = round(exact)
    output = shot.output.model_copy(update={"duration": result.duration, "frames": frames})
    keyed = path.model_copy(update={"timing": [tuple(pair) for pair in result.keys.tolist()]})
    return shot.model_copy(update={"path": keyed, "output": output})

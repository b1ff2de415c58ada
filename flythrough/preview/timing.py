"""``preview SPEC --timing``: how fast the camera and its look-at point move, and where the pace comes from.

Speeds are measured from the renderer's own poses (:func:`~flythrough.animation.camera.poses_at` sampled densely, and
:func:`~flythrough.animation.camera.shot_poses` per frame); the distance-time curve and the key marks come from the
camera's motion curve and the position's arc-length table. The raw speed of the uniform parameter (u = t, no
reparameterisation) is drawn for comparison: it is what a naive renderer would show.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from flythrough.animation.camera import key_pass_times, poses_at, shot_poses
from flythrough.animation.rig import Rig
from flythrough.preview.figure import DEFAULT_SIZE, new_figure
from flythrough.spec import Shot

#: Samples over the shot for the dense curves.
SAMPLES = 2001

_CAMERA = "#1f5fa8"
_LOOK = "#d1495b"
_RAW = "0.55"


@dataclass(frozen=True)
class TimingData:
    """What :func:`timing_figure` draws. Times in seconds, distances in scene units, speeds in units/s.

    time : (M,) dense times over the shot; mid_time : (M - 1,) their midpoints
    speed, look_speed : (M - 1,) camera and look-at speed between the dense samples (look_speed None when the
        view does not move on keys of its own)
    frame_time, frame_speed : (N - 1,) midpoints between frames and the speed from frame to frame
    raw_speed : (M,) speed with the uniform parameter u = t (no reparameterisation)
    distance : (M,) distance travelled along the position path, s = m(t) · L
    parameter : (M,) curve parameter u of the position at each time
    key_time, key_distance, key_parameter : (k,) when the camera passes each key, where and at which u
        (None for approximating families, which do not pass their keys); key_labels their numbers (a loop's
        last key is its return to key 0)
    look_message : why look_speed is None
    """

    duration: float
    length: float
    time: np.ndarray
    mid_time: np.ndarray
    speed: np.ndarray
    look_speed: np.ndarray | None
    frame_time: np.ndarray
    frame_speed: np.ndarray
    raw_speed: np.ndarray
    distance: np.ndarray
    parameter: np.ndarray
    key_time: np.ndarray | None
    key_distance: np.ndarray | None
    key_parameter: np.ndarray | None
    key_labels: tuple[str, ...]
    look_message: str | None
    timing: str


def timing_data(shot: Shot) -> TimingData:
    """The data of the timing preview, from the same rig, motion curve and arc length the renderer uses."""
    duration = shot.output.duration
    rig = Rig(shot.path, duration=duration, world_up=shot.scene.up)
    arc = rig.lengths["position"]
    time = np.linspace(0.0, duration, SAMPLES)
    dense = poses_at(shot, time)
    frames = shot_poses(shot)
    parameter = rig.parameters("position", time)
    key_u = rig.curves["position"].key_parameters
    if key_u is None:
        key_time = key_distance = key_parameter = None
    else:
        key_parameter = np.asarray(key_u, dtype=np.float64)
        key_distance = np.asarray(arc.key_lengths, dtype=np.float64)
        key_time = key_pass_times(shot)
    moving_look = shot.path.view == "look_at" and "look_at" in rig.curves
    look_message = None if moving_look else {
        "look_at": "the look-at point is held at its one key",
        "target": "the camera looks at a fixed target",
        "ahead": "the camera looks along the path",
        "orientation": "the camera turns through its orientation keys",
    }[shot.path.view]
    n = len(shot.path.position.keys)
    return TimingData(
        duration=duration,
        length=float(arc.length),
        time=time,
        mid_time=_midpoints(time),
        speed=_speeds(dense.position, time),
        look_speed=_speeds(dense.look_at, time) if moving_look else None,
        frame_time=_midpoints(frames.time),
        frame_speed=_speeds(frames.position, frames.time),
        raw_speed=np.asarray(arc.speed(time / duration)) / duration,
        distance=np.asarray(arc.s(parameter)),
        parameter=parameter,
        key_time=key_time,
        key_distance=key_distance,
        key_parameter=key_parameter,
        key_labels=tuple(str(i % n) for i in range(0 if key_u is None else len(key_u))),
        look_message=look_message,
        timing=timing_label(shot),
    )


def timing_label(shot: Shot) -> str:
    """How the shot is paced, in words: the timing name, or distance-time keys, and whether key times apply."""
    timing = shot.path.timing if isinstance(shot.path.timing, str) else "distance-time keys"
    return f"{timing} between key times" if shot.path.position.times is not None else timing


def _midpoints(values: np.ndarray) -> np.ndarray:
    return 0.5 * (values[1:] + values[:-1])


def _speeds(points: np.ndarray, time: np.ndarray) -> np.ndarray:
    """Speed between consecutive samples, ``(M - 1,)``: chord length over elapsed time."""
    return np.linalg.norm(np.diff(points, axis=0), axis=1) / np.diff(time)


@dataclass(frozen=True)
class ClearanceData:
    """The camera's distance to the nearest surface at every frame: time (N,) s, clearance (N,), near (N,) the
    near plane used, threshold the spec's camera.clearance (0: none)."""

    time: np.ndarray
    clearance: np.ndarray
    near: np.ndarray
    threshold: float


@dataclass(frozen=True)
class TurnData:
    """How fast the view turns at every frame: time (N,) s, rate (N,) deg/s, cap the spec's max_turn_rate."""

    time: np.ndarray
    rate: np.ndarray
    cap: float | None


def timing_figure(
    shot: Shot, *, size: tuple[int, int] = DEFAULT_SIZE, clearance: ClearanceData | None = None,
    turning: TurnData | None = None,
) -> Figure:
    """Speed of the camera and of its look-at point over time, the distance-time curve and u over time; below
    them a panel of the camera's clearance over time (``clearance``) and one of the view's turn rate
    (``turning``), side by side when both are given."""
    data = timing_data(shot)
    figure = new_figure(size)
    below = [name for name, given in (("clearance", clearance), ("turn", turning)) if given is not None]
    layout = [["speed", "look"], ["distance", "parameter"]] + ([(below * 2)[:2]] if below else [])
    axes = figure.subplot_mosaic(layout)
    speed, look, distance, parameter = (axes[k] for k in ("speed", "look", "distance", "parameter"))
    if clearance is not None:
        _clearance_panel(axes["clearance"], data, clearance)
    if turning is not None:
        _turn_panel(axes["turn"], data, turning)
    _speed_panel(speed, data)
    _look_panel(look, data)
    _distance_panel(distance, data)
    _parameter_panel(parameter, data)
    name = shot.source.name if shot.source else "shot"
    figure.suptitle(
        f"{name}: timing {data.timing}, path length {data.length:.4g} over {data.duration:g} s "
        f"(mean speed {data.length / data.duration:.4g} units/s), {len(data.frame_speed) + 1} frames",
        fontsize=13, fontweight="bold",
    )
    return figure


def _speed_panel(ax: Axes, data: TimingData) -> None:
    ax.plot(data.time, data.raw_speed, color=_RAW, lw=1.4, ls=(0, (5, 3)), gid="raw-speed",
            label="uniform parameter u = t (no reparameterisation)")
    ax.plot(data.mid_time, data.speed, color=_CAMERA, lw=2.2, gid="speed", label="camera (as rendered)")
    ax.plot(data.frame_time, data.frame_speed, ls="none", marker="o", ms=2.5, color=_CAMERA, alpha=0.6,
            gid="frame-speed", label="frame to frame")
    _key_lines(ax, data)
    _finish(ax, data, "camera speed", "speed (units/s)", bottom=0.0)
    ax.legend(fontsize=8, loc="best", framealpha=0.85)


def _look_panel(ax: Axes, data: TimingData) -> None:
    if data.look_speed is None:
        ax.text(0.5, 0.5, data.look_message,
                transform=ax.transAxes, ha="center", va="center", fontsize=10, color="0.35", gid="message")
        ax.plot(data.mid_time, data.speed, color=_CAMERA, lw=1.0, alpha=0.25, gid="speed-reference",
                label="camera")
    else:
        ax.plot(data.mid_time, data.look_speed, color=_LOOK, lw=2.2, gid="look-speed", label="look-at point")
        ax.plot(data.mid_time, data.speed, color=_CAMERA, lw=1.0, alpha=0.45, gid="speed-reference",
                label="camera, for comparison")
        ax.legend(fontsize=8, loc="best", framealpha=0.85)
    _key_lines(ax, data)
    _finish(ax, data, "look-at point speed", "speed (units/s)", bottom=0.0)


def _distance_panel(ax: Axes, data: TimingData) -> None:
    ax.plot([0.0, data.duration], [0.0, data.length], color=_RAW, lw=1.0, ls=":", gid="constant-speed",
            label="constant speed")
    ax.plot(data.time, data.distance, color=_CAMERA, lw=2.2, gid="distance", label="distance along the path")
    if data.key_time is not None:
        ax.plot(data.key_time, data.key_distance, ls="none", marker="o", ms=6, mfc="white", mec=_CAMERA, mew=1.6,
                gid="keys", label="keys")
        _number(ax, data.key_labels, data.key_time, data.key_distance)
    ax.set_ylim(0.0, data.length * 1.04 or 1.0)
    _finish(ax, data, "distance-time curve", "distance travelled (units)")
    ax.legend(fontsize=8, loc="upper left", framealpha=0.85)


def _parameter_panel(ax: Axes, data: TimingData) -> None:
    ax.plot([0.0, data.duration], [0.0, 1.0], color=_RAW, lw=1.4, ls=(0, (5, 3)), gid="raw-parameter",
            label="uniform parameter u = t")
    ax.plot(data.time, data.parameter, color=_CAMERA, lw=2.2, gid="parameter", label="u after reparameterisation")
    if data.key_time is not None:
        ax.plot(data.key_time, data.key_parameter, ls="none", marker="o", ms=6, mfc="white", mec=_CAMERA,
                mew=1.6, gid="key-parameters", label="keys")
        _number(ax, data.key_labels, data.key_time, data.key_parameter)
    ax.set_ylim(0.0, 1.04)
    _finish(ax, data, "curve parameter over time", "curve parameter u")
    ax.legend(fontsize=8, loc="upper left", framealpha=0.85)


def _clearance_panel(ax: Axes, data: TimingData, clearance: ClearanceData) -> None:
    finite = np.isfinite(clearance.clearance)
    if not finite.any():
        ax.text(0.5, 0.5, "no surfaces to measure", transform=ax.transAxes, ha="center", va="center",
                fontsize=10, color="0.35", gid="message")
    ax.plot(clearance.time[finite], clearance.clearance[finite], color=_CAMERA, lw=2.2, gid="clearance",
            label="distance to the nearest surface")
    ax.plot(clearance.time, clearance.near, color="0.45", lw=1.0, ls="--", gid="near", label="near plane")
    if clearance.threshold > 0:
        ax.axhline(clearance.threshold, color=_LOOK, lw=1.4, gid="threshold",
                   label=f"camera.clearance = {clearance.threshold:g}")
        low = clearance.clearance < clearance.threshold
        ax.fill_between(clearance.time, 0, clearance.clearance, where=low, color=_LOOK, alpha=0.25, lw=0)
    _key_lines(ax, data)
    _finish(ax, data, "clearance", "distance (units)", bottom=0.0)
    ax.legend(fontsize=8, loc="best", framealpha=0.85)


def _turn_panel(ax: Axes, data: TimingData, turning: TurnData) -> None:
    ax.plot(turning.time, turning.rate, color=_CAMERA, lw=2.2, gid="turn-rate", label="view direction")
    if turning.cap is not None:
        ax.axhline(turning.cap, color=_LOOK, lw=1.4, gid="turn-cap", label=f"max_turn_rate = {turning.cap:g}")
        ax.fill_between(turning.time, turning.cap, turning.rate, where=turning.rate > turning.cap, color=_LOOK,
                        alpha=0.25, lw=0)
    _key_lines(ax, data)
    ax.legend(fontsize=8, loc="lower right", framealpha=0.85)
    _finish(ax, data, "turn rate", "degrees per second", bottom=0.0)
    ax.set_ylim(top=1.15 * max(float(turning.rate.max()), turning.cap or 0.0, 1e-9))


def _key_lines(ax: Axes, data: TimingData) -> None:
    """Dotted verticals at the key times, numbered along the top."""
    if data.key_time is None:
        return
    for label, time in zip(data.key_labels, data.key_time, strict=True):
        ax.axvline(time, color="0.75", lw=0.8, ls=":", zorder=0)
        ax.annotate(label, (time, 1.0), xycoords=("data", "axes fraction"), xytext=(2, -10),
                    textcoords="offset points", fontsize=7.5, color="0.45")


def _number(ax: Axes, labels: tuple[str, ...], x: np.ndarray, y: np.ndarray) -> None:
    for label, a, b in zip(labels, x, y, strict=True):
        ax.annotate(label, (a, b), xytext=(-10, 4), textcoords="offset points", fontsize=8, color=_CAMERA,
                    fontweight="bold")


def _finish(ax: Axes, data: TimingData, title: str, ylabel: str, *, bottom: float | None = None) -> None:
    ax.set_title(title, fontsize=11, fontweight="bold")
    ax.set_xlabel("time (s)", fontsize=9)
    ax.set_ylabel(ylabel, fontsize=9)
    ax.set_xlim(0.0, data.duration)
    if bottom is not None:
        ax.set_ylim(bottom=bottom)
    ax.tick_params(labelsize=8)
    ax.grid(True, color="0.92", lw=0.6)
    ax.set_axisbelow(True)

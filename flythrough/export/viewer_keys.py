"""``poses --format nerfstudio --keyframes keys``: the spec's own position keys as the nerfstudio viewer's
keyframes, editable in its render panel (the inverse of ``import --keyframes``).

Keyframe i is the shot's pose and fov where the camera passes position key i, its transition the time from the
key before (a loop's keyframe 0 carries the return to it). The viewer draws its own spline through them: a
Kochanek-Bartels spline of one tension for position, orientation (De Casteljau slerps) and fov, paced uniformly in
the spline parameter, ``int(fps * seconds)`` frames at i / N of the duration. The keyframes give the spec's path
back exactly only when the spec is that spline (what ``import --keyframes`` writes); :func:`viewer_keys` lists
what differs otherwise, and the file says it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flythrough.animation.camera import key_pass_times, poses_in_shot
from flythrough.errors import InputError
from flythrough.spec import Shot


@dataclass(frozen=True)
class ViewerKeys:
    """Keyframes in the spec's world: camera_to_world (K, 4, 4), fov (K,) degrees, transitions (K,) seconds
    (keyframe i's from keyframe i - 1; keyframe 0's the loop's return), the spline tension, the panel FPS that
    gives the spec's frame count, and ``differs``: why the viewer's spline through them is not the spec's path
    (empty: it is)."""

    camera_to_world: np.ndarray
    fov: np.ndarray
    transitions: np.ndarray
    tension: float
    fps: float
    differs: tuple[str, ...]


def viewer_keys(shot: Shot) -> ViewerKeys:
    """The shot's position keys as viewer keyframes; InputError when the path does not pass through its keys."""
    path = shot.path
    times = key_pass_times(shot) if path.sampler is None else None
    if times is None:
        raise InputError(f"--keyframes keys: the {path.position.kind if path.position else path.sampler} path "
                         "does not pass through keys the viewer could hold; use --keyframes frames (every frame)")
    count = len(path.position.keys)
    if count < 2:
        raise InputError("--keyframes keys: one position key (a still camera) is one keyframe, from which the viewer "
                         "renders no frame; use --keyframes frames (every frame)")
    poses = poses_in_shot(shot, times[:count])
    steps = np.diff(times)
    transitions = np.concatenate([[steps[-1] if path.closed else steps[0]], steps[:count - 1]])
    tension = float(path.position.options.get("tension", 0.0))
    total = 0.0
    for step in [*transitions[1:], *transitions[:1]] if path.closed else transitions[1:]:
        total += float(step)  # as the viewer sums them
    fps = panel_fps(shot.output.frames, total, shot.output.fps)
    return ViewerKeys(camera_to_world=poses.camera_to_world, fov=poses.fov, transitions=transitions,
                      tension=tension, fps=fps, differs=tuple(_differences(shot, tension, int(fps * total))))


def panel_fps(frames: int, seconds: float, fps: float) -> float:
    """A panel FPS, as round as can be, for which the viewer's ``int(fps * seconds)`` is ``frames`` (its frame
    times are i / N of the duration whatever the FPS); ``fps`` itself when none is."""
    for digits in range(4):
        candidate = math.ceil(frames / seconds * 10**digits) / 10**digits if seconds > 0 else fps
        if int(candidate * seconds) == frames:
            return candidate
    return fps


def _differences(shot: Shot, tension: float, rendered: int) -> list[str]:
    """What of the spec the viewer's spline through its keyframes does not reproduce."""
    path, out = shot.path, shot.output
    position = path.position
    found = []
    if position.kind != "kochanek-bartels" or any(position.options.get(name, 0.0) for name in ("continuity",
                                                                                                 "bias")):
        found.append(f"position is {position.kind} (the viewer's: kochanek-bartels, tension only)")
    elif not path.closed and position.options.get("ends") != "natural":
        found.append("position has reflected ends (the viewer's: ends = 'natural')")
    if not (isinstance(path.timing, str) and path.timing.strip().lower() == "parametric"):
        found.append(f"timing is {path.timing or 'constant'!r} (the viewer's: 'parametric')")
    orientation = path.orientation
    if orientation is None:
        found.append(f"the view is given by {path.view} (the viewer turns between its keyframes' rotations: "
                     "[path.orientation] with form = 'slerp')")
    elif orientation.form != "slerp" or orientation.tension != tension:
        found.append("orientation is not form = 'slerp' at the position's tension")
    if path.follow is not None:
        found.append(f"the position keys are in the moving frame of {path.follow!r} (the viewer's are fixed in the "
                     "world)")
    for name in ("up", "roll"):
        if name in path.channels:
            found.append(f"path.{name} is keyed (the viewer has no {name} channel)")
    fov = path.fov
    if fov is not None and len(fov.keys) > 1 and (fov.kind != "kochanek-bartels" or fov.times is not None
                                                  or fov.options.get("tension", 0.0) != tension
                                                  or fov.options.get("ends") != position.options.get("ends")):
        found.append("fov is not kochanek-bartels on the position's keys, tension and ends")
    short = path.closed if out.last_frame is None else out.last_frame == "before-end"
    if rendered != out.frames or not short:
        found.append(f"the viewer renders int(fps x seconds) = {rendered} frames, frame i at i / N of "
                     f"the duration; the spec {out.frames}{'' if short else ', its last at the end'}")
    return found

"""The checks' sampling rule: the frames and ``m`` equal sub-steps in time between them.

``m`` is the smallest power of two (at most :data:`MAX_SUBSTEPS`) for which every chord between consecutive
samples stays within :data:`CHORD_FRACTION` of its frame-to-frame step of the curve (measured at the chord's
middle): the camera's path in the world, and with moving objects its path in each object's frame as well (a car
that turns past a still camera moves it along a curve in the car's frame). Each chord is tested as a segment
against every triangle (both ways, so entry and exit in one step are both found), so the polyline misses no
surface at all; the curve can differ from it only by that 1 % of a step, so only a feature thinner than 1 % of
the frame-to-frame step can slip between them. Clearance and "inside" are measured at every sample; clearance
between samples is at least the sampled value minus half a sub-step.
"""

from __future__ import annotations

import numpy as np

from flythrough.animation.camera import camera_positions, shot_times
from flythrough.animation.rig import Rig
from flythrough.checks.moving import MovingObject, to_local
from flythrough.spec import Shot

#: The chord of a sub-step may leave the curve by at most this fraction of the frame-to-frame step.
CHORD_FRACTION = 0.01
MAX_SUBSTEPS = 64


def frame_grid(frames: np.ndarray, m: int) -> np.ndarray:
    """The frames' seconds (N,) with ``m`` equal sub-steps between each two: ((N - 1) m + 1,)."""
    if m == 1 or len(frames) < 2:
        return frames
    return np.concatenate([frames[:-1, None] + np.diff(frames)[:, None] * np.arange(m) / m, [[frames[-1]]]],
                          axis=None)


def check_frames(shot: Shot) -> np.ndarray:
    """Seconds of the frames the checks sample between (a loop's also its return to the start)."""
    frames = shot_times(shot)
    return np.append(frames, shot.output.duration) if shot.path.closed else frames


def fine_times(shot: Shot) -> np.ndarray:
    """Seconds at which the checks want each object's transform: every frame with :data:`MAX_SUBSTEPS` sub-steps
    between frames (a loop's also its return to the start); a sampler shot's views at k / fps."""
    if shot.path.sampler is not None:
        return np.arange(shot.path.count) / shot.output.fps
    return frame_grid(check_frames(shot), MAX_SUBSTEPS)


def sample_times(shot: Shot, rig: Rig, objects: tuple[MovingObject, ...] = ()) -> tuple[np.ndarray, int]:
    """Seconds of every sample (the frames and ``m`` sub-steps between them; a loop also its return to the
    start) and ``m``, by the module's sampling rule; ``objects``' transforms are at :func:`fine_times`."""
    frames = check_frames(shot)
    if len(frames) == 1:
        return frames, 1
    step = np.linalg.norm(np.diff(camera_positions(shot, frames, rig=rig), axis=0), axis=1)
    slack = 1e-12 * max(float(step.max()), 1.0)
    m = 1
    while m < MAX_SUBSTEPS:
        fine = frame_grid(frames, m)
        points = camera_positions(shot, fine, rig=rig)
        middle = camera_positions(shot, 0.5 * (fine[:-1] + fine[1:]), rig=rig)
        deviation = np.linalg.norm(middle - 0.5 * (points[:-1] + points[1:]), axis=1)
        if (deviation <= CHORD_FRACTION * np.repeat(step, m) + slack).all():
            break
        m *= 2
    if objects and m < MAX_SUBSTEPS:
        m = max(m, relative_substeps(camera_positions(shot, fine_times(shot), rig=rig), objects))
    return frame_grid(frames, m), m


def relative_substeps(camera: np.ndarray, objects: tuple[MovingObject, ...]) -> int:
    """The smallest power of two m for which the camera's path in every object's frame keeps within
    :data:`CHORD_FRACTION` of its frame-to-frame step (the static rule, on the relative path).

    camera : (S, 3) the camera's world positions at every time of :func:`fine_times`.
    """
    m = 1
    for item in objects:
        local = to_local(item.transform, camera)
        step = np.linalg.norm(local[MAX_SUBSTEPS::MAX_SUBSTEPS] - local[:-MAX_SUBSTEPS:MAX_SUBSTEPS], axis=1)
        slack = 1e-12 * max(float(step.max(initial=0.0)), 1.0)
        while m < MAX_SUBSTEPS:
            stride = MAX_SUBSTEPS // m
            points, middle = local[::stride], local[stride // 2::stride]
            deviation = np.linalg.norm(middle - 0.5 * (points[:-1] + points[1:]), axis=1)
            if (deviation <= CHORD_FRACTION * np.repeat(step, m) + slack).all():
                break
            m *= 2
    return m



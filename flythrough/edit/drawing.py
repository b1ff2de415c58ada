"""What the editor draws of a shot, computed by flythrough's own rig: the browser only displays these arrays.

The camera path and look-at path are :func:`~flythrough.animation.camera.poses_at` sampled densely, the frusta
at the keys and the camera at the timeline's frame are :func:`~flythrough.animation.camera.poses_in_shot` / the
render's own :func:`~flythrough.animation.camera.shot_poses`; nothing is interpolated in JavaScript.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flythrough.animation.camera import Poses, key_pass_times, poses_at, poses_in_shot, shot_poses
from flythrough.spec import Shot

#: Samples along the shot for the drawn curves.
SAMPLES = 1200


@dataclass(frozen=True)
class Drawing:
    """path, look_path : (M, 3) float camera and look-at point over the shot (look_path None when fixed);
    keys : (n, 3) position keys; look_keys : (k, 3) look-at keys or None; target : (3,) or None;
    key_poses : poses where the camera passes its keys (None for approximating families); frames : every
    frame's pose; aspect : width / height of the render; size : the drawing's extent (scene units)."""

    path: np.ndarray
    look_path: np.ndarray | None
    keys: np.ndarray
    look_keys: np.ndarray | None
    target: np.ndarray | None
    key_poses: Poses | None
    frames: Poses
    aspect: float
    size: float


def drawing(shot: Shot, *, bounds: np.ndarray | None = None) -> Drawing:
    """The editor's drawing of a shot; bounds (2, 3) of the scene set the size of gizmos and frusta."""
    path = shot.path
    dense = poses_at(shot, np.linspace(0.0, shot.output.duration, SAMPLES))
    keys = np.asarray(path.position.keys, dtype=np.float64)
    look_keys = np.asarray(path.look_at.keys, dtype=np.float64) if path.look_at is not None else None
    moving = path.view == "look_at" and look_keys is not None and len(look_keys) > 1
    times = key_pass_times(shot)
    extent = np.concatenate([dense.position, keys] + ([np.asarray(bounds)] if bounds is not None else []))
    return Drawing(
        path=dense.position,
        look_path=dense.look_at if moving else None,
        keys=keys,
        look_keys=look_keys,
        target=np.asarray(path.target, dtype=np.float64) if path.target is not None else None,
        key_poses=None if times is None else poses_in_shot(shot, times[: len(keys)]),
        frames=shot_poses(shot),
        aspect=shot.output.width / shot.output.height,
        size=float(np.ptp(extent, axis=0).max()) or 1.0,
    )


def segments(points: np.ndarray, *, closed: bool = False) -> np.ndarray:
    """A polyline (M, 3) as line segments (M - 1, 2, 3), or M segments closing the loop."""
    points = np.asarray(points, dtype=np.float64)
    ends = np.concatenate([points[1:], points[:1]]) if closed else points[1:]
    return np.stack([points[: len(ends)], ends], axis=1)


def opencv_rotation(camera_to_world: np.ndarray) -> np.ndarray:
    """The (3, 3) rotation of an OpenGL camera-to-world pose (looks along -Z, +Y up) in the OpenCV convention
    viser's frusta use (+Z forward, +Y down): the same camera, its y and z axes flipped."""
    return np.asarray(camera_to_world, dtype=np.float64)[:3, :3] @ np.diag([1.0, -1.0, -1.0])

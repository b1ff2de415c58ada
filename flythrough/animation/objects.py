"""Animated scene objects: each ``[[objects]]`` entry on the shared rig -> its world transform at any time.

An object's motion frame at time t has its origin at the position channel and columns right, up, forward
(x, y, z): forward from its forward keys (p + z), a fixed target or its own path (``look = "ahead"``), up
from its up keys or the world up, kept level by :func:`~flythrough.animation.rig.level_frames` like the camera's. The
object's transform is ``T(p) · R · A · S · L``: A turns the model's ``forward_axis`` onto the frame's z, S is
the scale channel and L the node's rest orientation and scale from the scene file (its rest translation is
replaced by the position keys). Without forward, target or look the object keeps its rest orientation.

Everything is vectorised over the times asked for, so motion blur can ask for sub-frame times.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from flythrough.animation.rig import Rig, aim, level_frames, path_scale, rigid, up_directions
from flythrough.spec import SceneObject, Shot

#: Local forward axes and the local up that goes with them (a model pointing up has -z as its up).
_AXES = {
    "+x": ((1, 0, 0), (0, 1, 0)), "-x": ((-1, 0, 0), (0, 1, 0)),
    "+z": ((0, 0, 1), (0, 1, 0)), "-z": ((0, 0, -1), (0, 1, 0)),
    "+y": ((0, 1, 0), (0, 0, -1)), "-y": ((0, -1, 0), (0, 0, 1)),
}


@dataclass(frozen=True)
class ObjectMotion:
    """One object's motion at N times: origin (N, 3), frame (N, 3, 3) columns right, up, forward, scale (N, 3)."""

    position: np.ndarray
    frame: np.ndarray
    scale: np.ndarray


def axis_turn(forward_axis: str) -> np.ndarray:
    """(3, 3) rotation A taking the model's forward axis to +z and its up to +y."""
    forward, up = (np.asarray(v, dtype=np.float64) for v in _AXES[forward_axis])
    return np.stack([np.cross(up, forward), up, forward])


def object_motion(item: SceneObject, time: np.ndarray, *, shot: Shot, index: int = 0) -> ObjectMotion:
    """The motion of one object at the given seconds (N,), increasing in [0, duration]."""
    time = np.atleast_1d(np.asarray(time, dtype=np.float64))
    rig = Rig(item, duration=shot.output.duration, world_up=shot.scene.up, label=f"objects[{index}]")
    position = rig.evaluate("position", time)
    scale = rig.evaluate("scale", time) if item.scale is not None else np.ones((len(time), 3))
    if item.view is None:
        frame = np.broadcast_to(np.eye(3), (len(time), 3, 3)).copy()
    else:
        size = path_scale(item.position.keys)
        _, forward = aim(rig, time, position, view=item.view, points="forward", target=item.target, scale=size)
        up = up_directions(rig, time, position, scale=size)
        right, camera_up, back = np.moveaxis(level_frames(forward, up, time), 2, 0)
        frame = np.stack([-right, camera_up, -back], axis=2)  # x = y × z for a frame whose z is forward
    return ObjectMotion(position=position, frame=frame, scale=scale)


def object_motions(shot: Shot, time: np.ndarray) -> dict[str, ObjectMotion]:
    """Every object's motion at the given seconds, by name."""
    return {item.name: object_motion(item, time, shot=shot, index=i) for i, item in enumerate(shot.objects)}


def object_transforms(
    shot: Shot, time: np.ndarray, *, rest: Mapping[str, np.ndarray] | None = None
) -> dict[str, np.ndarray]:
    """Every object's world transform (N, 4, 4) at the given seconds (N,), by name.

    rest : the nodes' rest world transforms (4, 4) by object name (their translation is ignored); None or a
    missing name: identity (an added mesh file).
    """
    rest = rest or {}
    result = {}
    for name, motion in object_motions(shot, time).items():
        item = next(o for o in shot.objects if o.name == name)
        linear = motion.frame @ axis_turn(item.forward_axis) * motion.scale[:, None, :]
        if name in rest:
            linear = linear @ np.asarray(rest[name], dtype=np.float64)[:3, :3]
        result[name] = rigid(linear, motion.position)
    return result


def exposure_objects(
    shot: Shot, sample_times: np.ndarray, frame_times: np.ndarray, *, rest: Mapping[str, np.ndarray] | None = None
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The objects' poses for an exposure, by scene node name: (at every sample time (N, K, 4, 4), at the frames'
    own times (N, 4, 4)). The sample times (N, K) are evaluated in increasing order (the level frames follow
    the time sequence they are given) and put back in the exposure's order."""
    order = np.argsort(sample_times, axis=None, kind="stable")
    flat = object_transforms(shot, sample_times.reshape(-1)[order], rest=rest)
    centre = object_transforms(shot, frame_times, rest=rest)
    result = {}
    for name, sorted_poses in flat.items():
        poses = np.empty_like(sorted_poses)
        poses[order] = sorted_poses
        result[f"object:{name}"] = (poses.reshape(*sample_times.shape, 4, 4), centre[name])
    return result

"""What the editor draws of a shot, read from the pipeline: the browser only displays these arrays.

The camera at every frame and each object's transform at every frame are the production's
(:func:`~flythrough.run.pipeline.produce`, what ``render`` films); the curves between frames and the frusta at
the keys are the pipeline's :func:`~flythrough.run.pipeline.world_at` sampled densely. Nothing is interpolated
here or in JavaScript, and no curve is evaluated outside the pipeline.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from flythrough.animation.camera import Poses, key_pass_times
from flythrough.run.pipeline import Production, world_at

#: Samples along the shot for the drawn curves.
SAMPLES = 1200


@dataclass(frozen=True)
class Drawing:
    """path, look_path : (M, 3) float camera and look-at point over the shot (look_path None when fixed);
    times : (M,) their seconds; keys : (n, 3) position keys; look_keys : (k, 3) look-at keys or None; target :
    (3,) or None; key_poses : poses where the camera passes its keys (None for approximating families); frames :
    every frame's pose; objects : name -> (N, 4, 4) each object's transform at every frame; object_paths :
    name -> (M, 3) its origin over the shot; object_keys : name -> (k, 3) its position keys; problems : (start,
    end, kind) seconds of every checked problem; aspect : width / height of the render; size : the drawing's
    extent (scene units)."""

    path: np.ndarray
    look_path: np.ndarray | None
    times: np.ndarray
    keys: np.ndarray
    look_keys: np.ndarray | None
    target: np.ndarray | None
    key_poses: Poses | None
    frames: Poses
    objects: Mapping[str, np.ndarray]
    object_paths: Mapping[str, np.ndarray]
    object_keys: Mapping[str, np.ndarray]
    problems: tuple[tuple[float, float, str], ...]
    aspect: float
    size: float


def drawing(production: Production, *, rests: Mapping[str, np.ndarray], bounds: np.ndarray | None = None) -> Drawing:
    """The editor's drawing of a production; ``rests`` the objects' rest transforms, ``bounds`` (2, 3) of the
    scene set the size of gizmos and frusta."""
    shot = production.shot
    path = shot.path
    times = np.linspace(0.0, shot.output.duration, SAMPLES)
    dense, placed = world_at(shot, times, rests=rests)
    keys = np.asarray(path.position.keys, dtype=np.float64)
    look_keys = np.asarray(path.look_at.keys, dtype=np.float64) if path.look_at is not None else None
    moving = path.view == "look_at" and look_keys is not None and len(look_keys) > 1
    passes = key_pass_times(shot)
    extent = np.concatenate([dense.position, keys, *(p[:, :3, 3] for p in placed.values())]
                            + ([np.asarray(bounds)] if bounds is not None else []))
    check = production.check
    found = () if check is None else (*check.collisions, *check.occlusions, *check.near_cuts, *check.intersections)
    return Drawing(
        path=dense.position,
        look_path=dense.look_at if moving else None,
        times=times,
        keys=keys,
        look_keys=look_keys,
        target=np.asarray(path.target, dtype=np.float64) if isinstance(path.target, tuple) else None,
        key_poses=None if passes is None else world_at(shot, passes[: len(keys)], rests=rests)[0],
        frames=production.poses,
        objects=production.objects,
        object_paths={name: transform[:, :3, 3] for name, transform in placed.items()},
        object_keys={item.name: np.asarray(item.position.keys, dtype=np.float64) for item in shot.objects},
        problems=tuple((i.start_time, i.end_time, i.kind) for i in found),
        aspect=production.width / production.height,
        size=float(np.ptp(extent, axis=0).max()) or 1.0,
    )


def problem_segments(drawn: Drawing) -> np.ndarray:
    """(S, 2, 3) the pieces of the drawn camera path inside a problem interval (a problem shorter than the
    drawing's step still gets the segment it falls in)."""
    pieces = []
    step = drawn.times[1] - drawn.times[0] if len(drawn.times) > 1 else 0.0
    for start, end, _ in drawn.problems:
        inside = (drawn.times[1:] >= start - step) & (drawn.times[:-1] <= end + step)
        pieces.append(segments(drawn.path)[inside])
    return np.concatenate(pieces) if pieces else np.empty((0, 2, 3))


def segments(points: np.ndarray, *, closed: bool = False) -> np.ndarray:
    """A polyline (M, 3) as line segments (M - 1, 2, 3), or M segments closing the loop."""
    points = np.asarray(points, dtype=np.float64)
    ends = np.concatenate([points[1:], points[:1]]) if closed else points[1:]
    return np.stack([points[: len(ends)], ends], axis=1)


def opencv_rotation(camera_to_world: np.ndarray) -> np.ndarray:
    """The (3, 3) rotation of an OpenGL camera-to-world pose (looks along -Z, +Y up) in the OpenCV convention
    viser's frusta use (+Z forward, +Y down): the same camera, its y and z axes flipped."""
    return np.asarray(camera_to_world, dtype=np.float64)[:3, :3] @ np.diag([1.0, -1.0, -1.0])


def frame_pose(transform: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A (4, 4) object transform as viser holds a node: (wxyz quaternion, position, per-axis scale), the
    rotation the columns' directions and the scale their lengths (a transform with shear has no such form:
    its scale is then taken as its columns' lengths and its rotation the nearest one)."""
    import viser.transforms as tf

    linear = np.asarray(transform, dtype=np.float64)[:3, :3]
    scale = np.linalg.norm(linear, axis=0)
    u, _, vt = np.linalg.svd(linear / np.where(scale > 0, scale, 1.0))
    rotation = u @ vt
    if np.linalg.det(rotation) < 0:  # a mirrored object: flip one axis's scale instead
        rotation[:, 0] *= -1
        scale[0] *= -1
    return tf.SO3.from_matrix(rotation).wxyz, np.asarray(transform)[:3, 3], scale

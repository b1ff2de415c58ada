"""Framing of the automatic orbit: the orbit's distance from the object's own outline, not its bounding sphere.

The object is its convex hull's vertices (what it covers in any view is the projection of these). For a trial
distance the orbit is built exactly as rendered, the vertices are projected into every frame and two numbers
are taken: the **fill**, the object's extent over the frame in the dimension it fills most, on the frame where
it is largest; and the **reach**, how far from the frame's centre any vertex comes (1 = the edge). The distance
is the one where the fill is :data:`FILL` (inside 70-85 %) unless that would bring the object closer to the
edge than :data:`REACH`; then the reach decides and the fill is smaller. Both shrink as the orbit widens, so a
bisection on the distance finds it.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from flythrough.animation.camera import orbit_shot, shot_poses
from flythrough.spec import Shot

#: The fill aimed for on the frame where the object appears largest (the issue asks for 70-85 %).
FILL = 0.78
#: No vertex comes closer to the frame's edge than this (as a fraction of the half frame from the centre).
REACH = 0.95
_STEPS = 40
#: Hulls with more vertices than this (dense scans: a 5 M-triangle one has ~300 000) are thinned to their
#: support points in _DIRECTIONS directions (6 degrees apart: the outline shrinks by at most 0.6 %), so each
#: bisection step projects a few thousand points, not millions, into every frame.
_MAX_POINTS = 4096
_DIRECTIONS = 1024


def object_points(meshes: object) -> np.ndarray:
    """(K, 3) the convex hull vertices of everything in a trimesh.Scene, in world coordinates."""
    from scipy.spatial import ConvexHull, QhullError

    parts = []
    for node in meshes.graph.nodes_geometry:
        transform, key = meshes.graph[node]
        vertices = np.asarray(meshes.geometry[key].vertices, dtype=np.float64)
        if len(vertices):
            parts.append(vertices @ transform[:3, :3].T + transform[:3, 3])
    points = np.concatenate(parts)
    with contextlib.suppress(QhullError):  # flat or degenerate: every point counts
        points = points[ConvexHull(points).vertices]
    return _support_points(points) if len(points) > _MAX_POINTS else points


def _support_points(points: np.ndarray) -> np.ndarray:
    """(<= _DIRECTIONS, 3) the points of ``points`` (K, 3) farthest along each of _DIRECTIONS directions spread
    evenly over the sphere (a Fibonacci lattice): the hull's outline as seen from any side, within 0.6 %."""
    index = np.arange(_DIRECTIONS) + 0.5
    z = 1.0 - 2.0 * index / _DIRECTIONS
    angle = np.pi * (1.0 + 5.0**0.5) * index
    ring = np.sqrt(1.0 - z * z)
    directions = np.stack([ring * np.cos(angle), ring * np.sin(angle), z], axis=1)
    centred = (points - points.mean(axis=0)).astype(np.float32)
    directions = directions.astype(np.float32)
    best = np.full(_DIRECTIONS, -np.inf, dtype=np.float32)
    chosen = np.zeros(_DIRECTIONS, dtype=np.int64)
    for start in range(0, len(points), 65536):  # (1024, 65536) float32 at a time: 256 MB at most
        along = directions @ centred[start : start + 65536].T
        top = along.argmax(axis=1)  # along rows: contiguous
        value = along[np.arange(_DIRECTIONS), top]
        better = value > best
        best[better], chosen[better] = value[better], top[better] + start
    return points[np.unique(chosen)]


def view_extent(shot: Shot, points: np.ndarray) -> tuple[float, float]:
    """(fill, reach) of ``points`` (K, 3) over the shot's frames: the largest fraction of the frame they span
    in its limiting dimension, and the largest distance from the centre (1 = the frame's edge; inf behind)."""
    poses = shot_poses(shot)
    rotation, origin = poses.camera_to_world[:, :3, :3], poses.camera_to_world[:, :3, 3]
    offset = points[None, :, :] - origin[:, None, :]
    # world -> camera, rotation^T @ offset: the products summed in order, as einsum("nji,nkj->nki") sums them
    # (the same bits), in a third of its time
    local = np.stack([offset[..., 0] * rotation[:, 0, i, None] + offset[..., 1] * rotation[:, 1, i, None]
                      + offset[..., 2] * rotation[:, 2, i, None] for i in range(3)], axis=-1)
    depth = -local[..., 2]
    if (depth <= 1e-9 * max(1.0, float(np.abs(points).max()))).any():
        return math.inf, math.inf
    tan_y = np.tan(np.radians(poses.fov) / 2)[:, None]
    aspect = shot.output.width / shot.output.height
    x = local[..., 0] / depth / (tan_y * aspect)
    y = local[..., 1] / depth / tan_y
    fill = np.maximum(np.ptp(x, axis=1), np.ptp(y, axis=1)) / 2
    reach = np.maximum(np.abs(x).max(axis=1), np.abs(y).max(axis=1))
    return float(fill.max()), float(reach.max())


def framed_orbit(points: np.ndarray, *, source: Path, scene: Mapping[str, object], distance: float | None = None,
                 **options: object) -> Shot:
    """The automatic orbit (:func:`~flythrough.animation.camera.orbit_shot`, same options) around ``points`` (K, 3),
    at the distance where the object fills :data:`FILL` of the frame without coming nearer the edge than
    :data:`REACH` (:func:`orbit_distance`; ``distance``: that distance as measured before)."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if distance is None:
        distance = orbit_distance(points, source=source, scene=scene, **options)
    return orbit_shot(_bounds(points), source=source, scene=scene, distance=distance, **options)


def orbit_distance(points: np.ndarray, *, source: Path, scene: Mapping[str, object], **options: object
                   ) -> float | None:
    """The keys' distance from the centre where the object just fills the frame (see the module's docstring):
    a bisection to 1e-4; None for points without extent (orbit_shot's own distance then)."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    bounds = _bounds(points)
    sphere = float(np.linalg.norm(np.asarray(orbit_shot(bounds, source=source, scene=scene, **options)
                                             .path.position.keys[0]) - bounds.mean(axis=0)))
    if not sphere > 0:
        return None
    low, high = sphere / 64, sphere * 8
    for _ in range(_STEPS):
        middle = math.sqrt(low * high)
        too_close = _too_close(points, bounds, middle, source=source, scene=scene, **options)
        low, high = (middle, high) if too_close else (low, middle)
        if high / low < 1 + 1e-4:
            break
    return high


def is_framed(points: np.ndarray, distance: float, *, source: Path, scene: Mapping[str, object],
              **options: object) -> bool:
    """Whether ``distance`` is one :func:`orbit_distance` could end on: the object not too close there, and
    too close 1e-4 nearer (what a distance read back from a cache must be)."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    bounds = _bounds(points)
    if not (math.isfinite(distance) and distance > 0):
        return False
    return (not _too_close(points, bounds, distance, source=source, scene=scene, **options)
            and _too_close(points, bounds, distance / (1 + 1e-4), source=source, scene=scene, **options))


def _bounds(points: np.ndarray) -> np.ndarray:
    return np.array([points.min(axis=0), points.max(axis=0)])


def _too_close(points: np.ndarray, bounds: np.ndarray, distance: float, **options: object) -> bool:
    """Whether the orbit at ``distance`` fills more than FILL of a frame or comes nearer its edge than REACH."""
    fill, reach = view_extent(orbit_shot(bounds, distance=distance, **options), points)
    return fill > FILL or reach > REACH

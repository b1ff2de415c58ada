"""Viewpoint samplers for training sets: views spread around a target instead of a path.

``[path] sampler = "sphere"`` puts ``count`` cameras on a Fibonacci lattice (the golden-angle spiral, equal area
per point) on the sphere, or with ``hemisphere = true`` the half above the target (by the scene's up), at
``radius`` from ``target``, or at radii drawn uniformly from a ``[min, max]`` range. ``"random"`` draws positions
uniformly in ``box = [[x0, y0, z0], [x1, y1, z1]]``. Every camera looks at ``target``, level with the world up.
``seed`` turns the lattice about the up axis and draws the radii and box positions (numpy's PCG64): the same seed,
the same views. Views can be filtered (``keep``), e.g. by the scene-aware clearance check, redrawing until
``count`` are kept. Frame k is view k, at k / fps seconds.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from flythrough.animation.rig import unit_perpendicular
from flythrough.animation.samples import GOLDEN_ANGLE
from flythrough.errors import CameraError

#: Redraws of the random sampler per view asked for before it gives up on finding views the filter keeps.
_MAX_DRAWS = 100


def sample_positions(
    kind: str,
    count: int,
    *,
    target: np.ndarray,
    up: np.ndarray,
    seed: int = 0,
    radius: tuple[float, float] | None = None,
    hemisphere: bool = False,
    box: np.ndarray | None = None,
    keep: Callable[[np.ndarray], np.ndarray] | None = None,
) -> np.ndarray:
    """(count, 3) camera positions.

    radius : (min, max), equal for one radius; box : (2, 3) min and max corners; keep : (M, 3) -> (M,) bool, the
    views to keep (None: all). Sphere views the filter drops are replaced by redrawn radii and lattice turns.
    """
    target = np.asarray(target, dtype=np.float64)
    rng = np.random.default_rng(seed)
    kept: list[np.ndarray] = []
    draws = 0
    while sum(len(k) for k in kept) < count:
        if draws > _MAX_DRAWS:
            found = sum(len(k) for k in kept)
            raise CameraError(f"sampler {kind!r}: only {found} of {count} views keep their clearance after "
                              f"{_MAX_DRAWS * count} draws; widen the {'radius' if kind == 'sphere' else 'box'} "
                              "or lower camera.clearance")
        if kind == "sphere":
            points = _sphere(count, rng, target=target, up=np.asarray(up, dtype=np.float64), radius=radius,
                             hemisphere=hemisphere)
        else:
            points = rng.uniform(box[0], box[1], size=(count, 3))
        distance = np.linalg.norm(points - target, axis=1)
        points = points[distance > 1e-9 * max(1.0, float(np.abs(target).max()))]
        if keep is not None:
            points = points[np.asarray(keep(points), dtype=bool)]
        kept.append(points)
        draws += 1
    return np.concatenate(kept)[:count]


def _sphere(count: int, rng: np.random.Generator, *, target: np.ndarray, up: np.ndarray,
            radius: tuple[float, float], hemisphere: bool) -> np.ndarray:
    """A Fibonacci lattice of ``count`` points around ``target``, turned about ``up`` by a random angle."""
    up = up / np.linalg.norm(up)
    e1 = unit_perpendicular(up)
    e2 = np.cross(up, e1)
    i = np.arange(count) + 0.5
    height = 1.0 - i / count if hemisphere else 1.0 - 2.0 * i / count  # equal-area bands
    angle = GOLDEN_ANGLE * np.arange(count) + rng.uniform(0.0, 2.0 * np.pi)
    ring = np.sqrt(np.maximum(1.0 - height**2, 0.0))
    directions = ((ring * np.cos(angle))[:, None] * e1 + (ring * np.sin(angle))[:, None] * e2
                  + height[:, None] * up)
    low, high = radius
    distance = np.full(count, low) if low == high else rng.uniform(low, high, size=count)
    return target + distance[:, None] * directions

"""Near and far clip planes per camera: from the scene's bounding sphere, or the measured clearance.

Kept apart from the scene it is given the bounds of, so the checks, the previews and the renderer all take
the same planes (no OpenGL needed).
"""

from __future__ import annotations

import numpy as np

from flythrough.errors import SceneError

# The near plane never comes closer than far / _DEPTH_RANGE (24-bit depth: no z-fighting at this ratio).
_DEPTH_RANGE = 2000.0
# With the measured clearance the near plane may come as close as far / _CLOSE_RANGE.
_CLOSE_RANGE = 20000.0


def clip_planes(
    bounds: np.ndarray,
    positions: np.ndarray,
    *,
    near: float | None = None,
    far: float | None = None,
    clearance: np.ndarray | None = None,
    fov: np.ndarray | float = 50.0,
    aspect: float = 16 / 9,
) -> tuple[np.ndarray, np.ndarray]:
    """Near and far plane distances per camera, from the scene's bounding sphere, so nothing clips.

    bounds : (2, 3) float; positions : (N, 3) float camera positions; near, far : fixed values (None: automatic).
    Returns near (N,), far (N,): far reaches beyond the sphere's far side; near is half the distance to the
    sphere (a point seen 60 degrees off the view axis has half its distance as depth) but never closer than
    far / 2000 (cameras inside the scene), which keeps 24-bit depth free of z-fighting.
    With ``clearance`` (N,), each camera's measured distance to the nearest surface (fov (N,) vertical
    degrees, aspect width / height), near is 0.9 of the depth that distance has at the frustum's corner, so
    no visible surface is cut; it stays above far / 20000 (24-bit depth then still resolves far / 800 at
    the far plane), below which :func:`flythrough.checks.scene_checks.check_shot` reports the cut.
    """
    bounds = np.asarray(bounds, dtype=np.float64)
    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    centre = bounds.mean(axis=0)
    radius = max(0.5 * float(np.linalg.norm(bounds[1] - bounds[0])), 1e-9)
    distance = np.linalg.norm(positions - centre, axis=1)
    auto_far = 1.02 * (distance + radius)
    far_planes = np.full(len(positions), float(far)) if far is not None else auto_far
    auto_near = np.maximum(0.5 * (distance - radius), far_planes / _DEPTH_RANGE)
    if clearance is not None:
        clearance = np.asarray(clearance, dtype=np.float64).reshape(-1)
        half = np.tan(np.radians(np.broadcast_to(np.asarray(fov, dtype=np.float64), distance.shape)) / 2)
        corner = 1.0 / np.sqrt(1.0 + half**2 * (1.0 + aspect**2))  # cos of the corner ray's angle to the axis
        measured = np.where(np.isfinite(clearance), 0.9 * clearance * corner, auto_near)
        auto_near = np.maximum(np.maximum(0.5 * (distance - radius), measured), far_planes / _CLOSE_RANGE)
    near_planes = np.full(len(positions), float(near)) if near is not None else auto_near
    if np.any(near_planes <= 0) or np.any(near_planes >= far_planes):
        raise SceneError(f"near={near!r}, far={far!r}: need 0 < near < far for every frame")
    return near_planes, far_planes

"""The sampler's clearance filter: views at least ``[camera] clearance`` from every surface, outside closed meshes.

Built by the pipeline from the one collider of the shot's scene and handed to the animation layer, which never
reads the scene itself.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from flythrough.checks.collide import Collider
from flythrough.spec import Shot


def clearance_filter(shot: Shot, collider: Collider) -> Callable[[np.ndarray], np.ndarray] | None:
    """Which sampled positions (M, 3) a sampler shot keeps: (M,) bool; None when the shot samples no views or
    asks no clearance (every view is kept)."""
    wanted = shot.camera.clearance
    if shot.path.sampler is None or not wanted > 0:
        return None

    def keep(points: np.ndarray) -> np.ndarray:
        return (collider.clearance(points)[0] >= wanted) & (collider.inside(points) < 0)

    return keep

"""The sampler's clearance filter: views at least ``[camera] clearance`` from every surface, outside closed meshes.

Built by the pipeline from the one collider of the shot's scene (and the objects standing in it) and handed to
the animation layer, which never reads the scene itself.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from flythrough.checks.collide import Collider
from flythrough.checks.moving import MovingObject, stretch, to_local
from flythrough.spec import Shot


def clearance_filter(shot: Shot, collider: Collider, objects: Sequence[MovingObject] = ()
                     ) -> Callable[[np.ndarray], np.ndarray] | None:
    """Which sampled positions (M, 3) a sampler shot keeps: (M,) bool; None when the shot samples no views or
    asks no clearance (every view is kept). ``objects`` stand still in a sampler shot (the spec refuses one
    that moves): each counts at its first transform."""
    wanted = shot.camera.clearance
    if shot.path.sampler is None or not wanted > 0:
        return None

    def keep(points: np.ndarray) -> np.ndarray:
        kept = (collider.clearance(points)[0] >= wanted) & (collider.inside(points) < 0)
        for item in objects:
            at = np.broadcast_to(item.transform[0], (len(points), 4, 4))
            distance, _, inside = item.collider.measure(to_local(at, points))
            kept &= (distance * stretch(at) >= wanted) & (inside < 0)
        return kept

    return keep

"""Eye-dome lighting: depth cues for point clouds from the depth buffer alone (Boucheny's EDL, as CloudCompare,
PyVista and Potree shade), applied to each read-back frame.

Each pixel compares its log2 depth with 8 neighbours ``radius`` pixels away (every 45 degrees); the mean of how
much deeper it lies than each of them (a neighbour farther away, or showing the background, adds nothing) is
its response, and its colour is multiplied by ``exp(-SCALE * strength * response)``. A pixel just behind a
nearer edge darkens, a surface seen head-on or a flat run of points keeps its colour exactly (every neighbour
at its depth), and the background is left alone. Log depth makes it independent of the scene's units. Only the
depth of the frame itself is used, so it is computed identically from frame to frame (no noise, no history).
"""

from __future__ import annotations

import numpy as np

#: Response (mean log2 depth excess) to darkening: a pixel one in 20 deeper than three of its 8 neighbours
#: (a 5 % step, log2 1.05 = 0.07) has a response of 0.026, and at strength 1 keeps exp(-1.3) = 27 % of its light.
SCALE = 50.0
_FAR = 1e4


def eye_dome_factor(depth: np.ndarray, *, strength: float, radius: float) -> np.ndarray:
    """(h, w) float32 factors in (0, 1] of a (h, w) depth image (distance along the view axis, 0: nothing)."""
    depth = np.asarray(depth, dtype=np.float32)
    height, width = depth.shape
    hit = depth > 0
    # the background as far beyond any depth (log2 of 1e30 is 100): deeper than every neighbour it adds nothing
    # to them, and its own response is discarded below
    level = np.where(hit, np.log2(np.where(hit, depth, np.float32(1.0))), np.float32(_FAR)).astype(np.float32)
    pad = int(np.ceil(radius)) + 1
    padded = np.pad(level, pad, constant_values=np.float32(_FAR))
    response = np.zeros_like(level)
    excess = np.empty_like(level)
    for angle in np.arange(8) * (np.pi / 4):
        dy, dx = round(float(radius * np.sin(angle))), round(float(radius * np.cos(angle)))
        np.subtract(level, padded[pad + dy : pad + dy + height, pad + dx : pad + dx + width], out=excess)
        response += np.maximum(excess, np.float32(0.0), out=excess)
    factor = np.exp(np.float32(-SCALE * strength / 8.0) * response)
    return np.where(hit, factor, np.float32(1.0)).astype(np.float32)

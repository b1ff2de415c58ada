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


def eye_dome_factor(depth: np.ndarray, *, strength: float, radius: float) -> np.ndarray:
    """(h, w) float32 factors in (0, 1] of a (h, w) depth image (distance along the view axis, 0: nothing)."""
    depth = np.asarray(depth, dtype=np.float32)
    height, width = depth.shape
    hit = depth > 0
    level = np.where(hit, np.log2(np.where(hit, depth, 1.0)), np.inf).astype(np.float32)  # background: far
    pad = int(np.ceil(radius)) + 1
    padded = np.pad(level, pad, constant_values=np.inf)
    response = np.zeros_like(level)
    for angle in np.arange(8) * (np.pi / 4):
        dy, dx = (int(round(radius * np.sin(angle))), int(round(radius * np.cos(angle))))
        neighbour = padded[pad + dy : pad + dy + height, pad + dx : pad + dx + width]
        with np.errstate(invalid="ignore"):  # background minus background: not counted below
            excess = level - neighbour
        response += np.where(hit & np.isfinite(neighbour) & (excess > 0), excess, np.float32(0.0))
    return np.exp(np.float32(-SCALE * strength / 8.0) * response).astype(np.float32)

"""The sample pattern of a frame: sub-pixel offsets, lens positions and sub-frame times from one sequence.

A frame is the average of K renders. Sample i of K gets a cell of the ``ssaa x ssaa`` sub-pixel grid, a point
of the aperture disc and a stratum of the shutter interval, each dimension stratified exactly (every cell,
lens point and time stratum is used equally often) and paired with the others by the rank of sample i in one
coordinate of Roberts' R3 sequence (``x_i = frac(0.5 + i * (1/phi, 1/phi^2, 1/phi^3))``, phi the real root of
``x^4 = x + 1``), so no dimension is correlated with another. The pattern depends on K and ssaa only: every
frame, run and shard uses the same one, which keeps renders byte-identical.

- Sub-pixel offsets are the centres of the grid cells, in pixels about the pixel centre: with K = ssaa^2 the
  average is exactly the box filter of a render ``ssaa`` times larger (in linear light).
- Lens points are the Vogel (sunflower) spiral, ``r = sqrt((k + 0.5) / K)``, angle ``k`` times the golden
  angle: even over the unit disc for any K.
- Times are the centres of K equal strata of the shutter interval, as offsets in [-0.5, 0.5) of its length:
  the interval is centred on the frame's time (so the frame's pose, depth map and manifest entry are the
  middle of its exposure).

K = 1 gives the centre sample: no offset, the lens centre (a pinhole) and the frame's own time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: The golden angle (radians) between consecutive points of the Vogel spiral.
GOLDEN_ANGLE = math.pi * (3.0 - math.sqrt(5.0))


def _r_sequence(count: int, dimensions: int) -> np.ndarray:
    """(count, dimensions) points of Roberts' R_d sequence in [0, 1), starting at 0.5."""
    phi = 2.0
    for _ in range(64):  # Newton-free fixed point: phi = (1 + phi) ** (1 / (d + 1)) converges fast
        phi = (1.0 + phi) ** (1.0 / (dimensions + 1))
    alpha = phi ** -np.arange(1, dimensions + 1, dtype=np.float64)
    return (0.5 + np.arange(count, dtype=np.float64)[:, None] * alpha) % 1.0


@dataclass(frozen=True)
class Pattern:
    """K samples of one frame.

    jitter : (K, 2) float, sub-pixel offsets (x right, y down) in pixels about the pixel centre
    lens : (K, 2) float, points on the unit disc (x right, y up), scaled by the aperture radius when used
    time : (K,) float, offsets in [-0.5, 0.5) of the shutter interval, about the frame's time
    """

    jitter: np.ndarray
    lens: np.ndarray
    time: np.ndarray

    def __len__(self) -> int:
        return len(self.time)


def sample_count(*, ssaa: int = 1, motion: int = 1, lens: int = 1) -> int:
    """Samples per frame: the most any dimension asks for, rounded up to a whole number of sub-pixel grids."""
    cells = ssaa * ssaa
    return cells * math.ceil(max(cells, motion, lens) / cells)


def sample_pattern(count: int, *, ssaa: int = 1) -> Pattern:
    """The stratified pattern of `count` samples (a multiple of ``ssaa**2``) on an ``ssaa x ssaa`` grid."""
    cells = ssaa * ssaa
    if count < 1 or count % cells:
        raise ValueError(f"count={count} must be a positive multiple of ssaa**2 = {cells}")
    ranks = np.argsort(np.argsort(_r_sequence(count, 3), axis=0, kind="stable"), axis=0, kind="stable")
    cell = ranks[:, 0] % cells
    jitter = np.column_stack([cell % ssaa, cell // ssaa]).astype(np.float64)
    jitter = (jitter + 0.5) / ssaa - 0.5
    k = ranks[:, 1].astype(np.float64)
    radius = np.sqrt((k + 0.5) / count) if count > 1 else np.zeros(1)
    angle = k * GOLDEN_ANGLE
    lens = np.column_stack([radius * np.cos(angle), radius * np.sin(angle)])
    time = (ranks[:, 2] + 0.5) / count - 0.5
    return Pattern(jitter=jitter, lens=lens, time=time)

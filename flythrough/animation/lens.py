"""The thin lens: off-axis projections that keep the focus plane fixed, apertures and circles of confusion.

A lens sample moves the camera by ``(x, y)`` (scene units, along its right and up axes) on the aperture disc
without turning it, and shears its frustum so that the plane at the focus distance F projects exactly where
the pinhole camera at the disc's centre sees it: ``P[0, 2] = -P[0, 0] x / F`` (and likewise for y). Points
on that plane land on the same pixel for every lens sample, so it stays exactly sharp; a point at depth d
spreads over the circle of confusion ``A |d - F| / d`` (scene units on the focus plane, A the aperture
diameter). A sub-pixel offset shears the frustum by that many pixels as well.

Projections are OpenGL's (camera looks along -Z, clip space [-1, 1]), matching pyrender's
``PerspectiveCamera`` for a centred lens and no offset.
"""

from __future__ import annotations

import numpy as np

#: Millimetres per scene unit when an aperture is given as an f-stop (the scene is taken to be in metres).
MM_PER_UNIT = 1000.0


def projections(
    fov: np.ndarray,
    *,
    width: int,
    height: int,
    near: float,
    far: float,
    lens: np.ndarray | None = None,
    focus: np.ndarray | None = None,
    jitter: np.ndarray | None = None,
) -> np.ndarray:
    """(K, 4, 4) projection matrices of K samples.

    fov : (K,) vertical field of view, degrees; width, height : pixels; near, far : clip planes, scene units
    lens : (K, 2) camera offsets on the aperture (right, up), scene units; focus : (K,) focus distances
    jitter : (K, 2) sub-pixel offsets (right, down) in pixels: the pixel centre samples the scene there
    """
    fov = np.atleast_1d(np.asarray(fov, dtype=np.float64))
    tangent = np.tan(np.radians(fov) / 2.0)
    matrix = np.zeros((len(fov), 4, 4))
    matrix[:, 0, 0] = 1.0 / (width / height * tangent)
    matrix[:, 1, 1] = 1.0 / tangent
    matrix[:, 2, 2] = (far + near) / (near - far)
    matrix[:, 2, 3] = 2.0 * far * near / (near - far)
    matrix[:, 3, 2] = -1.0
    if lens is not None:
        shift = np.asarray(lens, dtype=np.float64) / np.asarray(focus, dtype=np.float64)[:, None]
        matrix[:, 0, 2] -= matrix[:, 0, 0] * shift[:, 0]
        matrix[:, 1, 2] -= matrix[:, 1, 1] * shift[:, 1]
    if jitter is not None:
        jitter = np.asarray(jitter, dtype=np.float64)
        matrix[:, 0, 2] += 2.0 * jitter[:, 0] / width
        matrix[:, 1, 2] -= 2.0 * jitter[:, 1] / height
    return matrix


def aperture_from_f_stop(fov: np.ndarray, f_stop: float, sensor_height: float) -> np.ndarray:
    """Aperture diameters (scene units, taken as metres) of a lens at ``f_stop`` whose focal length gives the
    vertical ``fov`` (degrees) on a sensor ``sensor_height`` mm tall: ``f = h / (2 tan(fov / 2))``, ``A = f / N``."""
    focal = sensor_height / (2.0 * np.tan(np.radians(np.asarray(fov, dtype=np.float64)) / 2.0))
    return focal / f_stop / MM_PER_UNIT


def circle_of_confusion(depth: np.ndarray, *, aperture: float, focus: float, fov: float, height: int) -> np.ndarray:
    """Blur circle diameters in pixels of points at ``depth`` (along the view axis, scene units) through a thin
    lens of diameter ``aperture`` focused at ``focus``, on an image ``height`` pixels tall with vertical ``fov``."""
    depth = np.asarray(depth, dtype=np.float64)
    pixels_per_unit = height / (2.0 * focus * np.tan(np.radians(fov) / 2.0))  # on the focus plane
    return aperture * np.abs(depth - focus) / depth * pixels_per_unit

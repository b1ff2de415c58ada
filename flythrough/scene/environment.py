"""The ``[look]``'s environment: an equirectangular radiance map around the scene and its diffuse light.

The map is linear radiance (a Radiance .hdr read by OpenCV, which decodes RGBE to float32 itself, or the
built-in "studio"), times ``environment_intensity``. Its frame: the top row is the scene's up; the centre column
looks along the rig's "right" (x for a y-up scene, as three.js maps equirectangular images), a quarter turn on
along its "front" (+z for y-up); ``environment_rotation`` turns it about up.

Diffuse light: the map projected onto the 9 real spherical harmonics up to order 2 (a sum over its pixels
weighted by their solid angles, in world coordinates), then Ramamoorthi and Hanrahan's (2001) quadratic form of
the irradiance, E(n) = n^T M n with n = (x, y, z, 1), one (4, 4) M per colour: exact for constant and linear
environments, within a few percent for any (the order-2 band keeps 99 % of a Lambertian surface's response).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from flythrough.errors import SceneError

#: Rows of the map the irradiance is projected from (a larger map is first averaged down to this).
_PROJECTION_ROWS = 256
#: Rows of the built-in studio map.
_STUDIO_ROWS = 256
# Ramamoorthi and Hanrahan's constants of the irradiance's quadratic form.
_C1, _C2, _C3, _C4, _C5 = 0.429043, 0.511664, 0.743125, 0.886227, 0.247708


@dataclass(eq=False)
class Environment:
    """radiance : (h, w, 3) float32 linear, rows from up to down; to_world : (3, 3), columns the map's axes
    (the centre column's direction, a quarter turn on, up) in world coordinates; irradiance : (3, 4, 4)."""

    radiance: np.ndarray
    to_world: np.ndarray
    irradiance: np.ndarray


def padded(radiance: np.ndarray) -> np.ndarray:
    """An (h, w, 3) map with a row more above and below and a wrapped column either side, for
    :func:`sample_padded`."""
    rows = np.pad(radiance, ((1, 1), (0, 0), (0, 0)), mode="edge")
    return np.ascontiguousarray(np.concatenate([rows[:, -1:], rows, rows[:, :1]], axis=1))


def sample_padded(padded_map: np.ndarray, local: np.ndarray) -> np.ndarray:
    """The radiance (h, w, 3) float32 of a :func:`padded` map along map-frame ``local`` directions (h, w, 3)
    float32, bilinear between pixels, the longitude wrapping around."""
    h, w = padded_map.shape[0] - 2, padded_map.shape[1] - 2
    across, along, up = local[..., 0], local[..., 1], local[..., 2]
    # in the padded map: pixel centres at + 0.5
    x = np.arctan2(along, across) * np.float32(w / (2 * math.pi)) + np.float32(w / 2 + 0.5)
    y = np.arctan2(np.hypot(across, along), up) * np.float32(h / math.pi) + np.float32(0.5)
    return cv2.remap(padded_map, x, y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)


def load_environment(source: str | Path, *, intensity: float, rotation: float, up: np.ndarray,
                     right: np.ndarray) -> Environment:
    """The environment of ``source`` ("studio" or a .hdr path) times ``intensity``, turned ``rotation`` degrees
    about ``up`` from the frame whose centre column looks along ``right`` (both world (3,), orthogonal)."""
    radiance = studio_map(_STUDIO_ROWS) if str(source) == "studio" else read_hdr(Path(source))
    radiance = (radiance * np.float32(intensity)).astype(np.float32)
    to_world = map_frame(up, right, rotation)
    return Environment(radiance=radiance, to_world=to_world, irradiance=irradiance_matrices(radiance, to_world))


def read_hdr(path: Path) -> np.ndarray:
    """A Radiance .hdr file as (h, w, 3) float32 linear RGB, refused (naming it) when unreadable or not finite."""
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if image is None or image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.float32:
        raise SceneError(f"environment {path}: not a readable Radiance .hdr image (expected an RGBE "
                         f"equirectangular map, twice as wide as high)")
    if not np.isfinite(image).all() or (image < 0).any():
        raise SceneError(f"environment {path}: holds negative or non-finite radiance")
    return np.ascontiguousarray(image[..., ::-1])


def map_frame(up: np.ndarray, right: np.ndarray, rotation: float) -> np.ndarray:
    """(3, 3) columns: the map's centre-column direction, the direction a quarter turn on, and up, in world
    coordinates, the first two turned ``rotation`` degrees about up (right-handed)."""
    up = np.asarray(up, dtype=np.float64) / np.linalg.norm(up)
    right = np.asarray(right, dtype=np.float64) / np.linalg.norm(right)
    front = np.cross(right, up)
    angle = math.radians(rotation)
    across = np.cross(up, right)  # right turned a quarter about up
    turned = math.cos(angle) * right + math.sin(angle) * across
    turned_front = math.cos(angle) * front + math.sin(angle) * np.cross(up, front)
    return np.stack([turned, turned_front, up], axis=1)


def pixel_directions(h: int, w: int) -> tuple[np.ndarray, np.ndarray]:
    """The map-frame directions (h, w, 3) of an h x w map's pixel centres and their solid angles (h, 1)."""
    theta = (np.arange(h) + 0.5) / h * math.pi  # from up
    phi = ((np.arange(w) + 0.5) / w - 0.5) * 2 * math.pi  # 0 at the centre column
    sin_t = np.sin(theta)[:, None]
    local = np.stack([sin_t * np.cos(phi)[None, :], sin_t * np.sin(phi)[None, :],
                      np.broadcast_to(np.cos(theta)[:, None], (h, w))], axis=-1)
    return local, (2 * math.pi / w) * (math.pi / h) * sin_t


def irradiance_matrices(radiance: np.ndarray, to_world: np.ndarray) -> np.ndarray:
    """(3, 4, 4) the irradiance's quadratic form per colour, in world coordinates (see the module)."""
    h, w = radiance.shape[:2]
    if h > _PROJECTION_ROWS:
        radiance = cv2.resize(radiance, (max(1, round(w * _PROJECTION_ROWS / h)), _PROJECTION_ROWS),
                              interpolation=cv2.INTER_AREA)
        h, w = radiance.shape[:2]
    local, solid = pixel_directions(h, w)
    x, y, z = np.moveaxis(local @ to_world.T, -1, 0)
    basis = np.stack([np.full_like(x, 0.282095), 0.488603 * y, 0.488603 * z, 0.488603 * x, 1.092548 * x * y,
                      1.092548 * y * z, 0.315392 * (3 * z * z - 1), 1.092548 * x * z, 0.546274 * (x * x - y * y)])
    coefficients = np.einsum("khw,hwc->kc", basis * solid[None], radiance.astype(np.float64))
    l00, l1m1, l10, l11, l2m2, l2m1, l20, l21, l22 = coefficients
    return np.stack([np.array([
        [_C1 * l22[c], _C1 * l2m2[c], _C1 * l21[c], _C2 * l11[c]],
        [_C1 * l2m2[c], -_C1 * l22[c], _C1 * l2m1[c], _C2 * l1m1[c]],
        [_C1 * l21[c], _C1 * l2m1[c], _C3 * l20[c], _C2 * l10[c]],
        [_C2 * l11[c], _C2 * l1m1[c], _C2 * l10[c], _C4 * l00[c] - _C5 * l20[c]],
    ]) for c in range(3)])


def _smooth(edge0: float, edge1: float, value: np.ndarray) -> np.ndarray:
    t = np.clip((value - edge0) / (edge1 - edge0), 0.0, 1.0)
    return t * t * (3 - 2 * t)


def studio_map(rows: int) -> np.ndarray:
    """The built-in studio: a dim floor, a soft grey cyclorama brightening upwards, a large warm key soft box
    up and to the front-left, a cooler fill box opposite and a strip overhead (h = rows, w = 2 rows, float32)."""
    local, _ = pixel_directions(rows, 2 * rows)
    elevation = np.degrees(np.arcsin(np.clip(local[..., 2], -1.0, 1.0)))
    azimuth = np.degrees(np.arctan2(local[..., 1], local[..., 0]))
    sky = 0.06 + (0.22 + 0.18 * np.clip(elevation, 0, 90) / 90) * _smooth(-4.0, 4.0, elevation)
    radiance = np.repeat(sky[..., None], 3, axis=-1)
    for centre_az, centre_el, half_az, half_el, colour in (
        (-50.0, 35.0, 22.0, 14.0, (5.0, 4.7, 4.3)),  # key
        (130.0, 20.0, 18.0, 10.0, (1.3, 1.4, 1.55)),  # fill
    ):
        off_az = np.abs((azimuth - centre_az + 180.0) % 360.0 - 180.0)
        box = _smooth(half_az, half_az - 4.0, off_az) * _smooth(half_el, half_el - 4.0, np.abs(elevation - centre_el))
        radiance += box[..., None] * np.asarray(colour)
    radiance += (_smooth(72.0, 78.0, elevation) * 1.5)[..., None]  # overhead strip
    return radiance.astype(np.float32)

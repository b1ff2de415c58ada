"""The look's CPU references: the rules the GPU post pass (flythrough/gl/post.py, shaders/post.frag) must
reproduce within a level in 255, in numpy, as the renderer applied them before the pass moved to the GPU.

- :func:`tone_map`: scene-referred linear light (any value >= 0) -> display linear light in [0, 1], the published
  curves constant for constant: ``aces`` three.js's ``ACESFilmicToneMapping`` (Stephen Hill's fit of the ACES RRT +
  ODT, the input scaled by 1 / 0.6), ``agx`` three.js's ``AgXToneMapping`` (Troy Sobotka's AgX as Blender ships it,
  Benjamin Wrensch's minimal fit via Filament) in Rec. 2020 primaries, ``neutral`` Khronos PBR Neutral; after
  ``exposure`` stops (``2 ** exposure``, three.js's ``toneMappingExposure``), in float32.
- :func:`eye_dome_factor`: Boucheny's eye-dome lighting from a depth image: each pixel's log2 depth against 8
  neighbours ``radius`` pixels away (every 45 degrees), the mean excess darkening by ``exp(-SCALE * strength * r)``;
  the background and the border count as far away.
- :func:`environment_lookup` and :func:`view_directions`: an equirectangular map along each pixel's view ray
  (the renderer's own bilinear remap on the padded map, flythrough.scene.environment).
- :func:`finish`: a linear frame (premultiplied by coverage) over its background (or the environment), tone-mapped
  and encoded to sRGB bytes once.
"""

from __future__ import annotations

import numpy as np

from flythrough.gl.post import DOME_SCALE, view_rays
from flythrough.render.accumulate import DECODE, encode
from flythrough.scene.environment import padded, sample_padded

_FAR = 1e4  # the log2 depth of the background and the border: deeper than any neighbour

#: The tone mapping curves by name ("none" clips at 1).
TONE_MAPPINGS = ("none", "aces", "agx", "neutral")

# three.js's GLSL mat3 constructors are column-major; these are the same matrices as rows (M @ rgb).
_ACES_IN = np.array([[0.59719, 0.35458, 0.04823], [0.07600, 0.90834, 0.01566], [0.02840, 0.13383, 0.83777]])
_ACES_OUT = np.array([[1.60475, -0.53108, -0.07367], [-0.10208, 1.10813, -0.00605], [-0.00327, -0.07276, 1.07602]])
_REC2020_TO_SRGB = np.array([[1.6605, -0.5876, -0.0728], [-0.1246, 1.1329, -0.0083], [-0.0182, -0.1006, 1.1187]])
_AGX_INSET = np.array([[0.856627153315983, 0.0951212405381588, 0.0482516061458583],
                       [0.137318972929847, 0.761241990602591, 0.101439036467562],
                       [0.11189821299995, 0.0767994186031903, 0.811302368396859]])
_AGX_OUTSET_INV = np.array([[0.899796955911611, 0.0871996192028351, 0.013003424885555],
                            [0.11142098895748, 0.875575586156966, 0.0130034248855548],
                            [0.11142098895748, 0.0871996192028349, 0.801379391839686]])
_AGX_MIN_EV, _AGX_MAX_EV = -12.47393, 4.026069


def _apply(matrix: np.ndarray, rgb: np.ndarray) -> np.ndarray:
    return rgb @ matrix.T.astype(rgb.dtype)


def _aces(rgb: np.ndarray) -> np.ndarray:
    v = _apply(_ACES_IN, rgb / 0.6)
    v = (v * (v + 0.0245786) - 0.000090537) / (v * (0.983729 * v + 0.4329510) + 0.238081)
    return _apply(_ACES_OUT, v)


def _agx(rgb: np.ndarray) -> np.ndarray:
    v = np.maximum(_apply(np.linalg.inv(_REC2020_TO_SRGB), rgb), 0.0)
    v = np.log2(np.maximum(_apply(_AGX_INSET, v), 1e-10))
    x = np.clip((v - _AGX_MIN_EV) / (_AGX_MAX_EV - _AGX_MIN_EV), 0.0, 1.0)
    x2 = x * x
    x4 = x2 * x2
    v = 15.5 * x4 * x2 - 40.14 * x4 * x + 31.96 * x4 - 6.868 * x2 * x + 0.4298 * x2 + 0.1191 * x - 0.00232
    v = np.maximum(_apply(np.linalg.inv(_AGX_OUTSET_INV), v), 0.0) ** 2.2
    return _apply(_REC2020_TO_SRGB, v)


def _neutral(rgb: np.ndarray) -> np.ndarray:
    start, desaturation = 0.8 - 0.04, 0.15
    x = rgb.min(axis=-1, keepdims=True)
    colour = rgb - np.where(x < 0.08, x - 6.25 * x * x, 0.04)
    peak = colour.max(axis=-1, keepdims=True)
    d = 1.0 - start
    new_peak = 1.0 - d * d / (peak + d - start)
    compressed = colour * (new_peak / np.where(peak > 0, peak, 1.0))
    g = 1.0 - 1.0 / (desaturation * (peak - new_peak) + 1.0)
    compressed = compressed + (new_peak - compressed) * g
    return np.where(peak < start, colour, compressed)


_CURVES = {"none": lambda rgb: rgb, "aces": _aces, "agx": _agx, "neutral": _neutral}


def tone_map(linear: np.ndarray, curve: str, exposure: float = 0.0) -> np.ndarray:
    """(..., 3) linear light -> float32 display linear light in [0, 1] by ``curve`` after ``exposure`` stops."""
    if curve not in _CURVES:
        raise ValueError(f"tone mapping {curve!r}: expected one of {', '.join(TONE_MAPPINGS)}")
    rgb = np.maximum(np.asarray(linear, dtype=np.float32), np.float32(0.0)) * np.float32(2.0 ** float(exposure))
    return np.clip(_CURVES[curve](rgb), 0.0, 1.0).astype(np.float32)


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
    factor = np.exp(np.float32(-DOME_SCALE * strength / 8.0) * response)
    return np.where(hit, factor, np.float32(1.0)).astype(np.float32)


def environment_lookup(environment: object, directions: np.ndarray) -> np.ndarray:
    """The radiance (h, w, 3) float32 of a :class:`flythrough.scene.environment.Environment` seen along world
    ``directions`` (h, w, 3), bilinear between pixels (OpenCV's remap on the padded map)."""
    local = np.asarray(directions, dtype=np.float32) @ environment.to_world.astype(np.float32)
    return sample_padded(padded(environment.radiance), local)


def view_directions(scene: object, height: int, width: int) -> np.ndarray:
    """(height, width, 3) float32 world directions (not unit) through the pixel centres of a pyrender scene's main
    camera, from :func:`flythrough.gl.post.view_rays`' ray at NDC (0, 0) and its steps."""
    node = scene.main_camera_node
    centre, across, down = view_rays(node.camera.get_projection_matrix(width, height), scene.get_pose(node))
    x = ((np.arange(width) + 0.5) * (2.0 / width) - 1.0).astype(np.float32)[None, :, None]
    y = ((np.arange(height) + 0.5) * (2.0 / height) - 1.0).astype(np.float32)[:, None, None]
    return centre + x * across + y * down


def finish(rgba: np.ndarray, scene: object, *, alpha: bool) -> np.ndarray:
    """An HDR frame ((h, w, 4) linear light premultiplied by coverage) tone-mapped by the scene's look, over its
    background in linear light (or kept with its alpha), encoded to sRGB bytes once; the environment as
    background goes under it before the tone mapping, as the scene's camera sees it."""
    look = scene.look
    coverage = rgba[..., 3:]
    if look.background == "environment" and not alpha:
        behind = environment_lookup(scene.environment, view_directions(scene.pyrender, *rgba.shape[:2]))
        return encode(tone_map(rgba[..., :3] + behind * (np.float32(1.0) - coverage), look.tone_mapping,
                               look.exposure))
    colour = tone_map(rgba[..., :3] / np.maximum(coverage, np.float32(1e-6)), look.tone_mapping, look.exposure)
    if alpha:
        return np.concatenate([encode(colour), np.rint(coverage * np.float32(255.0)).astype(np.uint8)], axis=-1)
    background = DECODE[np.rint(np.asarray(scene.pyrender.bg_color[:3]) * 255.0).astype(np.int64)]
    return encode(colour * coverage + background * (np.float32(1.0) - coverage))


def eye_domed(color: np.ndarray, depth: np.ndarray, *, strength: float, radius: float) -> np.ndarray:
    """A view's colour ((h, w, 3|4) sRGB bytes, or float32 linear light premultiplied) darkened by
    :func:`eye_dome_factor` of its depth in linear light, alpha kept."""
    factor = eye_dome_factor(depth, strength=strength, radius=radius)
    shaded = color.copy()
    darker = factor < 1.0
    rgb, kept = shaded[darker, :3], factor[darker][:, None]
    shaded[darker, :3] = encode(DECODE[rgb] * kept) if rgb.dtype == np.uint8 else rgb * kept
    return shaded

"""Tone mapping: scene-referred linear light (any value >= 0) -> display-referred linear light in [0, 1].

Applied once per frame, after the sample accumulator has averaged the frame's samples in linear light and
before the one sRGB encoding, so highlights roll off instead of clipping to white. The curves are the
published ones, constant for constant:

- ``aces``: three.js's ``ACESFilmicToneMapping`` (Stephen Hill's fit of the ACES RRT + ODT, the input scaled by
  1 / 0.6 as three.js does for a brighter viewing environment);
- ``agx``: three.js's ``AgXToneMapping`` (Troy Sobotka's AgX as Blender ships it, the minimal fit by Benjamin
  Wrensch via Filament), in Rec. 2020 primaries;
- ``neutral``: Khronos PBR Neutral (KhronosGroup/ToneMapping, PBR_Neutral), which keeps base colours
  unchanged up to 0.76 and compresses only above.

``exposure`` is in EV stops: the linear light is multiplied by ``2 ** exposure`` first (three.js's
``toneMappingExposure``). "none" with exposure 0 is the identity; every curve is plain IEEE arithmetic in a
fixed order, so a frame stays byte-identical on every run; in float32 (7 digits: far below a level in 255, and
half the time of float64 on a 1280x720 frame).
"""

from __future__ import annotations

import numpy as np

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

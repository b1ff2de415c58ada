"""The environment's specular light: its map prefiltered by roughness, and the split sum's environment BRDF.

The split-sum approximation (Karis 2013, as three.js's PMREM, Filament and the glTF Sample Viewer use it): the
light a GGX surface reflects from an environment is the environment convolved with the GGX lobe about the
reflection direction R (taking N = V = R), times the BRDF's directional albedo F0 * A + B, a table over (n . v,
roughness). Both are computed here once, in numpy:

- :func:`prefiltered_levels`: the map as a mip chain of :data:`LEVELS` equirectangular levels, each half the
  size of the one before, level i convolved with the GGX lobe of perceptual roughness i / (LEVELS - 1) (level 0
  is the map itself: a mirror). The lobe is importance-sampled at a fixed Hammersley set (identical in every run),
  each sample read from an area-averaged pyramid of the map at the level its solid angle covers ("filtered
  importance sampling", Krivanek and Colbert 2008), so 64 to 512 samples a level leave no noise.
- :func:`brdf_table`: A and B for the glTF BRDF (GGX, the height-correlated Smith visibility, Schlick's
  Fresnel), importance-sampled.

The shader (:mod:`flythrough.gl.specular`) reads level roughness * (LEVELS - 1) along R.
"""

from __future__ import annotations

import functools
import math

import cv2
import numpy as np

from flythrough.gl.specular import LEVELS, SpecularLight
from flythrough.scene.environment import Environment, padded, pixel_directions, sample_padded

#: Rows of level 0: the map's rows up to this, as a power of two (its finest reflections).
_MAX_ROWS = 512
_MIN_ROWS = 256
#: Hammersley samples of each blurred level's lobe (levels 1 to LEVELS - 1; the wider lobes take more, on
#: smaller levels).
_SAMPLES = (64, 128, 256, 512, 512)
#: Table size (n . v and roughness) and samples per entry of the environment BRDF.
_TABLE = 32
_TABLE_SAMPLES = 1024


@functools.lru_cache(maxsize=4)
def specular_light(environment: Environment) -> SpecularLight:
    """The prefiltered chain, the map's frame and the BRDF table of ``environment`` (once per environment and
    process: a few tenths of a second)."""
    return SpecularLight(levels=tuple(prefiltered_levels(environment.radiance)), frame=environment.to_world,
                         brdf=brdf_table(_TABLE))


def _hammersley(count: int) -> tuple[np.ndarray, np.ndarray]:
    """(count,) the Hammersley points' two coordinates in [0, 1): i / count and the bits of i reversed."""
    index = np.arange(count, dtype=np.uint32)
    bits = index.copy()
    bits = ((bits << 16) | (bits >> 16)) & 0xFFFFFFFF
    bits = ((bits & 0x55555555) << 1) | ((bits & 0xAAAAAAAA) >> 1)
    bits = ((bits & 0x33333333) << 2) | ((bits & 0xCCCCCCCC) >> 2)
    bits = ((bits & 0x0F0F0F0F) << 4) | ((bits & 0xF0F0F0F0) >> 4)
    bits = ((bits & 0x00FF00FF) << 8) | ((bits & 0xFF00FF00) >> 8)
    return (index + 0.5) / count, bits.astype(np.float64) / 2.0**32


def _ggx_half_cosines(alpha: float | np.ndarray, u: np.ndarray) -> np.ndarray:
    """cos(theta_h) of GGX half vectors importance-sampled at ``u`` (the distribution D(h) (n . h))."""
    return np.sqrt((1.0 - u) / (1.0 + (alpha * alpha - 1.0) * u))


def _ggx(alpha: float, cos_h: np.ndarray) -> np.ndarray:
    """The GGX (Trowbridge-Reitz) normal distribution D at cos(theta_h)."""
    a2 = alpha * alpha
    return a2 / (math.pi * ((a2 - 1.0) * cos_h * cos_h + 1.0) ** 2)


def _level_rows(rows: int) -> int:
    return int(np.clip(2 ** math.ceil(math.log2(max(rows, 1))), _MIN_ROWS, _MAX_ROWS))


def prefiltered_levels(radiance: np.ndarray) -> list[np.ndarray]:
    """:data:`LEVELS` maps (h >> i, 2 h >> i, 3) float32, level i the map ``radiance`` (h, w, 3; map frame)
    convolved with the GGX lobe of roughness i / (LEVELS - 1), weighted by n . l (see the module)."""
    rows = _level_rows(radiance.shape[0])
    base = cv2.resize(np.asarray(radiance, dtype=np.float32), (2 * rows, rows),
                      interpolation=cv2.INTER_AREA if radiance.shape[0] > rows else cv2.INTER_LINEAR)
    pyramid = [base]
    while pyramid[-1].shape[0] > 2:
        finer = pyramid[-1]
        pyramid.append(cv2.resize(finer, (finer.shape[1] // 2, finer.shape[0] // 2), interpolation=cv2.INTER_AREA))
    sources = [padded(level) for level in pyramid]
    pixel_solid = 4 * math.pi / base.shape[0] / base.shape[1]
    levels = [base]
    for i in range(1, LEVELS):
        alpha = (i / (LEVELS - 1)) ** 2
        u, v = _hammersley(_SAMPLES[i - 1])
        normals, _ = pixel_directions(rows >> i, 2 * rows >> i)
        cos_h = _ggx_half_cosines(alpha, u)
        sin_h = np.sqrt(1.0 - cos_h * cos_h)
        cos_l = 2.0 * cos_h * cos_h - 1.0  # n . l with n = v: l is v mirrored about h
        keep = cos_l > 0
        # the solid angle a sample stands for against a level-0 pixel's: the pyramid level to read it from
        # (without GPU Gems' one level more: the area-averaged pyramid already flattens the slopes it keeps)
        sample_solid = 4.0 / (len(u) * _ggx(alpha, cos_h[keep]))
        lods = np.clip(0.5 * np.log2(sample_solid / pixel_solid), 0.0, len(sources) - 1.0)
        levels.append(_convolved(sources, normals, cos_h[keep], sin_h[keep], v[keep], cos_l[keep], lods))
    return levels


def _convolved(sources: list[np.ndarray], normals: np.ndarray, cos_h: np.ndarray, sin_h: np.ndarray,
               turn: np.ndarray, cos_l: np.ndarray, lods: np.ndarray) -> np.ndarray:
    """The n . l weighted mean over the samples (k,) of the radiance along l = 2 (n . h) h - n about each of
    ``normals`` (h, w, 3), read at pyramid level ``lods`` (between the two nearest levels of ``sources``)."""
    helper = np.where(np.abs(normals[..., 2:3]) < 0.999, [0.0, 0.0, 1.0], [1.0, 0.0, 0.0])
    tangent = np.cross(helper, normals)
    tangent /= np.linalg.norm(tangent, axis=-1, keepdims=True)
    bitangent = np.cross(normals, tangent)
    total = np.zeros(normals.shape, dtype=np.float64)
    phi = 2 * math.pi * turn
    for ch, sh, c, s, lod, weight in zip(cos_h, sin_h, np.cos(phi), np.sin(phi), lods, cos_l, strict=True):
        # l in the (tangent, bitangent, normal) frame: h = (sh c, sh s, ch), l = 2 ch h - (0, 0, 1)
        local = (tangent * (2 * ch * sh * c) + bitangent * (2 * ch * sh * s) + normals * weight).astype(np.float32)
        low = int(lod)
        high, part = min(low + 1, len(sources) - 1), lod - low
        sample = (1.0 - part) * sample_padded(sources[low], local) + part * sample_padded(sources[high], local)
        total += weight * sample
    return (total / cos_l.sum()).astype(np.float32)


def _smith_correlated(alpha: np.ndarray, cos_v: np.ndarray, cos_l: np.ndarray) -> np.ndarray:
    """The height-correlated Smith visibility V = G / (4 (n . l)(n . v)) of GGX (the glTF specification's)."""
    a2 = alpha * alpha
    return 0.5 / (cos_l * np.sqrt(cos_v * cos_v * (1 - a2) + a2) + cos_v * np.sqrt(cos_l * cos_l * (1 - a2) + a2))


@functools.cache
def brdf_table(size: int) -> np.ndarray:
    """(size, size, 2) float32 (A, B) of the split sum at n . v = (j + 0.5) / size (columns) and perceptual
    roughness (k + 0.5) / size (rows): the GGX BRDF's directional albedo is F0 * A + B."""
    centres = (np.arange(size) + 0.5) / size
    cos_v = centres[None, :, None]
    alpha = (centres ** 2)[:, None, None]
    u, turn = _hammersley(_TABLE_SAMPLES)
    cos_h = _ggx_half_cosines(alpha, u)
    sin_h = np.sqrt(1.0 - cos_h * cos_h)
    sin_v = np.sqrt(1.0 - cos_v * cos_v)
    # v in the plane x-z; h = (sin_h cos phi, sin_h sin phi, cos_h)
    v_dot_h = sin_v * sin_h * np.cos(2 * math.pi * turn) + cos_v * cos_h
    cos_l = 2.0 * v_dot_h * cos_h - cos_v
    lit = (cos_l > 0) & (v_dot_h > 0)
    safe_l = np.where(lit, cos_l, 1.0)
    # the estimator of the BRDF times n . l over the half vectors' pdf D (n . h) / (4 (v . h))
    weight = np.where(lit, _smith_correlated(alpha, cos_v, safe_l) * safe_l * 4.0 * v_dot_h / cos_h, 0.0)
    fresnel = (1.0 - np.clip(v_dot_h, 0.0, 1.0)) ** 5
    return np.stack([(weight * (1 - fresnel)).mean(axis=-1), (weight * fresnel).mean(axis=-1)],
                    axis=-1).astype(np.float32)

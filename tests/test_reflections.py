"""The environment's specular light in numpy: its prefiltered chain against the GGX lobe's closed response to a
linear environment, and the split sum's BRDF table against a quadrature of the glTF BRDF over the hemisphere."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from flythrough.gl.specular import LEVELS
from flythrough.scene.environment import pixel_directions
from flythrough.scene.reflections import brdf_table, prefiltered_levels


def _hemisphere(steps: int = 1500) -> tuple[np.ndarray, np.ndarray]:
    """Directions (steps, steps, 3) of a midpoint grid over the hemisphere about +z and their solid angles."""
    theta = (np.arange(steps) + 0.5) / steps * math.pi / 2
    phi = (np.arange(steps) + 0.5) / steps * 2 * math.pi
    t, p = np.meshgrid(theta, phi, indexing="ij")
    directions = np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], axis=-1)
    return directions, np.sin(t) * (math.pi / 2 / steps) * (2 * math.pi / steps)


def _ggx(alpha: float, cos_h: np.ndarray) -> np.ndarray:
    a2 = alpha * alpha
    return a2 / (math.pi * ((a2 - 1) * cos_h * cos_h + 1) ** 2)


def _lobe_response(roughness: float) -> float:
    """How much of a linear environment's slope a level keeps: the lobe's n . l weighted mean of n . l, the lobe
    about n = v the distribution of l = v mirrored about GGX half vectors (density D(h) / 4 per solid angle)."""
    if roughness == 0.0:
        return 1.0
    light, solid = _hemisphere()
    h = light + np.array([0.0, 0.0, 1.0])
    cos_h = h[..., 2] / np.linalg.norm(h, axis=-1)
    density = _ggx(roughness**2, cos_h) / 4 * solid
    return float((density * light[..., 2] ** 2).sum() / (density * light[..., 2]).sum())


def _albedo(cos_v: float, roughness: float, f0: float) -> float:
    """The glTF metallic-roughness BRDF's specular directional albedo: GGX, the height-correlated Smith
    visibility and Schlick's Fresnel of F0, integrated over the hemisphere."""
    light, solid = _hemisphere()
    v = np.array([math.sqrt(1 - cos_v * cos_v), 0.0, cos_v])
    h = (light + v) / np.linalg.norm(light + v, axis=-1, keepdims=True)
    a2 = roughness**4
    cos_l = light[..., 2]
    visibility = 0.5 / (cos_l * np.sqrt(cos_v**2 * (1 - a2) + a2) + cos_v * np.sqrt(cos_l**2 * (1 - a2) + a2))
    fresnel = f0 + (1 - f0) * (1 - h @ v) ** 5
    return float((_ggx(roughness**2, h[..., 2]) * visibility * fresnel * cos_l * solid).sum())


def test_a_linear_environment_keeps_its_mean_and_loses_the_slope_the_lobe_averages_away():
    """L(d) = a + b (d . w): by the lobe's symmetry about n, level i holds a + b k_i (n . w), k_i the lobe's
    mean n . l (1 for the mirror, falling with roughness)."""
    rows = 128
    local, _ = pixel_directions(rows, 2 * rows)
    w = np.array([0.48, 0.36, 0.8])
    a, b = np.array([1.0, 0.6, 0.8]), np.array([0.5, -0.4, 0.6])
    radiance = (a + b * (local @ w)[..., None]).astype(np.float32)
    levels = prefiltered_levels(radiance)
    assert len(levels) == LEVELS
    responses = [_lobe_response(i / (LEVELS - 1)) for i in range(LEVELS)]
    assert all(later < earlier for earlier, later in itertools.pairwise(responses))
    for i, level in enumerate(levels):
        assert level.shape == (256 >> i, 512 >> i, 3)
        normals, _ = pixel_directions(*level.shape[:2])
        expected = a + b * responses[i] * (normals @ w)[..., None]
        assert np.abs(level - expected).max() <= 0.02 * np.abs(b).max(), i


def test_a_constant_environment_stays_constant_at_every_level():
    levels = prefiltered_levels(np.full((16, 32, 3), 0.7, dtype=np.float32))
    assert all(np.allclose(level, 0.7, rtol=1e-5) for level in levels)


@pytest.mark.parametrize(("column", "row"), [(0, 31), (31, 31), (16, 16), (2, 20), (31, 5), (5, 5)])
def test_the_brdf_table_is_the_brdfs_directional_albedo(column, row):
    """F0 * A + B at each cell's (n . v, roughness) against the hemisphere's quadrature, for F0 = 1 and 0."""
    table = brdf_table(32)
    cos_v, roughness = (column + 0.5) / 32, (row + 0.5) / 32
    a, b = table[row, column]
    assert a + b == pytest.approx(_albedo(cos_v, roughness, 1.0), abs=0.025)
    assert b == pytest.approx(_albedo(cos_v, roughness, 0.0), abs=0.003)

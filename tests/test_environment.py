"""The [look]'s environment: its irradiance against closed forms, its look-up against its own pixels, the spec's
refusals, and rendered frames: a sphere lit by a constant and by a two-colour environment, the environment behind
the scene."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
import trimesh
from cli_helpers import run_cli
from look_reference import environment_lookup
from render_helpers import needs_gl

from flythrough.errors import SpecError
from flythrough.render.accumulate import DECODE
from flythrough.scene.environment import irradiance_matrices, load_environment, map_frame, pixel_directions

Y_UP, X = np.array([0.0, 1.0, 0.0]), np.array([1.0, 0.0, 0.0])


def _irradiance(matrices: np.ndarray, normal: np.ndarray) -> np.ndarray:
    n = np.append(normal, 1.0)
    return np.array([n @ m @ n for m in matrices])


def _write_hdr(path, rgb: np.ndarray) -> None:
    assert cv2.imwrite(str(path), np.ascontiguousarray(rgb[..., ::-1], dtype=np.float32))


def test_a_linear_environment_gives_its_closed_form_irradiance():
    """L(d) = a + b (d . w) lights a normal n with E = pi a + (2 pi / 3) b (n . w): order 2 holds it exactly."""
    frame = map_frame(Y_UP, X, 0.0)
    local, _ = pixel_directions(128, 256)
    w = np.array([0.36, 0.48, 0.8])
    a, b = np.array([0.5, 1.0, 2.0]), np.array([0.3, -0.6, 1.5])
    radiance = (a + b * (local @ frame.T @ w)[..., None]).astype(np.float32)
    matrices = irradiance_matrices(radiance, frame)
    for normal in (w, -w, Y_UP, X, np.array([0.0, 0.6, -0.8])):
        expected = math.pi * a + 2 * math.pi / 3 * b * (normal @ w)
        assert np.allclose(_irradiance(matrices, normal), expected, rtol=1e-3, atol=1e-3)


def test_the_map_frame_and_its_rotation():
    """The centre column looks along +x for a y-up scene, a quarter turn on along +z (three.js's layout); turned
    90 degrees about up, +x goes to -z."""
    assert np.allclose(map_frame(Y_UP, X, 0.0), np.column_stack([X, [0, 0, 1], Y_UP]))
    assert np.allclose(map_frame(Y_UP, X, 90.0)[:, 0], [0.0, 0.0, -1.0])


def test_the_look_up_returns_each_pixel_along_its_own_direction(tmp_path):
    rng = np.random.default_rng(3)
    image = rng.uniform(0.0, 4.0, (32, 64, 3)).astype(np.float32)
    _write_hdr(tmp_path / "noise.hdr", image)
    environment = load_environment(tmp_path / "noise.hdr", intensity=2.0, rotation=30.0, up=Y_UP, right=X)
    local, _ = pixel_directions(32, 64)
    got = environment_lookup(environment, local @ environment.to_world.T)
    assert np.allclose(got, environment.radiance, rtol=1e-5, atol=1e-4)  # float32 directions
    stored = cv2.imread(str(tmp_path / "noise.hdr"), cv2.IMREAD_UNCHANGED)[..., ::-1]  # RGBE's 8-bit mantissas
    assert np.array_equal(environment.radiance, 2.0 * stored)


def test_the_studio_is_brighter_above_than_below_and_lights_everything():
    environment = load_environment("studio", intensity=1.0, rotation=0.0, up=Y_UP, right=X)
    above, below = (_irradiance(environment.irradiance, n) for n in (Y_UP, -Y_UP))
    assert (above > 2 * below).all() and (below > 0).all()


def test_an_unreadable_hdr_is_refused_naming_it(tmp_path):
    from flythrough.errors import SceneError

    (tmp_path / "bad.hdr").write_bytes(b"not an image")
    with pytest.raises(SceneError, match=r"bad\.hdr: not a readable Radiance \.hdr"):
        load_environment(tmp_path / "bad.hdr", intensity=1.0, rotation=0.0, up=Y_UP, right=X)


@pytest.mark.parametrize(("look", "words"), [
    ({"environment": "missing.hdr"}, ["environment", "not found"]),
    ({"environment": "sky.exr"}, ["environment", ".hdr"]),
    ({"background": "environment"}, ["background", "environment"]),
    ({"environment_intensity": -1}, ["environment_intensity"]),
])
def test_bad_environment_fields_are_named(tmp_path, look, words):
    from flythrough.spec import parse_spec

    with pytest.raises(SpecError) as caught:
        parse_spec({"scene": {"builtin": "shapes"}, "output": {"frames": 1},
                    "path": {"position": {"keys": [[0, 0, 5], [1, 0, 5]]}}, "look": look},
                   source=tmp_path / "shot.toml")
    assert all(word in str(caught.value) for word in words), str(caught.value)


def test_the_environment_behind_a_panorama_is_refused(tmp_path):
    spec = _spec(tmp_path, 'environment = "studio"\nbackground = "environment"',
                 camera='projection = "equirectangular"')
    result = run_cli("render", spec, "-o", tmp_path / "out", "--quiet")
    assert result.returncode == 2 and "look.background" in result.stderr and "Traceback" not in result.stderr
    assert not (tmp_path / "out").exists()


def _spec(tmp_path, look: str, *, camera: str = "fov = 40", size: int = 96) -> object:
    """A white Lambertian sphere of radius 0.5 at the origin, no lights, filmed from (0, 0, 5) at 40 degrees
    (``camera``: [camera] fields instead)."""
    ball = trimesh.creation.icosphere(subdivisions=4, radius=0.5)
    ball.visual = trimesh.visual.TextureVisuals(material=trimesh.visual.material.PBRMaterial(
        baseColorFactor=[255, 255, 255, 255], metallicFactor=0.0, roughnessFactor=1.0))
    trimesh.Scene([ball]).export(tmp_path / "ball.glb")
    spec = tmp_path / "ball.toml"
    spec.write_text(f'[look]\n{look}\n\n[scene]\nmesh = "ball.glb"\nlights = false\nambient = 0.0\n'
                    f'background = [0.2, 0.4, 0.6]\n\n[output]\nwidth = {size}\nheight = {size}\nduration = 1.0\n'
                    f'fps = 1.0\n\n'
                    f'[camera]\n{camera}\n[path]\ntarget = [0, 0, 0]\n\n[path.position]\n'
                    f'keys = [[0, 0, 5], [0, 0, 4]]\n', encoding="utf-8")
    return spec


def _rendered(tmp_path, spec) -> np.ndarray:
    from PIL import Image

    result = run_cli("render", spec, "-o", tmp_path / "out", "--quiet")
    assert result.returncode == 0, result.stderr
    return np.asarray(Image.open(tmp_path / "out" / "frame_000000.png"))[..., :3]


def _inner_ball(size: int) -> np.ndarray:
    """The pixels well inside the sphere's disc (its edges mixed with the background left out)."""
    focal = 0.5 * size / math.tan(math.radians(20.0))
    disc = focal * 0.5 / math.sqrt(5.0**2 - 0.5**2)  # the silhouette's radius in pixels
    rows, columns = np.mgrid[:size, :size] + 0.5 - size / 2
    return np.hypot(rows, columns) < disc - 2


def _rays(size: int) -> np.ndarray:
    """(size, size, 3) the unit view direction through each pixel's centre of :func:`_spec`'s camera (at +z looking
    down -z, image right +x and up +y, 40 degrees)."""
    half = math.tan(math.radians(20.0))
    v, u = (np.mgrid[:size, :size] + 0.5) / size * 2 - 1
    ray = np.stack([u * half, -v * half, -np.ones_like(u)], axis=-1)
    return ray / np.linalg.norm(ray, axis=-1, keepdims=True)


def _sphere_normals(size: int) -> np.ndarray:
    """(size, size, 3) the normal of the sphere of :func:`_spec` each pixel's ray meets, nan off it."""
    ray = _rays(size)
    origin = np.array([0.0, 0.0, 5.0])
    b = ray @ origin
    with np.errstate(invalid="ignore"):
        t = -b - np.sqrt(b * b - (origin @ origin - 0.25))
    return (origin + t[..., None] * ray) / 0.5


class TestRendered:
    pytestmark = needs_gl

    def test_a_constant_environment_lights_a_white_sphere_uniformly_at_its_radiance(self, tmp_path):
        _write_hdr(tmp_path / "grey.hdr", np.full((16, 32, 3), 0.5, dtype=np.float32))
        image = _rendered(tmp_path, _spec(tmp_path, 'environment = "grey.hdr"\nenvironment_intensity = 1.2'))
        linear = DECODE[image[_inner_ball(96)]]
        assert np.abs(linear / 0.6 - 1.0).max() <= 0.03, (linear.min(), linear.max())

    def test_a_two_colour_environment_lights_the_top_red_and_the_bottom_blue(self, tmp_path):
        """Radiance 1 red above the horizon, 1 blue below: a white normal n at elevation sin a = n . up gets
        (1 + n . up) / 2 of red and (1 - n . up) / 2 of blue (the hemisphere's irradiance over pi, which order 2
        holds exactly: a step's higher bands are odd and a Lambertian surface sees none of them)."""
        sky = np.zeros((16, 32, 3), dtype=np.float32)
        sky[:8, :, 0], sky[8:, :, 2] = 1.0, 1.0
        _write_hdr(tmp_path / "two.hdr", sky)
        image = _rendered(tmp_path, _spec(tmp_path, 'environment = "two.hdr"'))
        inner = _inner_ball(96)
        normal_up = _sphere_normals(96)[..., 1][inner]
        linear = DECODE[image[inner]]
        assert np.abs(linear[:, 0] - (1 + normal_up) / 2).max() <= 0.03
        assert np.abs(linear[:, 2] - (1 - normal_up) / 2).max() <= 0.03
        assert linear[:, 1].max() == 0.0
        top, bottom = normal_up > 0.5, normal_up < -0.5
        assert (linear[top, 0] > 2 * linear[top, 2]).all() and (linear[bottom, 2] > 2 * linear[bottom, 0]).all()

    def test_the_environment_shows_behind_the_scene_along_each_view_direction(self, tmp_path):
        rows, columns = 256, 512
        local, _ = pixel_directions(rows, columns)
        sky = np.stack([0.5 + 0.4 * local[..., 0], 0.5 + 0.4 * local[..., 1], 0.5 + 0.4 * local[..., 2]], axis=-1)
        _write_hdr(tmp_path / "smooth.hdr", sky.astype(np.float32))
        size = 96
        image = _rendered(tmp_path, _spec(tmp_path, 'environment = "smooth.hdr"\nbackground = "environment"',
                                          size=size)).astype(int)
        expected_linear = 0.5 + 0.4 * _rays(size)[..., [0, 2, 1]]  # the map's axes in a y-up world: x, z, y
        from flythrough.render.accumulate import encode

        expected = encode(expected_linear.astype(np.float32)).astype(int)
        outside = ~_inner_ball(size) & ~np.pad(np.ones((size - 2 * 30, size - 2 * 30), bool), 30)
        assert outside.sum() > 0.5 * size * size
        assert np.abs(image[outside] - expected[outside]).max() <= 2

    def test_the_environment_lights_a_fisheye_frame_assembled_from_several_views(self, tmp_path):
        spec = _spec(tmp_path, 'environment = "studio"', camera='projection = "fisheye"\nfisheye_fov = 180', size=64)
        assert _rendered(tmp_path, spec)[32, 32].max() > 40  # the sphere ahead, lit by the studio alone

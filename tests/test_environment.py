"""The [look]'s environment: its irradiance against closed forms, its look-up against its own pixels, the spec's
refusals, and rendered frames: a sphere lit by a constant and by a two-colour environment, the environment behind
the scene."""

from __future__ import annotations

import itertools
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


def _spec(tmp_path, look: str, *, camera: str = "fov = 40", size: int = 96, metallic: float = 0.0,
          roughness: float = 1.0, grey: int = 255) -> object:
    """A white Lambertian sphere of radius 0.5 at the origin (or of base colour ``grey``, ``metallic`` and
    ``roughness``), no lights, filmed from (0, 0, 5) at 40 degrees (``camera``: [camera] fields instead)."""
    _ball(tmp_path, metallic=metallic, roughness=roughness, grey=grey)
    spec = tmp_path / "ball.toml"
    spec.write_text(f'[look]\n{look}\n\n[scene]\nmesh = "ball.glb"\nlights = false\nambient = 0.0\n'
                    f'background = [0.2, 0.4, 0.6]\n\n[output]\nwidth = {size}\nheight = {size}\nduration = 1.0\n'
                    f'fps = 1.0\n\n'
                    f'[camera]\n{camera}\n[path]\ntarget = [0, 0, 0]\n\n[path.position]\n'
                    f'keys = [[0, 0, 5], [0, 0, 4]]\n', encoding="utf-8")
    return spec


def _ball(folder, *, metallic: float, roughness: float, grey: int) -> object:
    """ball.glb in ``folder``: :func:`_spec`'s sphere and material; its path."""
    ball = trimesh.creation.icosphere(subdivisions=5, radius=0.5)
    ball.visual = trimesh.visual.TextureVisuals(material=trimesh.visual.material.PBRMaterial(
        baseColorFactor=[grey, grey, grey, 255], metallicFactor=metallic, roughnessFactor=roughness))
    trimesh.Scene([ball]).export(folder / "ball.glb")
    return folder / "ball.glb"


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


def _reflected(size: int) -> np.ndarray:
    """(size, size, 3) the mirror direction of each pixel's ray off :func:`_spec`'s sphere (nan off it)."""
    ray, normal = _rays(size), _sphere_normals(size)
    return ray - 2 * (ray * normal).sum(axis=-1, keepdims=True) * normal


def _two_colour_sky() -> np.ndarray:
    """An environment of radiance 1 red above the horizon and 1 blue below."""
    sky = np.zeros((64, 128, 3), dtype=np.float32)
    sky[:32, :, 0], sky[32:, :, 2] = 1.0, 1.0
    return sky


def _reflecting(tmp_path, environment: str, *, size: int = 96, metallic: float = 1.0, roughness: float = 0.0,
                grey: int = 255, **look: float) -> np.ndarray:
    """(size, size, 3) uint8: :func:`_spec`'s sphere, camera and unlit scene in the ``environment`` (a file in
    ``tmp_path``) with the ``look``'s other fields, rendered in this process (as the CLI would: the same scene
    and pose, without a fresh interpreter's start-up)."""
    from PIL import Image
    from render_helpers import look_at, render_poses

    from flythrough.scene.scene import load_scene
    from flythrough.spec.look import Look

    folder = tmp_path / f"render{len(list(tmp_path.glob('render*')))}"
    folder.mkdir()
    scene = load_scene(_ball(folder, metallic=metallic, roughness=roughness, grey=grey), None, lights=False,
                       ambient=0.0, background=(0.2, 0.4, 0.6),
                       look=Look.model_validate({"environment": str(tmp_path / environment), **look}))
    render_poses(scene, look_at(np.array([[0.0, 0.0, 5.0]]), np.zeros((1, 3))), 40.0, width=size, height=size,
                 out_dir=folder / "out")
    return np.asarray(Image.open(folder / "out" / "frame_000000.png"))[..., :3]


class TestReflections:
    """Metal and dielectric spheres reflecting the environment (the split sum of flythrough.gl.specular)."""

    pytestmark = needs_gl

    def test_the_in_process_render_is_the_clis(self, tmp_path):
        _write_hdr(tmp_path / "two.hdr", _two_colour_sky())
        cli = _rendered(tmp_path, _spec(tmp_path, 'environment = "two.hdr"', metallic=1.0, roughness=0.3))
        assert np.array_equal(_reflecting(tmp_path, "two.hdr", roughness=0.3), cli)

    @pytest.mark.parametrize(("rotation", "intensity"), [(0.0, 1.0), (90.0, 1.5)])
    def test_a_mirror_sphere_shows_the_environment_in_each_pixels_reflection_direction(self, tmp_path, rotation,
                                                                                      intensity):
        """A white metal of roughness 0 (pyrender's least, 0.04): each pixel is the environment along the
        reflection of its ray off the sphere's analytic normal, turned by the rotation, times the intensity."""
        rows, columns = 256, 512
        local, _ = pixel_directions(rows, columns)
        sky = 0.5 + 0.4 * local
        _write_hdr(tmp_path / "smooth.hdr", sky.astype(np.float32))
        size = 128
        image = _reflecting(tmp_path, "smooth.hdr", size=size, environment_rotation=rotation,
                            environment_intensity=intensity).astype(int)
        inner = _inner_ball(size)
        mirrored = _reflected(size)[inner] @ map_frame(Y_UP, X, rotation)  # the map's axes
        from flythrough.render.accumulate import encode

        expected = encode((intensity * (0.5 + 0.4 * mirrored)).astype(np.float32)).astype(int)
        assert np.abs(image[inner] - expected).max() <= 3

    def test_a_sharp_edge_is_reflected_where_the_mirror_direction_crosses_it(self, tmp_path):
        """Red above the horizon, blue below: a mirror sphere's pixels are red where the reflection points 5
        degrees or more above the horizon and blue where 5 degrees below."""
        size = 128
        _write_hdr(tmp_path / "two.hdr", _two_colour_sky())
        image = _reflecting(tmp_path, "two.hdr", size=size)
        inner = _inner_ball(size)
        up = _reflected(size)[inner][:, 1]
        linear = DECODE[image[inner]]
        above, below = up > math.sin(math.radians(5)), up < -math.sin(math.radians(5))
        assert above.sum() > 200 and below.sum() > 200
        assert (linear[above, 0] > 0.95).all() and (linear[above, 2] < 0.05).all()
        assert (linear[below, 2] > 0.95).all() and (linear[below, 0] < 0.05).all()

    @pytest.mark.parametrize("roughness", [0.0, 0.3, 0.6, 1.0])
    def test_a_white_metal_in_a_constant_environment_is_at_its_radiance_at_any_roughness(self, tmp_path, roughness):
        """The white furnace: a metal of base colour 1 reflects all the light (the multiple-scattering term
        gives back what a rough microfacet surface's single bounce loses)."""
        _write_hdr(tmp_path / "grey.hdr", np.full((16, 32, 3), 0.5, dtype=np.float32))
        image = _reflecting(tmp_path, "grey.hdr", roughness=roughness, environment_intensity=1.2)
        linear = DECODE[image[_inner_ball(96)]]
        assert np.abs(linear / 0.6 - 1.0).max() <= 0.03, (linear.min(), linear.max())

    def test_a_grey_dielectric_adds_its_small_fresnel_reflection_to_its_diffuse_light(self, tmp_path):
        """Base colour c, metallic 0, in a constant L: the diffuse c L where the surface faces the camera plus
        a reflection of L times F = 4 % to 8 % (the Schlick Fresnel of F0 = 0.04 over a rough lobe), growing
        towards the rim."""
        _write_hdr(tmp_path / "grey.hdr", np.full((16, 32, 3), 0.5, dtype=np.float32))
        image = _reflecting(tmp_path, "grey.hdr", metallic=0.0, roughness=0.5, grey=128)
        base = 128 / 255  # glTF colour factors are linear
        linear = DECODE[image][..., 1]
        facing = np.nan_to_num(-(_sphere_normals(96) * _rays(96)).sum(axis=-1))  # n . v
        centre = linear[facing > 0.98]
        fresnel = (centre / 0.5 - base) / (1 - base)
        assert (fresnel > 0.03).all() and (fresnel < 0.08).all(), (fresnel.min(), fresnel.max())
        rim = linear[_inner_ball(96) & (facing < 0.65)]
        assert rim.mean() > centre.mean(), (rim.mean(), centre.mean())

    def test_the_reflections_contrast_falls_as_the_roughness_grows(self, tmp_path):
        """The two-colour environment on white metal: red above the horizon's reflection minus red below it,
        falling strictly from the mirror's 1 as the lobe widens."""
        size = 96
        inner = _inner_ball(size)
        up = _reflected(size)[inner][:, 1]
        _write_hdr(tmp_path / "two.hdr", _two_colour_sky())
        contrasts = []
        for roughness in (0.0, 0.25, 0.5, 0.75, 1.0):
            linear = DECODE[_reflecting(tmp_path, "two.hdr", size=size, roughness=roughness)[inner]]
            contrasts.append(linear[up > 0.3, 0].mean() - linear[up < -0.3, 0].mean())
        assert contrasts[0] > 0.95
        assert all(later < earlier - 0.02 for earlier, later in itertools.pairwise(contrasts)), contrasts

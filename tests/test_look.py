"""The [look]: tone mapping against the published curves, the spec section and its presets, crease angles, and
soft shadows against the analytic shadow of a sphere over a plane."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh
from cli_helpers import run_cli
from factory import shot, write_spec
from look_reference import TONE_MAPPINGS, finish, tone_map
from render_helpers import MESHES, needs_gl, needs_meshes

from flythrough.errors import SpecError
from flythrough.render.accumulate import encode
from flythrough.spec.look import PRESETS, Look


def _glsl_mat3(*columns: tuple[float, float, float]):
    """GLSL's ``mat3(c0, c1, c2) * v`` (column-major), written out: the published shaders' own layout."""
    return lambda v: tuple(sum(columns[j][i] * v[j] for j in range(3)) for i in range(3))


def _aces_three(rgb: tuple[float, float, float]) -> tuple[float, ...]:
    """three.js ACESFilmicToneMapping, transcribed per channel (toneMappingExposure = 1)."""
    into = _glsl_mat3((0.59719, 0.07600, 0.02840), (0.35458, 0.90834, 0.13383), (0.04823, 0.01566, 0.83777))
    out = _glsl_mat3((1.60475, -0.10208, -0.00327), (-0.53108, 1.10813, -0.07276), (-0.07367, -0.00605, 1.07602))
    v = into(tuple(c / 0.6 for c in rgb))
    v = tuple((x * (x + 0.0245786) - 0.000090537) / (x * (0.983729 * x + 0.4329510) + 0.238081) for x in v)
    return tuple(min(max(c, 0.0), 1.0) for c in out(v))


def _agx_three(rgb: tuple[float, float, float]) -> tuple[float, ...]:
    """three.js AgXToneMapping, transcribed per channel; its inverse() matrices inverted here with numpy."""
    rec2020_to_srgb = np.array([[1.6605, -0.5876, -0.0728], [-0.1246, 1.1329, -0.0083], [-0.0182, -0.1006, 1.1187]])
    outset_inv = _glsl_mat3((0.899796955911611, 0.11142098895748, 0.11142098895748),
                            (0.0871996192028351, 0.875575586156966, 0.0871996192028349),
                            (0.013003424885555, 0.0130034248855548, 0.801379391839686))
    outset = np.linalg.inv(np.column_stack([outset_inv(e) for e in np.eye(3)]))
    inset = _glsl_mat3((0.856627153315983, 0.137318972929847, 0.11189821299995),
                       (0.0951212405381588, 0.761241990602591, 0.0767994186031903),
                       (0.0482516061458583, 0.101439036467562, 0.811302368396859))
    v = [max(c, 0.0) for c in np.linalg.solve(rec2020_to_srgb, rgb)]
    v = inset(v)
    v = [min(max((math.log2(max(c, 1e-10)) + 12.47393) / (4.026069 + 12.47393), 0.0), 1.0) for c in v]
    v = [15.5 * x**6 - 40.14 * x**5 + 31.96 * x**4 - 6.868 * x**3 + 0.4298 * x**2 + 0.1191 * x - 0.00232 for x in v]
    v = [max(c, 0.0) ** 2.2 for c in outset @ v]
    return tuple(min(max(c, 0.0), 1.0) for c in rec2020_to_srgb @ v)


def _neutral_khronos(rgb: tuple[float, float, float]) -> tuple[float, ...]:
    """Khronos PBR Neutral (KhronosGroup/ToneMapping pbrNeutral.glsl), transcribed."""
    start, desaturation = 0.8 - 0.04, 0.15
    x = min(rgb)
    offset = x - 6.25 * x * x if x < 0.08 else 0.04
    colour = [c - offset for c in rgb]
    peak = max(colour)
    if peak < start:
        return tuple(colour)
    d = 1.0 - start
    new_peak = 1.0 - d * d / (peak + d - start)
    colour = [c * new_peak / peak for c in colour]
    g = 1.0 - 1.0 / (desaturation * (peak - new_peak) + 1.0)
    return tuple(c * (1 - g) + new_peak * g for c in colour)


#: Linear patches from deep shadow to eight stops over white, grey and saturated.
PATCHES = [(v, v, v) for v in (0.0, 0.002, 0.01, 0.05, 0.18, 0.5, 0.8, 1.0, 2.0, 8.0, 64.0, 256.0)] + [
    (1.0, 0.1, 0.05), (0.05, 0.8, 0.2), (0.1, 0.2, 4.0), (3.0, 2.0, 0.5), (0.5, 0.02, 0.9), (12.0, 0.3, 0.3)]


@pytest.mark.parametrize(("curve", "reference"), [("aces", _aces_three), ("agx", _agx_three),
                                                  ("neutral", _neutral_khronos)])
def test_each_curve_matches_its_published_formula_to_one_level(curve, reference):
    expected = encode(np.array([reference(p) for p in PATCHES], dtype=np.float32))
    got = encode(tone_map(np.array(PATCHES), curve))
    assert np.abs(got.astype(int) - expected.astype(int)).max() <= 1


def test_known_points_of_the_curves():
    grey = tone_map(np.array([[0.18, 0.18, 0.18], [0.5, 0.5, 0.5], [1e6, 1e6, 1e6]]), "neutral")
    assert grey[0, 0] == pytest.approx(0.14, abs=1e-6)  # a base colour below 0.76 is offset by 0.04 only
    assert grey[1, 0] == pytest.approx(0.46, abs=1e-6)
    assert grey[2, 0] == pytest.approx(1.0, abs=1e-5)  # highlights roll off towards white, never past it
    assert tone_map(np.array([[0.05, 0.05, 0.05]]), "neutral")[0, 0] == pytest.approx(6.25 * 0.05**2, abs=1e-7)
    curve = tone_map(np.geomspace(1e-3, 1e3, 200)[:, None].repeat(3, axis=1), "aces")[:, 0]
    assert np.all(np.diff(curve) >= 0) and curve[-1] == pytest.approx(1.0, abs=1e-3)


def test_exposure_is_in_stops_and_none_only_clips():
    patch = np.array([[0.1, 0.2, 0.3]])
    assert tone_map(patch, "none", exposure=1.0) == pytest.approx(np.array([[0.2, 0.4, 0.6]]))
    assert tone_map(patch * 4, "aces", exposure=-2.0) == pytest.approx(tone_map(patch, "aces"))
    assert tone_map(np.array([[3.0, 0.5, -1.0]]), "none").tolist() == [[1.0, 0.5, 0.0]]
    assert set(TONE_MAPPINGS) == {"none", "aces", "agx", "neutral"}


def test_a_preset_fills_the_fields_left_out_and_explicit_fields_win():
    look = shot(look={"preset": "studio", "exposure": -1.0}).look
    assert look == Look.model_validate({**PRESETS["studio"], "preset": "studio", "exposure": -1.0})
    assert shot().look is None  # no [look]: the frames as they always were
    assert shot(look={}).look.tone_mapping == "none"


@pytest.mark.parametrize(("look", "words"), [
    ({"preset": "studoi"}, ["look.preset", "'plain', 'studio' or 'outdoor'"]),
    ({"tone_mapping": "filmic"}, ["look.tone_mapping", "'aces'"]),
    ({"exposure": 40.0}, ["look.exposure", "16"]),
    ({"shadow_softness": -1.0}, ["look.shadow_softness"]),
    ({"shadows": "yes"}, ["look.shadows"]),
])
def test_bad_look_fields_are_named(look, words):
    with pytest.raises(SpecError) as error:
        shot(look=look)
    for word in words:
        assert word in str(error.value)


def test_the_command_line_presets_are_the_specs():
    from flythrough.cli.render import LOOK_PRESETS

    assert tuple(PRESETS) == LOOK_PRESETS


def test_a_bad_look_preset_on_the_command_line_exits_2(tmp_path):
    result = run_cli("render", "shapes", "--look", "studoi", "-o", tmp_path / "out")
    assert result.returncode == 2 and "--look" in result.stderr and "Traceback" not in result.stderr
    assert not (tmp_path / "out").exists()


def test_a_look_in_a_spec_file_with_a_bad_field_exits_2_naming_it(tmp_path):
    spec = write_spec(tmp_path, replace={"[scene]": "[look]\ntone_mapping = \"filmic\"\n\n[scene]"})
    result = run_cli("render", spec, "-o", tmp_path / "out")
    assert result.returncode == 2 and "look.tone_mapping" in result.stderr and "Traceback" not in result.stderr


# --- rendering ---------------------------------------------------------------------------------------------


def _down(x: float, height: float) -> np.ndarray:
    """A camera at (x, height, 0) looking straight down, image right +x and image down +z."""
    pose = np.eye(4)
    pose[:3, :3] = np.column_stack([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    pose[:3, 3] = (x, height, 0.0)
    return pose


def _scene_of(tmp_path, parts: list, **options: object):
    from flythrough.scene.scene import load_scene

    path = tmp_path / "scene.glb"
    trimesh.Scene(parts).export(path)
    return load_scene(path, None, **options)


def _ball_over_plane(tmp_path, radius: float, height: float) -> tuple:
    """(scene, light node, Shadows) of a ball at ``height`` over an 8 x 8 plane at y = 0, lit by one hard
    directional light shining at 45 degrees toward +x (the rig off, ambient 0.2)."""
    from flythrough.gl.look import penumbra_spread
    from flythrough.gl.offscreen import Shadows
    from flythrough.gl.platform import load_pyrender

    plane = trimesh.creation.box(extents=(8.0, 0.02, 8.0))
    plane.apply_translation((0.0, -0.01, 0.0))
    ball = trimesh.creation.icosphere(subdivisions=4, radius=radius)
    ball.apply_translation((0.0, height, 0.0))
    scene = _scene_of(tmp_path, [plane, ball], lights=False, ambient=0.2)
    z = -np.array([1.0, -1.0, 0.0]) / math.sqrt(2.0)  # the light's -z is where it shines
    x = np.cross([0.0, 0.0, 1.0], z)
    pose = np.eye(4)
    pose[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    light = scene.pyrender.add(load_pyrender().DirectionalLight(color=np.ones(3), intensity=3.0), pose=pose)
    bounds = scene.bounds
    shadows = Shadows(centre=tuple(bounds.mean(axis=0)), radius=0.5 * float(np.linalg.norm(np.ptp(bounds, 0))),
                      spread=penumbra_spread(0.0))
    return scene, light, shadows


def _plane_seen(width: int, height: int, fov: float, x: float, camera_height: float) -> tuple[np.ndarray, ...]:
    """(x, z) (height, width) of the point of the plane y = 0 each pixel of :func:`_down` (x, camera_height) sees."""
    focal = 0.5 * height / math.tan(math.radians(fov) / 2)
    columns, rows = np.meshgrid(np.arange(width) + 0.5, np.arange(height) + 0.5)
    return x + (columns - width / 2) / focal * camera_height, (rows - height / 2) / focal * camera_height


def _pyrender_brdf(n, v, light, base, roughness):
    """pyrender 0.1.45's mesh.frag compute_brdf for one directional light of intensity 1, transcribed per pixel:
    n, v (P, 3) unit normals and directions to the eye, light (3,) the direction to the light; dielectric (f0 0.04)."""
    h = v + light
    h /= np.linalg.norm(h, axis=1, keepdims=True)
    nl = np.clip(n @ light, 0.001, 1.0)
    nv = np.clip(np.abs(np.einsum("ij,ij->i", n, v)), 0.001, 1.0)
    nh = np.clip(np.einsum("ij,ij->i", n, h), 0.0, 1.0)
    vh = np.clip(np.einsum("ij,ij->i", v, h), 0.0, 1.0)
    fresnel = 0.04 + 0.96 * (1.0 - vh) ** 5
    k = (roughness + 1.0) ** 2 / 8.0
    geometry = nv / (nv * (1 - k) + k) * nl / (nl * (1 - k) + k)
    a2 = roughness**4
    distribution = a2 / (np.pi * (nh * nh * (a2 - 1.0) + 1.0) ** 2)
    diffuse = (1.0 - fresnel)[:, None] * (np.asarray(base) * 0.96)[None] / np.pi
    specular = (fresnel * geometry * distribution / (4.0 * nl * nv + 0.001))[:, None]
    return nl[:, None] * (diffuse + specular)


class TestRendered:
    pytestmark = needs_gl

    def test_a_cube_triangle_soup_shades_each_face_flat(self, tmp_path):
        from flythrough.gl.offscreen import Offscreen

        cube = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
        soup = tmp_path / "cube.stl"
        trimesh.Trimesh(cube.vertices[cube.faces].reshape(-1, 3), np.arange(36).reshape(-1, 3),
                        process=False).export(soup)
        from render_helpers import look_at

        from flythrough.render.passes import PassScene
        from flythrough.scene.scene import load_scene

        pose = look_at(np.array([1.6, 1.3, 2.0]), np.zeros(3))
        stds = {}
        for crease in (30.0, 180.0):
            scene = load_scene(soup, None, crease_angle=crease)
            scene.set_camera(pose, fov=40, near=0.1, far=10, aspect=1)
            with Offscreen(200, 200, msaa=0) as gl:
                image = gl.render(scene.pyrender).color.astype(float)
                normals = PassScene(scene).render(gl, pose, fov=40, near=0.1, far=10).normal
            # each face: the pixels whose triangle (the exact id pass) faces its way, its edges left out
            stds[crease] = {}
            for axis in np.eye(3):
                face = normals @ axis > 0.99
                inner = face & np.roll(face, 2, 0) & np.roll(face, -2, 0) & np.roll(face, 2, 1) & np.roll(face, -2, 1)
                assert inner.sum() > 500
                stds[crease][tuple(axis)] = float(image[inner].std(axis=0).max())
        assert max(stds[30.0].values()) < 1.0, stds
        assert max(stds[180.0].values()) > 3.0, stds  # smoothed across the edges: gradients over each face

    def test_a_noisy_scan_renders_as_smoothly_at_the_default_crease_as_with_none(self, tmp_path):
        """A sphere scanned with 0.5 % radial noise (7 % of its edges folded past 30 degrees, the bunny 5 %) read
        from a PLY renders at the default crease angle exactly as smooth-shaded everywhere (180): its folds are not
        split into seams (splitting them, the rule before, gave 2.5 times the pixels that jump more than 16 levels
        from a neighbour, 1083 against 429 in a 256x256 view)."""
        from render_helpers import look_at

        from flythrough.gl.offscreen import Offscreen
        from flythrough.scene.scene import load_scene

        sphere = trimesh.creation.icosphere(subdivisions=5)
        radii = 1 + 0.005 * np.random.default_rng(1).standard_normal((len(sphere.vertices), 1))
        trimesh.Trimesh(sphere.vertices * radii, sphere.faces).export(tmp_path / "scan.ply")
        images = []
        for crease in (30.0, 180.0):
            scene = load_scene(tmp_path / "scan.ply", None, crease_angle=crease)
            scene.set_camera(look_at(np.array([0.0, 1.0, 3.2]), np.zeros(3)), fov=40, near=0.1, far=10, aspect=1)
            with Offscreen(128, 128, msaa=0) as gl:
                images.append(gl.render(scene.pyrender).color)
        assert (np.abs(images[0].astype(int) - images[0][0, 0]).sum(axis=-1) > 0).mean() > 0.3  # the sphere is there
        np.testing.assert_array_equal(images[0], images[1])

    def test_the_look_rig_lights_a_plain_sphere_as_its_lights_sum_with_the_key_modelling_it(self, tmp_path):
        """A plain (undecorated) sphere under a [look] from the automatic orbit's first view (front, 20 degrees
        up): every pixel's linear light is the sum over the scene's lights of pyrender's BRDF (transcribed above)
        at the sphere's analytic normal, plus the ambient, within 0.5 %; and the key models it: the visible disc
        spans at least 4:1, and the light from the camera's side (headlight and ambient) is under a quarter of its
        centre's."""
        from render_helpers import look_at

        from flythrough.gl.offscreen import Offscreen
        from flythrough.scene.scene import PLAIN_MATERIAL

        ball = trimesh.creation.icosphere(subdivisions=6, radius=1.0)
        scene = _scene_of(tmp_path, [ball], look=Look(tone_mapping="neutral"), ambient=0.3)
        lift, size, fov = math.radians(20.0), 160, 30.0
        eye = 6.0 * np.array([0.0, math.sin(lift), math.cos(lift)])
        pose = look_at(eye, np.zeros(3))
        scene.set_camera(pose, fov=fov, near=0.1, far=20, aspect=1)
        with Offscreen(size, size, msaa=0, hdr=True) as gl:
            raw = gl.render(scene.pyrender).color[..., :3].astype(np.float64)
        rows, cols = np.mgrid[0:size, 0:size] + 0.5
        focal = 0.5 * size / math.tan(math.radians(fov) / 2)
        rays = np.stack([cols - size / 2, size / 2 - rows, np.full_like(rows, -focal)], axis=-1).reshape(-1, 3)
        rays = rays @ pose[:3, :3].T
        rays /= np.linalg.norm(rays, axis=1, keepdims=True)
        b = rays @ eye
        reach = b * b - (eye @ eye - 1.0)
        inner = reach > 0.1  # the disc (radius 1) without its silhouette's pixels
        normals = eye + (-b - np.sqrt(np.maximum(reach, 0.0)))[:, None] * rays
        base, roughness = np.array(PLAIN_MATERIAL["baseColorFactor"][:3]), PLAIN_MATERIAL["roughnessFactor"]
        lit = [(scene.pyrender.get_pose(node)[:3, 2], node.light.intensity) for node in scene.pyrender.light_nodes]
        parts = [intensity * _pyrender_brdf(normals[inner], -rays[inner], to, base, roughness) for to, intensity in lit]
        ambient = base * scene.pyrender.ambient_light
        expected = sum(parts) + ambient
        got = raw.reshape(-1, 3)[inner]
        assert inner.sum() > 5000
        assert np.abs(got / expected - 1.0).max() < 0.005  # measured 0.17 % (the mesh's interpolated normals)
        grey = got.mean(axis=1)
        assert np.percentile(grey, 99) > 4.0 * np.percentile(grey, 1)  # 5.9 (the rig before: 2.9)
        centre = np.argmin(np.linalg.norm(normals[inner] - eye / np.linalg.norm(eye), axis=1))
        head = [k for k, (to, _) in enumerate(lit) if np.allclose(to, pose[:3, 2])]
        flat = (sum(parts[k] for k in head) + ambient)[centre].mean()
        assert flat < 0.25 * expected[centre].mean()  # 18 % (the rig before: 41 %)

    def test_tone_mapping_keeps_the_background_and_rolls_off_a_white_surface(self, tmp_path):
        from flythrough.gl.offscreen import Offscreen

        plane = trimesh.creation.box(extents=(4.0, 0.02, 4.0))
        scene = _scene_of(tmp_path, [plane], look=Look(tone_mapping="neutral", exposure=2.0),
                          background=(0.2, 0.4, 0.6))
        scene.set_camera(_down(0.0, 8.0), fov=30, near=0.1, far=20, aspect=1)
        with Offscreen(64, 64, msaa=0, hdr=True) as gl:
            raw = gl.render(scene.pyrender).color
        assert raw.dtype == np.float32 and raw[32, 32, 3] == 1.0 and raw[0, 0, 3] == 0.0
        assert raw[32, 32, :3].max() * 4.0 > 1.0  # two stops up, the plain light grey is over white
        image = finish(raw, scene, alpha=False)
        assert tuple(image[0, 0]) == (51, 102, 153)  # the background exactly as given
        expected = encode(tone_map(raw[32:33, 32:33, :3], "neutral", 2.0))[0, 0]
        assert tuple(image[32, 32]) == tuple(expected) and image[32, 32].max() < 255

    def test_the_shadow_of_a_sphere_over_a_plane_matches_its_analytic_ellipse(self, tmp_path):
        from flythrough.gl.offscreen import Offscreen

        radius, height = 0.5, 1.5
        scene, light, shadows = _ball_over_plane(tmp_path, radius, height)
        width, height_px, fov, camera_height = 640, 480, 50.0, 6.0
        scene.set_camera(_down(1.5, camera_height), fov=fov, near=0.1, far=20, aspect=width / height_px)
        images = {}
        for name, options in (("shadowed", {"shadows": shadows}), ("lit", {})):
            with Offscreen(width, height_px, msaa=0, hdr=True, **options) as gl:
                images[name] = gl.render(scene.pyrender).color[..., :3].mean(axis=-1)
        scene.pyrender.remove_node(light)
        with Offscreen(width, height_px, msaa=0, hdr=True) as gl:
            images["ambient"] = gl.render(scene.pyrender).color[..., :3].mean(axis=-1)

        wx, wz = _plane_seen(width, height_px, fov, 1.5, camera_height)
        # the sphere's shadow on y = 0 along the light: centre shifted by height, stretched by 1/cos(45)
        ellipse = ((wx - height) / (radius * math.sqrt(2.0))) ** 2 + (wz / radius) ** 2 <= 1.0
        ball_seen = np.hypot(wx - 0.0, wz) * (camera_height - height) / camera_height < 1.2 * radius
        plane_lit, plane_dark = images["lit"], images["ambient"]
        dark = (images["shadowed"] < 0.5 * (plane_lit + plane_dark)) & ~ball_seen
        rows_hit = np.nonzero(dark.any(axis=1))[0]
        cols_hit = np.nonzero(dark.any(axis=0))[0]
        expect_rows = np.nonzero(ellipse.any(axis=1))[0]
        expect_cols = np.nonzero(ellipse.any(axis=0))[0]
        for got, want in ((rows_hit, expect_rows), (cols_hit, expect_cols)):
            assert abs(int(got[0]) - int(want[0])) <= 2 and abs(int(got[-1]) - int(want[-1])) <= 2
        inside = ellipse & ~ball_seen
        core = inside & np.roll(inside, 4, 0) & np.roll(inside, -4, 0) & np.roll(inside, 4, 1) & np.roll(inside, -4, 1)
        ratio = images["shadowed"][core] / images["ambient"][core]
        assert np.all(np.abs(ratio - 1.0) < 0.05)  # the shadow takes the light's whole share, no more
        away = ~ellipse
        for _ in range(6):  # away from the shadow's edge by more than its penumbra and a few pixels
            away = away & np.roll(away, 1, 0) & np.roll(away, -1, 0) & np.roll(away, 1, 1) & np.roll(away, -1, 1)
        acne = np.abs(images["shadowed"][away] - images["lit"][away]) > 0.01 * images["lit"][away] + 1e-4
        assert acne.sum() == 0  # lit surfaces (the plane and the ball's lit side) exactly as without shadows


    def test_a_moving_objects_shadow_moves_with_it(self, tmp_path):
        """The shadow map is drawn once and kept while nothing moves: a ball moved 1 unit along +x between two
        frames of one context casts its shadow (its dark pixels' mean plane x) 1 unit further, as a fresh context
        draws it to the bit, and moved back it gives the first frame again to the bit."""
        from flythrough.gl.offscreen import Offscreen

        scene, _, shadows = _ball_over_plane(tmp_path, 0.5, 1.5)
        width, height, fov = 320, 240, 50.0
        scene.set_camera(_down(1.5, 6.0), fov=fov, near=0.1, far=20, aspect=width / height)
        ball = next(node for node in scene.pyrender.mesh_nodes if node.mesh.bounds[1, 1] > 1.0)
        rest = scene.pyrender.get_pose(ball)
        moved = rest.copy()
        moved[0, 3] += 1.0
        frames = []
        with Offscreen(width, height, msaa=0, hdr=True, shadows=shadows) as gl:
            for pose in (rest, moved, rest):
                scene.pyrender.set_pose(ball, pose)
                frames.append(gl.render(scene.pyrender).color[..., :3].mean(axis=-1))
        with Offscreen(width, height, msaa=0, hdr=True, shadows=shadows) as gl:
            scene.pyrender.set_pose(ball, moved)
            fresh = gl.render(scene.pyrender).color[..., :3].mean(axis=-1)
        assert np.array_equal(frames[1], fresh) and np.array_equal(frames[0], frames[2])
        assert not np.array_equal(frames[0], frames[1])
        wx, wz = _plane_seen(width, height, fov, 1.5, 6.0)
        centres = []
        for frame, ball_x in zip(frames[:2], (0.0, 1.0), strict=True):
            # the plane past the ball as the camera sees it (the ball hides |x - ball_x| < 0.67), not its edge
            beyond = (wx > ball_x + 0.75) & (wx < 3.9) & (np.abs(wz) < 3.9)
            floor = frame[beyond].min()  # the ambient light alone: the hard shadow (the lit plane is brighter)
            dark = beyond & (frame < 1.02 * floor)
            centres.append(float(wx[dark].mean()))
        assert abs(centres[0] - 1.5) < 0.05  # the shadow of a ball 1.5 over the plane, the light at 45 degrees
        assert abs(centres[1] - centres[0] - 1.0) < 0.02, centres

    def test_shadows_do_not_shimmer_under_a_moving_camera(self):
        """A slow 24-frame dolly past the shapes with and without shadows (and baked occlusion): the colour at
        fixed points of the floor (the pixel each projects to) may change from frame to frame by no more with them
        than without, plus a quarter level: the shadow map is fixed in the world, so a point's shadow does not
        depend on the camera, and the occlusion is in the vertex colours. Screen-space occlusion is found anew
        in each frame from what the camera sees, so it may change a point by up to half a level more than
        without (its 16 directions are fixed, no noise, so it drifts rather than crawls: docs/look.md)."""
        from render_helpers import look_at

        from flythrough.gl.look import penumbra_spread
        from flythrough.gl.offscreen import Offscreen, Shadows
        from flythrough.gl.post import Finish
        from flythrough.render.accumulate import linear_background
        from flythrough.scene.scene import load_scene, occlusion_reach

        width, height, fov = 320, 240, 50.0
        grid = np.stack(np.meshgrid(np.linspace(-2.8, 2.8, 29), np.linspace(-2.8, 2.8, 29)), -1).reshape(-1, 2)
        points = np.column_stack([grid[:, 0], np.full(len(grid), 0.0), grid[:, 1]])
        eyes = np.column_stack([np.linspace(-1.0, 1.0, 24), np.full(24, 5.0), np.full(24, 6.0)])
        changes = {}
        looks = {"plain": Look(), "shadows": Look(shadows=True),
                 "occlusion": Look(shadows=True, ambient_occlusion="baked"),
                 "screen": Look(shadows=True, ambient_occlusion="screen")}
        for name, look in looks.items():
            scene = load_scene(None, "shapes", look=look)
            bounds = scene.bounds
            shadows = Shadows(centre=tuple(bounds.mean(axis=0)), radius=0.5 * float(np.linalg.norm(np.ptp(bounds, 0))),
                              spread=penumbra_spread(3.0)) if look.shadows else None
            screen = look.ambient_occlusion == "screen"
            finish = Finish(occlusion=(occlusion_reach(look, bounds), 1.0)) if screen else None
            samples = []
            with Offscreen(width, height, msaa=0, shadows=shadows, finish=finish) as gl:
                for eye in eyes:
                    pose = look_at(eye, np.array([0.0, 0.0, 0.0]))
                    scene.set_camera(pose, fov=fov, near=0.1, far=50, aspect=width / height)
                    frame = (gl.render_finished(scene.pyrender, background=linear_background(scene.pyrender))
                             if screen else gl.render(scene.pyrender))
                    image = frame.color.astype(float)
                    local = (points - eye) @ pose[:3, :3]  # camera frame: x right, y up, -z ahead
                    focal = 0.5 * height / math.tan(math.radians(fov) / 2)
                    col = np.floor(width / 2 + focal * local[:, 0] / -local[:, 2]).astype(int)
                    row = np.floor(height / 2 - focal * local[:, 1] / -local[:, 2]).astype(int)
                    samples.append(image[np.clip(row, 0, height - 1), np.clip(col, 0, width - 1)].mean(axis=-1))
            changes[name] = float(np.abs(np.diff(np.array(samples), axis=0)).mean())
        assert changes["shadows"] <= changes["plain"] + 0.25, changes
        assert changes["occlusion"] <= changes["plain"] + 0.25, changes
        assert changes["screen"] <= changes["shadows"] + 0.5, changes


    @pytest.mark.parametrize("view", ["shapes-front", "shapes-top"])
    def test_the_studio_look_matches_its_golden_image(self, view, tmp_path, request, update_golden):
        from golden import check_image, read_png
        from render_helpers import look_at, render_poses
        from test_golden_images import VIEWS, H, W

        from flythrough.scene.scene import load_scene

        eye, target, fov = VIEWS[view]
        scene = load_scene(None, "shapes", look=Look(preset="studio"))
        render_poses(scene, look_at(np.array(eye), np.array(target))[None], np.array([fov]), width=W, height=H,
                     out_dir=tmp_path, quiet=True, msaa=0)
        check_image(f"{view}-studio", read_png(tmp_path / "frame_000000.png"), test_name=request.node.name,
                    update=update_golden)

    @needs_meshes
    def test_a_scan_in_the_studio_look_matches_its_golden_image(self, tmp_path, request, update_golden):
        from golden import check_image, read_png
        from render_helpers import look_at, render_poses

        from flythrough.scene.scene import load_scene

        scene = load_scene(MESHES / "bunny.ply", None, look=Look(preset="studio"))
        centre, size = scene.bounds.mean(axis=0), float(np.ptp(scene.bounds, axis=0).max())
        pose = look_at(centre + size * np.array([0.9, 0.5, 1.4]), centre)
        render_poses(scene, pose[None], np.array([40.0]), width=160, height=120, out_dir=tmp_path, quiet=True,
                     msaa=0)
        check_image("bunny-studio", read_png(tmp_path / "frame_000000.png"), test_name=request.node.name,
                    update=update_golden)

def test_a_gltf_export_with_the_scene_refuses_the_look_fields_it_cannot_carry(tmp_path):
    spec = write_spec(tmp_path, replace={"[scene]": "[look]\npreset = \"studio\"\n\n[scene]"})
    result = run_cli("poses", spec, "-o", tmp_path / "shot.glb", "--with-scene")
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert "look.tone_mapping, look.ambient_occlusion cannot be carried into glTF" in result.stderr
    assert not (tmp_path / "shot.glb").exists()
    assert run_cli("poses", spec, "-o", tmp_path / "camera.glb").returncode == 0  # the camera alone is fine


def test_a_gltf_export_with_the_scene_carries_the_look_rig_and_its_shadow(tmp_path):
    """init's [look] (shadows only) exports: the rebalanced rig's intensities, the key light marked as the one
    casting (with its softness), and the ambient at the look's share of [scene] ambient."""
    from gltf_helpers import raw_gltf

    spec = write_spec(tmp_path, replace={"[scene]": "[look]\nshadows = true\nshadow_softness = 4.0\n\n[scene]\n"
                                                    "ambient = 0.5"})
    result = run_cli("poses", spec, "-o", tmp_path / "shot.glb", "--with-scene")
    assert result.returncode == 0, result.stderr
    document, _ = raw_gltf((tmp_path / "shot.glb").read_bytes())
    lights = document["extensions"]["KHR_lights_punctual"]["lights"]
    assert [light["intensity"] for light in lights] == [3.0, 0.5, 0.6, 0.15]  # key, fill, back, headlight
    assert lights[0]["extras"] == {"casts_shadow": True, "shadow_softness_degrees": 4.0}
    assert all("extras" not in light for light in lights[1:])
    assert document["scenes"][0]["extras"]["ambient"] == pytest.approx(0.5 * 0.4)


@pytest.mark.parametrize(("line", "field"), [("eye_dome = true", "eye_dome"),
                                           ('ambient_occlusion = "screen"', "look.ambient_occlusion")])
def test_a_look_read_from_one_view_s_depth_is_refused_with_a_panorama(tmp_path, line, field):
    """Eye-dome and screen-space occlusion read one view's depth; a fisheye frame is assembled from several."""
    spec = tmp_path / "fish.toml"
    spec.write_text(f'[look]\n{line}\n\n[scene]\nbuiltin = "shapes"\n\n[output]\nwidth = 64\nheight = 64\n'
                    'frames = 1\n\n[camera]\nprojection = "fisheye"\nfisheye_fov = 180\n\n[path]\n'
                    'target = [0, 0.5, 0]\n\n[path.position]\nkeys = [[0, 2, 5], [1, 2, 5]]\n', encoding="utf-8")
    result = run_cli("render", spec, "-o", tmp_path / "out", "--quiet")
    assert result.returncode == 2 and field in result.stderr and "Traceback" not in result.stderr
    assert not (tmp_path / "out").exists() or not list((tmp_path / "out").glob("*.png"))


def test_a_resampled_projection_renders_with_a_look(tmp_path):
    """A fisheye frame is assembled from several views in linear light; with a look they are tone-mapped once,
    after the resampling, and the background keeps its colour."""
    spec = tmp_path / "fish.toml"
    spec.write_text('[look]\npreset = "studio"\n\n[scene]\nbuiltin = "shapes"\nbackground = [0.2, 0.4, 0.6]\n\n'
                    '[output]\nwidth = 96\nheight = 96\nframes = 1\n\n[camera]\nprojection = "fisheye"\n'
                    'fisheye_fov = 180\n\n[path]\ntarget = [0, 0.5, 0]\n\n[path.position]\n'
                    'keys = [[0, 2, 5], [1, 2, 5]]\n', encoding="utf-8")
    result = run_cli("render", spec, "-o", tmp_path / "out", "--quiet")
    assert result.returncode == 0, result.stderr
    from PIL import Image

    image = np.asarray(Image.open(tmp_path / "out" / "frame_000000.png"))
    assert tuple(image[2, 2, :3]) == (51, 102, 153)
    assert (np.abs(image.astype(int) - (51, 102, 153)).sum(axis=-1) > 30).mean() > 0.05  # the scene is there

"""Scenes: loading every mesh format, the built-in scenes, digests, the light rig, clip planes, numpy-2 shim."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st
from render_helpers import MESHES, look_at, needs_meshes

from flythrough.errors import SceneError
from flythrough.scene.builtins import BUILTIN_SCENES
from flythrough.scene.clip import clip_planes
from flythrough.scene.load import scene_bounds
from flythrough.scene.scene import load_scene
from flythrough.spec import BUILTIN_SCENES as SPEC_BUILTIN_SCENES


def test_builtin_scenes_are_listed_and_deterministic():
    assert set(BUILTIN_SCENES) >= {"gallery", "shapes"}
    for name in BUILTIN_SCENES:
        assert load_scene(None, name).digest == load_scene(None, name).digest


def test_the_spec_knows_the_same_builtin_scenes_the_scene_package_builds():
    """The spec keeps its own list (it must not import the mesh libraries); this keeps the two from drifting, in
    order too (messages list them in order)."""
    assert SPEC_BUILTIN_SCENES == BUILTIN_SCENES


def test_gallery_is_a_street_about_20_units_long_on_the_xz_plane():
    low, high = scene_bounds("gallery")
    assert high[0] - low[0] >= 20.0
    assert low[1] == pytest.approx(0.0, abs=1e-9)  # the ground, y up
    assert 1.6 < high[1] < 5.0  # objects taller than eye height, no ceiling far above
    assert high[2] - low[2] >= 6.0  # room for a street between two rows


def test_gallery_has_a_textured_ground_and_a_dozen_objects():
    pyrender_scene = load_scene(None, "gallery").pyrender
    materials = [p.material for m in pyrender_scene.meshes for p in m.primitives]
    assert any(m.baseColorTexture is not None for m in materials)
    assert len(pyrender_scene.meshes) >= 12


@needs_meshes
@pytest.mark.parametrize("name", ["bunny.ply", "suzanne.ply", "Duck.glb", "BoxTextured.glb", "fuze.obj"])
def test_scene_bounds_match_the_vertices_read_independently(name):
    loaded = trimesh.load(MESHES / name, force="mesh")  # one mesh, node transforms applied
    vertices = np.asarray(loaded.vertices)
    expected = np.stack([vertices.min(axis=0), vertices.max(axis=0)])
    np.testing.assert_allclose(scene_bounds(MESHES / name), expected, rtol=0, atol=1e-6)


def test_stl_and_off_files_load(tmp_path):
    for suffix in ("stl", "off"):
        path = tmp_path / f"box.{suffix}"
        trimesh.creation.box((1.0, 2.0, 3.0)).export(path)
        np.testing.assert_allclose(scene_bounds(path), [[-0.5, -1.0, -1.5], [0.5, 1.0, 1.5]], atol=1e-6)
        assert load_scene(path, None).name == "box"


def test_missing_mesh_is_a_scene_error(tmp_path):
    with pytest.raises(SceneError, match=r"nope\.ply.*no such file"):
        load_scene(tmp_path / "nope.ply", None)


def test_unknown_format_is_a_scene_error(tmp_path):
    path = tmp_path / "mesh.xyzzy"
    path.write_text("hello")
    with pytest.raises(SceneError, match=r"format 'xyzzy' is not readable; expected one of"):
        load_scene(path, None)


def test_garbage_file_is_a_scene_error(tmp_path):
    path = tmp_path / "broken.glb"
    path.write_bytes(b"glTF this is not a binary gltf at all")
    with pytest.raises(SceneError, match=r"broken\.glb"):
        load_scene(path, None)


def test_empty_mesh_is_a_scene_error(tmp_path):
    path = tmp_path / "empty.obj"
    path.write_text("# nothing here\n")
    with pytest.raises(SceneError, match=r"empty\.obj"):
        load_scene(path, None)


def test_exactly_one_source_and_a_known_builtin():
    with pytest.raises(SceneError, match="exactly one"):
        load_scene(None, None)
    with pytest.raises(SceneError, match="'nowhere' is not a built-in scene"):
        load_scene(None, "nowhere")


@pytest.mark.parametrize(
    ("options", "match"),
    [({"background": (1.2, 0, 0)}, "background"), ({"ambient": -0.1}, "ambient"), ({"up": (0, 0, 0)}, "up")],
)
def test_bad_scene_options_quote_the_option(options, match):
    with pytest.raises(SceneError, match=match):
        load_scene(None, "shapes", **options)


def test_digest_follows_everything_that_changes_pixels():
    base = load_scene(None, "shapes").digest
    assert load_scene(None, "shapes", background=(1, 1, 1)).digest != base
    assert load_scene(None, "shapes", ambient=0.9).digest != base
    assert load_scene(None, "shapes", lights=False).digest != base
    assert load_scene(None, "shapes", up=(0, 0, 1)).digest != base
    assert load_scene(None, "gallery").digest != base


@needs_meshes
def test_digest_covers_the_textures_an_obj_pulls_in(tmp_path):
    for name in ("fuze.obj", "fuze.obj.mtl", "fuze uv.jpg"):
        shutil.copy(MESHES / name, tmp_path / name)
    before = load_scene(tmp_path / "fuze.obj", None).digest
    texture = tmp_path / "fuze uv.jpg"
    from PIL import Image

    Image.open(texture).transpose(Image.Transpose.FLIP_LEFT_RIGHT).save(texture)
    assert load_scene(tmp_path / "fuze.obj", None).digest != before


def test_default_rig_lights_from_every_side_plus_a_headlight():
    from pyrender.constants import MAX_N_LIGHTS

    scene = load_scene(None, "shapes")
    camera = look_at(np.array([0.3, 0.2, 5.0]), np.zeros(3))
    scene.set_camera(camera, fov=40.0, near=0.1, far=20.0, aspect=1.5)
    poses = [scene.pyrender.get_pose(node) for node in scene.pyrender.light_nodes]
    # pyrender drops directional lights beyond MAX_N_LIGHTS (the farthest from each mesh): all must be drawn
    assert len(poses) == 4 <= MAX_N_LIGHTS
    assert sum(np.allclose(pose, camera) for pose in poses) == 1  # the headlight
    fixed = np.array([pose[:3, 2] for pose in poses if not np.allclose(pose, camera)])  # towards each light
    # every direction down to 30 degrees below the horizon has a fixed light within 100 degrees of it: no side
    # stays dark; undersides (seen only from below) get the headlight
    probes = np.random.default_rng(1).normal(size=(2000, 3))
    probes /= np.linalg.norm(probes, axis=1, keepdims=True)
    probes = probes[probes[:, 1] > -0.5]
    assert np.all((probes @ fixed.T).max(axis=1) > np.cos(np.radians(100)))
    assert fixed[:, 1].min() > 0  # every fixed light comes from above the horizon


def test_no_rig_when_lights_are_off():
    assert not load_scene(None, "shapes", lights=False).pyrender.light_nodes


def test_rig_follows_the_world_up():
    z_up = load_scene(None, "shapes", up=(0, 0, 1))
    towards = np.array([node.matrix[:3, 2] for node in z_up.pyrender.light_nodes])
    assert towards[:, 2].max() > 0.5  # the key light comes from +z, the up given
    assert towards[:, 1].max() < 0.9  # and none from +y alone


def test_headlight_moves_with_the_camera():
    scene = load_scene(None, "shapes")
    pose = look_at(np.array([3.0, 2.0, 1.0]), np.zeros(3))
    scene.set_camera(pose, fov=40.0, near=0.1, far=20.0, aspect=1.5)
    assert any(np.allclose(scene.pyrender.get_pose(node), pose) for node in scene.pyrender.light_nodes)
    camera = scene.pyrender.main_camera_node
    np.testing.assert_allclose(scene.pyrender.get_pose(camera), pose)
    assert camera.camera.yfov == pytest.approx(np.radians(40.0))


def test_numpy2_shim_fixes_pyrender_bounds_and_scale():
    """pyrender 0.1.45's Mesh.bounds uses np.infty, gone in numpy 2; scene bounds and scale go through it."""
    scene = load_scene(None, "shapes").pyrender
    np.testing.assert_allclose(scene.bounds, scene_bounds("shapes"), atol=1e-9)
    assert scene.scale == pytest.approx(np.linalg.norm(scene.bounds[1] - scene.bounds[0]))


def test_clip_planes_enclose_the_scene_from_outside():
    bounds = np.array([[-1.0, -1.0, -1.0], [1.0, 1.0, 1.0]])
    near, far = clip_planes(bounds, np.array([[10.0, 0, 0], [0, 0, -100.0]]))
    radius = np.sqrt(3)
    assert np.all(far >= np.array([10.0, 100.0]) + radius)
    assert np.all(near <= np.array([10.0, 100.0]) - radius) and np.all(near > 0)
    assert np.all(far / near < 2000.0 + 1e-9)


def test_clip_planes_inside_the_scene_keep_a_bounded_depth_range():
    bounds = np.array([[-10.0, 0.0, -5.0], [10.0, 3.0, 5.0]])
    near, far = clip_planes(bounds, np.array([[0.0, 1.6, 0.0]]))
    assert far[0] / near[0] == pytest.approx(2000.0)
    assert near[0] < 0.05  # objects a few centimetres away still show


def test_clip_planes_given_values_win_and_are_checked():
    bounds = np.array([[-1.0, -1.0, -1.0], [1.0, 1.0, 1.0]])
    near, far = clip_planes(bounds, np.zeros((3, 3)) + 5, near=0.5, far=50.0)
    np.testing.assert_array_equal(near, 0.5)
    np.testing.assert_array_equal(far, 50.0)
    with pytest.raises(SceneError, match="near"):
        clip_planes(bounds, np.zeros((1, 3)) + 5, near=60.0, far=50.0)


@settings(max_examples=60, deadline=None)
@given(
    low=st.lists(st.floats(-1e3, 1e3), min_size=3, max_size=3),
    size=st.lists(st.floats(1e-3, 1e3), min_size=3, max_size=3),
    camera=st.lists(st.floats(-3e3, 3e3), min_size=3, max_size=3),
)
def test_clip_planes_never_clip_a_point_of_the_scene(low, size, camera):
    """Far lies beyond every point of the box; near before the depth of every point within 60 degrees of the
    view axis (depth >= distance * cos 60)."""
    bounds = np.array([low, np.add(low, size)])
    near, far = clip_planes(bounds, np.array([camera]))
    corners = np.array([[bounds[i, 0], bounds[j, 1], bounds[k, 2]] for i in (0, 1) for j in (0, 1) for k in (0, 1)])
    distance = np.linalg.norm(corners - camera, axis=1)
    assert far[0] >= distance.max()
    closest = max(np.linalg.norm(np.clip(camera, bounds[0], bounds[1]) - camera), 0.0)
    assert near[0] <= max(0.5 * closest, far[0] / 2000.0) * (1 + 1e-12)

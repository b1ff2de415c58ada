"""Rendering: procedural and real scenes look right, options (MSAA off, SSAA, alpha, depth) do what they say,
and the output directory's manifest resumes, refuses another shot and reports failures clearly."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh
from golden import compare
from PIL import Image
from render_helpers import MESHES, look_at, needs_gl, needs_meshes, orbit, render_poses

from flythrough.errors import InputError, RenderError
from flythrough.gl.offscreen import Offscreen
from flythrough.scene.clip import clip_planes
from flythrough.scene.scene import load_scene

pytestmark = needs_gl
W, H = 160, 90


def _png(path):
    return np.asarray(Image.open(path))


def _render_one(scene, pose, tmp_path, **options):
    """Render one pose with render_frames and read the frame back."""
    result = render_poses(scene, pose[None], 45.0, width=W, height=H, out_dir=tmp_path, quiet=True, **options)
    assert result.rendered == (0,)
    return _png(tmp_path / "frame_000000.png")


def _object_mask(image, background):
    return np.abs(image[..., :3].astype(int) - np.asarray(background) * 255).sum(axis=-1) > 30


def test_shapes_scene_renders_the_looked_at_object_at_the_centre_in_its_lit_colour(tmp_path):
    scene = load_scene(None, "shapes", background=(0.0, 0.0, 0.0))
    cube = np.array([-1.5, 0.5, 0.0])
    pose = look_at(cube + np.array([2.0, 2.0, 3.0]), cube)
    image = _render_one(scene, pose, tmp_path).astype(int)
    assert image.shape == (H, W, 3)
    assert len(np.unique(image.reshape(-1, 3), axis=0)) > 20  # not blank, not flat
    red = (image[..., 0] > 120) & (image[..., 0] > 2 * image[..., 1]) & (image[..., 0] > 2 * image[..., 2])
    assert red.sum() > 0.03 * W * H
    rows, cols = np.nonzero(red)
    assert abs(cols.mean() - W / 2) < 0.1 * W and abs(rows.mean() - H / 2) < 0.1 * H
    # lit: the rig makes the cube brighter than ambient light alone does
    dark = _render_one(load_scene(None, "shapes", background=(0.0, 0.0, 0.0), lights=False), pose, tmp_path / "dark")
    assert image[red].mean() > dark[red].mean() + 40


def test_gallery_frame_at_eye_height_is_full_of_depth(tmp_path):
    scene = load_scene(None, "gallery")
    image = _render_one(scene, look_at(np.array([-9.5, 1.6, 0.3]), np.array([0.0, 1.2, 0.0])), tmp_path)
    mask = _object_mask(image, (0.08, 0.09, 0.11))
    assert mask.mean() > 0.5  # ground, walls and objects fill most of the frame
    assert len(np.unique(image.reshape(-1, 3), axis=0)) > 500


@pytest.fixture(scope="module")
def gl():
    with Offscreen(128, 96) as renderer:
        yield renderer


def _look_at_whole(gl, scene):
    centre = scene.bounds.mean(axis=0)
    radius = 0.5 * np.linalg.norm(scene.bounds[1] - scene.bounds[0])
    pose = look_at(centre + radius * np.array([1.2, 0.9, 2.0]), centre)
    near, far = clip_planes(scene.bounds, pose[None, :3, 3])
    scene.set_camera(pose, fov=45.0, near=near[0], far=far[0], aspect=128 / 96)
    return gl.render(scene.pyrender).color


@needs_meshes
@pytest.mark.parametrize(
    ("name", "colour_test"),
    [
        ("bunny.ply", lambda px: np.abs(px[:, 0] - px[:, 2]).mean() < 12),  # plain grey
        ("suzanne.ply", lambda px: np.abs(px[:, 0] - px[:, 2]).mean() < 12),  # bare UVs: plain grey, not black
        ("Duck.glb", lambda px: np.median(px, axis=0) @ [1, 1, -2] > 150),  # its yellow texture
        ("BoxTextured.glb", lambda px: ((px[:, 2] > px[:, 0] + 40).mean() > 0.05)),  # blue of its texture
        ("fuze.obj", lambda px: ((px[:, 0] > px[:, 1] + 50).mean() > 0.2)),  # red label of its MTL's jpg
    ],
)
def test_every_real_mesh_format_renders_with_its_colours(gl, name, colour_test):
    scene = load_scene(MESHES / name, None, background=(0.0, 0.0, 0.0))
    image = _look_at_whole(gl, scene)
    mask = _object_mask(image, (0.0, 0.0, 0.0))
    assert mask.mean() > 0.05, "blank frame"
    pixels = image[mask].astype(float)
    assert pixels.mean() > 40, "object too dark"
    assert colour_test(pixels)


def test_ply_vertex_colours_and_stl_render(gl, tmp_path):
    box = trimesh.creation.box((1.0, 1.0, 1.0))
    box.visual.vertex_colors = np.tile([20, 40, 230, 255], (len(box.vertices), 1))
    box.export(tmp_path / "blue.ply")
    trimesh.creation.icosphere().export(tmp_path / "ball.stl")
    blue = _look_at_whole(gl, load_scene(tmp_path / "blue.ply", None, background=(0.0, 0.0, 0.0)))
    pixels = blue[_object_mask(blue, (0, 0, 0))].astype(float)
    assert (pixels[:, 2] > pixels[:, 0] + 60).mean() > 0.9
    ball = _look_at_whole(gl, load_scene(tmp_path / "ball.stl", None, background=(0.0, 0.0, 0.0)))
    assert _object_mask(ball, (0, 0, 0)).mean() > 0.1


def test_directional_shadows_work_with_the_numpy2_shim(gl):
    """pyrender's shadow pass sizes its light frustum from scene.scale, which goes through np.infty."""
    from flythrough.gl.platform import load_pyrender

    scene = load_scene(None, "shapes")
    plain = _look_at_whole(gl, scene)
    shadowed = gl.render(scene.pyrender, flags=load_pyrender().RenderFlags.SHADOWS_DIRECTIONAL).color
    changed = np.abs(shadowed.astype(int) - plain).sum(axis=-1) > 20
    assert 0.01 < changed.mean() < 0.5  # shadows fall on part of the ground


def test_msaa_off_is_deterministic_and_really_off(tmp_path):
    scene = load_scene(None, "shapes")
    pose = look_at(np.array([3.0, 2.5, 4.0]), np.array([0.0, 0.4, 0.0]))
    first = _render_one(scene, pose, tmp_path / "a", msaa=0)
    again = _render_one(scene, pose, tmp_path / "b", msaa=0)
    smooth = _render_one(scene, pose, tmp_path / "c", msaa=4)
    np.testing.assert_array_equal(first, again)
    assert len(np.unique(first.reshape(-1, 3), axis=0)) < len(np.unique(smooth.reshape(-1, 3), axis=0))


def _srgb_to_linear(levels):
    x = np.asarray(levels, dtype=float) / 255.0
    return np.where(x <= 0.04045, x / 12.92, ((x + 0.055) / 1.055) ** 2.4)


def _linear_to_srgb(v):
    return np.rint(255.0 * np.where(v <= 0.0031308, 12.92 * v, 1.055 * v ** (1 / 2.4) - 0.055)).astype(np.uint8)


@pytest.mark.parametrize("factor", [2, 3])
def test_ssaa_is_the_large_render_box_filtered_in_linear_light(tmp_path, factor):
    """The accumulator's N x N sub-pixel samples are the pixel centres of a render N times larger: its box filter,
    averaged in linear light (the old --ssaa averaged sRGB levels, which darkens every edge)."""
    scene = load_scene(None, "shapes")
    pose = look_at(np.array([3.0, 2.5, 4.0]), np.array([0.0, 0.4, 0.0]))
    big_size = {"width": factor * W, "height": factor * H}
    render_poses(scene, pose[None], 45.0, **big_size, out_dir=tmp_path / "big", msaa=0, quiet=True)
    render_poses(scene, pose[None], 45.0, width=W, height=H, out_dir=tmp_path / "ss", msaa=0, ssaa=factor, quiet=True)
    big = _png(tmp_path / "big" / "frame_000000.png")
    blocks = _srgb_to_linear(big).reshape(H, factor, W, factor, 3)
    expected = _linear_to_srgb(blocks.mean(axis=(1, 3)))
    actual = _png(tmp_path / "ss" / "frame_000000.png")
    result = compare(actual, expected)
    # measured: at most 3 edge pixels of 14400 where a sample falls the other side of an edge, PSNR >= 59 dB
    assert result.over <= 5 and result.psnr > 55.0, result
    old = np.rint(big.reshape(H, factor, W, factor, 3).mean(axis=(1, 3)))
    assert (actual.astype(int) >= old - 1).mean() > 0.999  # the sRGB curve is concave: linear means are brighter
    assert (actual.astype(int) > old + 16).mean() > 0.002  # ... and clearly so on edges


def test_alpha_makes_the_background_transparent(tmp_path):
    scene = load_scene(None, "shapes")
    centre = np.array([0.0, 0.4, 0.0])
    image = _render_one(scene, look_at(np.array([0.0, 9.0, 0.5]), centre), tmp_path, alpha=True, ssaa=2)
    assert image.shape == (H, W, 4)
    assert image[0, 0, 3] == 0 and image[-1, -1, 3] == 0
    assert image[H // 2, W // 2, 3] == 255
    assert json.loads((tmp_path / "manifest.json").read_text())["alpha"] is True


@pytest.mark.parametrize(("ssaa", "msaa"), [(1, 4), (2, 0), (3, 0)])
def test_alpha_edges_carry_the_surface_colour_not_the_background(tmp_path, ssaa, msaa):
    """A frame with alpha composited on white (or black) is the render on a white (black) background: its edge
    pixels hold the surfaces' own (straight) colour, not the scene's background colour (a grey halo on white).
    Measured before the fix: mean error 15.7 levels on the edges at ssaa 2 (mean RGB 108 against 182 inside)."""
    pose = look_at(np.array([0.0, 9.0, 0.5]), np.array([0.0, 0.4, 0.0]))
    rgba = _render_one(load_scene(None, "shapes", background=(0.5, 0.2, 0.8)), pose, tmp_path / "a", alpha=True,
                       ssaa=ssaa, msaa=msaa)
    alpha = rgba[..., 3:].astype(np.float64) / 255
    edge = (rgba[..., 3] > 0) & (rgba[..., 3] < 255)
    assert edge.sum() > 50
    for level in (0.0, 1.0):
        flat = _render_one(load_scene(None, "shapes", background=(level,) * 3), pose, tmp_path / f"on{level}",
                           ssaa=ssaa, msaa=msaa).astype(np.float64)
        if ssaa == 1:  # the GPU's multisample resolve mixes stored (sRGB) values
            composite = alpha * rgba[..., :3] + (1 - alpha) * 255 * level
        else:  # the accumulator mixes its (unmixed) samples in linear light
            linear = alpha * _srgb_to_linear(rgba[..., :3]) + (1 - alpha) * level
            composite = _linear_to_srgb(linear).astype(np.float64)
        error = np.abs(composite - flat)[edge]
        assert error.mean() < 2.0 and np.percentile(error, 99) < 12, (level, error.mean(), error.max())


def test_depth_maps_hold_distances_along_the_view_axis(tmp_path):
    """Looking straight down from 5 units above the ground: ground depth is 5 at every pixel, tops are closer."""
    scene = load_scene(None, "shapes")
    pose = look_at(np.array([0.0, 5.0, 0.0]), np.zeros(3), up=(0.0, 0.0, -1.0))
    _render_one(scene, pose, tmp_path / "npy", depth="npy")
    _render_one(scene, pose, tmp_path / "png", depth="png")
    depth = np.load(tmp_path / "npy" / "depth" / "frame_000000.npy")
    assert depth.dtype == np.float32 and depth.shape == (H, W)
    values, counts = np.unique(np.round(depth, 3), return_counts=True)
    assert values[np.argmax(counts)] == pytest.approx(5.0, abs=2e-3)
    hit = depth[depth > 0]
    assert hit.min() >= 3.8 - 1e-3 and hit.max() <= 5.0 + 2e-3  # the tallest tops are at y = 1.2
    manifest = json.loads((tmp_path / "png" / "manifest.json").read_text())
    counts16 = _png(tmp_path / "png" / "depth" / "frame_000000.png")
    assert counts16.dtype == np.uint16
    np.testing.assert_allclose(counts16 * manifest["depth"]["scale"], depth, atol=manifest["depth"]["scale"])


def _orbit_render(out_dir, n=6, **options):
    scene = load_scene(None, "shapes")
    poses = orbit(n, np.array([0.0, 0.4, 0.0]), 5.0, 2.5)
    return render_poses(scene, poses, 45.0, width=W, height=H, out_dir=out_dir, fps=6, quiet=True, **options)


def test_rerun_redoes_only_missing_and_corrupt_frames(tmp_path):
    first = _orbit_render(tmp_path)
    assert first.rendered == tuple(range(6))
    original = {i: (tmp_path / f"frame_{i:06d}.png").read_bytes() for i in range(6)}
    frame2 = tmp_path / "frame_000002.png"
    frame2.write_bytes(original[2][:-40])  # truncated
    (tmp_path / "frame_000004.png").unlink()  # missing
    again = _orbit_render(tmp_path)
    assert again.rendered == (2, 4) and again.skipped == (0, 1, 3, 5)
    assert all((tmp_path / f"frame_{i:06d}.png").read_bytes() == original[i] for i in range(6))


def test_without_logs_frames_are_checked_by_decoding(tmp_path):
    _orbit_render(tmp_path)
    for log in (tmp_path / ".flythrough").glob("progress-*.jsonl"):
        log.unlink()
    frame3 = tmp_path / "frame_000003.png"
    frame3.write_bytes(frame3.read_bytes()[:100])
    assert _orbit_render(tmp_path).rendered == (3,)
    assert _orbit_render(tmp_path).rendered == ()


def test_overwrite_renders_again(tmp_path):
    _orbit_render(tmp_path)
    assert _orbit_render(tmp_path, overwrite=True, frames="1:3").rendered == (1, 2)


def test_another_shot_in_the_same_directory_is_refused_then_replaced_with_overwrite(tmp_path):
    _orbit_render(tmp_path, n=6)
    with pytest.raises(RenderError, match=r"holds 6 frame\(s\) of a different shot.*--overwrite"):
        _orbit_render(tmp_path, n=4)
    replaced = _orbit_render(tmp_path, n=4, overwrite=True)
    assert replaced.rendered == (0, 1, 2, 3)
    assert sorted(p.name for p in tmp_path.glob("frame_*.png")) == [f"frame_{i:06d}.png" for i in range(4)]
    assert json.loads((tmp_path / "manifest.json").read_text())["frame_count"] == 4


def test_frame_files_without_a_manifest_are_not_overwritten(tmp_path):
    (tmp_path / "frame_000000.png").write_bytes(b"someone else's")
    with pytest.raises(RenderError, match=r"no manifest\.json"):
        _orbit_render(tmp_path)
    assert (tmp_path / "frame_000000.png").read_bytes() == b"someone else's"


def test_manifest_describes_the_shot_and_the_frames_rendered_so_far(tmp_path):
    _orbit_render(tmp_path, n=6, frames="0:6:2")
    manifest = json.loads((tmp_path / "manifest.json").read_text())
    assert manifest["fps"] == 6 and manifest["width"] == W and manifest["height"] == H
    assert manifest["frame_count"] == 6 and manifest["frame_pattern"] == "frame_{index:06d}.png"
    assert [f["index"] for f in manifest["frames"]] == [0, 2, 4]  # no records for frames not asked for
    _orbit_render(tmp_path, n=6, frames="1:6:2")
    manifest = json.loads((tmp_path / "manifest.json").read_text())
    poses = orbit(6, np.array([0.0, 0.4, 0.0]), 5.0, 2.5)
    np.testing.assert_allclose([f["camera_to_world"] for f in manifest["frames"]], poses)
    assert [f["time"] for f in manifest["frames"]] == pytest.approx(np.arange(6) / 6)


def test_unwritable_output_directory_is_a_render_error(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    with pytest.raises(RenderError, match="cannot write to"):
        _orbit_render(blocker / "frames")


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"ssaa": 0}, "ssaa"),
        ({"depth": "exr"}, "depth"),
        ({"width": 0}, "width"),
        ({"fov": 190.0}, "fov"),
        ({"frames": "1:x"}, "--frames"),
        ({"shard": "2/2"}, "--shard"),
        ({"pattern": "frame.png"}, "pattern"),
    ],
)
def test_bad_options_are_input_errors(tmp_path, options, match):
    scene = load_scene(None, "shapes")
    arguments = {"width": W, "height": H, "out_dir": tmp_path, "quiet": True, "fov": 45.0} | options
    fov = arguments.pop("fov")
    with pytest.raises(InputError, match=match):
        render_poses(scene, orbit(2, np.zeros(3), 5.0, 2.0), fov, **arguments)


def test_bad_pose_arrays_are_input_errors(tmp_path):
    scene = load_scene(None, "shapes")
    with pytest.raises(InputError, match=r"camera_to_world has shape \(3, 4\)"):
        render_poses(scene, np.eye(4)[:3], 45.0, width=W, height=H, out_dir=tmp_path)
    with pytest.raises(InputError, match="NaN"):
        render_poses(scene, np.full((1, 4, 4), np.nan), 45.0, width=W, height=H, out_dir=tmp_path)

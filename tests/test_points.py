"""Point clouds: exact unlit colours where points project, disc sizes in pixels and scene units, depth, LAS/LAZ."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from render_helpers import look_at, needs_gl

from flythrough.errors import SceneError
from flythrough.gl.offscreen import Offscreen
from flythrough.scene.scene import load_scene

pytestmark = needs_gl

W, H, FOV = 320, 240, 50.0
BLACK = (0.0, 0.0, 0.0)


def _project(pose: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(N, 2) pixel (column, row) of world points for an OpenGL camera-to-world pose, worked out here."""
    eye = (np.linalg.inv(pose) @ np.column_stack([points, np.ones(len(points))]).T).T[:, :3]
    focal = 0.5 * H / np.tan(np.radians(FOV) / 2)
    return np.column_stack([W / 2 + focal * eye[:, 0] / -eye[:, 2], H / 2 - focal * eye[:, 1] / -eye[:, 2]])


def _render(path, pose, *, msaa=4, **options) -> np.ndarray:
    scene = load_scene(path, None, background=BLACK, **options)
    scene.set_camera(pose, fov=FOV, near=0.5, far=20.0, aspect=W / H)
    with Offscreen(W, H, msaa=msaa) as gl:
        return gl.render(scene.pyrender).color


def _grid_cloud(origin: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A 5 x 4 grid of points in the plane z = 0 around `origin`, each a different saturated colour."""
    x, y = np.meshgrid(np.linspace(-1.2, 1.2, 5), np.linspace(-0.8, 0.8, 4))
    points = origin + np.column_stack([x.ravel(), y.ravel(), np.zeros(x.size)])
    rng = np.random.default_rng(7)
    colours = np.column_stack([rng.integers(0, 256, (len(points), 3)), np.full(len(points), 255)]).astype(np.uint8)
    return points, colours


def _write_ply(path, points: np.ndarray, colours: np.ndarray) -> None:
    """An ASCII PLY of double-precision points with 8-bit colours (trimesh's exporter writes float32)."""
    header = ["ply", "format ascii 1.0", f"element vertex {len(points)}"]
    header += [f"property double {a}" for a in "xyz"] + [f"property uchar {c}" for c in ("red", "green", "blue")]
    rows = [" ".join([*map(repr, map(float, xyz)), *map(str, rgb)]) for xyz, rgb in zip(points, colours, strict=True)]
    path.write_text("\n".join([*header, "end_header", *rows, ""]))


@pytest.mark.parametrize("origin", [(0.0, 0.0, 0.0), (612_345.0, 4_234_567.0, 87.0)], ids=["origin", "utm"])
def test_points_show_their_file_colours_exactly_where_they_project(tmp_path, origin):
    """Unlit, sRGB in and out: the centre pixel of each disc is the file's colour (the lit shader gave 177, 70, 70
    for 230, 30, 30); georeferenced coordinates keep sub-pixel precision."""
    origin = np.asarray(origin)
    points, colours = _grid_cloud(origin)
    _write_ply(tmp_path / "grid.ply", points, colours)
    pose = look_at(origin + np.array([0.3, 0.2, 4.0]), origin)
    image = _render(tmp_path / "grid.ply", pose, point_size=7.0)
    pixels = _project(pose, points)
    found = image[pixels[:, 1].astype(int), pixels[:, 0].astype(int)].astype(int)
    assert np.abs(found - colours[:, :3]).max() <= 2
    assert (image.sum(axis=-1) > 0).mean() < 0.02  # only the discs, no stray geometry


@pytest.mark.parametrize("size", [4.0, 9.0, 15.0])
def test_point_size_is_the_disc_diameter_in_output_pixels(tmp_path, size):
    trimesh.PointCloud([[0.0, 0.0, 0.0]], colors=[[230, 30, 30, 255]]).export(tmp_path / "one.ply")
    image = _render(tmp_path / "one.ply", look_at(np.array([0.0, 0.0, 3.0]), np.zeros(3)), msaa=0, point_size=size)
    mask = (image == [230, 30, 30]).all(axis=-1)
    assert mask.sum() == (image.sum(axis=-1) > 0).sum()  # every lit pixel is exactly the point's colour
    diameter = size
    rows, cols = np.nonzero(mask)
    assert abs((cols.max() - cols.min() + 1) - diameter) <= 1
    assert abs((rows.max() - rows.min() + 1) - diameter) <= 1
    assert mask.sum() == pytest.approx(np.pi * diameter**2 / 4, rel=0.25)  # a disc, not a square


def test_point_size_world_is_a_diameter_in_scene_units(tmp_path):
    trimesh.PointCloud([[0.0, 0.0, 0.0], [0.0, 0.0, -4.0]], colors=[[40, 200, 90, 255]] * 2).export(tmp_path / "p.ply")
    pose = look_at(np.array([0.0, 0.0, 2.0]), np.zeros(3))
    image = _render(tmp_path / "p.ply", pose, msaa=0, point_size_world=0.25)
    mask = (image == [40, 200, 90]).all(axis=-1)
    focal = 0.5 * H / np.tan(np.radians(FOV) / 2)
    widths = mask.sum(axis=1)
    assert abs(widths.max() - 0.25 * focal / 2.0) <= 1  # the near point: 2 units away, hides the far one


def test_points_are_depth_tested_against_meshes_in_a_gltf_with_points_primitives(tmp_path):
    """A glTF POINTS primitive beside a triangle mesh: the point in front of the box shows, the one behind not."""
    box = trimesh.creation.box((1.0, 1.0, 1.0))
    box.visual.vertex_colors = [200, 200, 200, 255]
    cloud = trimesh.PointCloud([[0.0, 0.0, 0.8], [0.0, 0.3, -0.8]], colors=[[255, 0, 0, 255], [0, 0, 255, 255]])
    trimesh.Scene([box, cloud]).export(tmp_path / "mixed.glb")
    pose = look_at(np.array([0.0, 0.0, 4.0]), np.zeros(3))
    image = _render(tmp_path / "mixed.glb", pose, point_size=8.0).astype(int)
    front, back = _project(pose, np.array([[0.0, 0.0, 0.8], [0.0, 0.3, -0.8]])).astype(int)
    np.testing.assert_array_equal(image[front[1], front[0]], [255, 0, 0])
    assert abs(image[back[1], back[0], 0] - image[back[1], back[0], 2]) < 20  # grey box, not the blue point


def test_a_cloud_without_colours_is_coloured_by_height_along_up(tmp_path):
    trimesh.PointCloud([[0.0, -0.5, 0.0], [0.0, 0.5, 0.0]]).export(tmp_path / "bare.ply")
    pose = look_at(np.array([0.0, 0.0, 3.0]), np.zeros(3))
    image = _render(tmp_path / "bare.ply", pose, point_size=6.0).astype(int)
    low, high = _project(pose, np.array([[0.0, -0.5, 0.0], [0.0, 0.5, 0.0]])).astype(int)
    np.testing.assert_array_equal(image[low[1], low[0]], [68, 1, 84])  # the ramp's ends
    np.testing.assert_array_equal(image[high[1], high[0]], [253, 231, 37])


def _las(path, points, *, rgb=None, intensity=None):
    laspy = pytest.importorskip("laspy", reason="laspy (the 'las' extra) is not installed")
    header = laspy.LasHeader(point_format=3 if rgb is not None else 1, version="1.2")
    header.offsets, header.scales = points.min(axis=0), np.full(3, 1e-4)
    las = laspy.LasData(header)
    las.x, las.y, las.z = points.T
    if rgb is not None:
        las.red, las.green, las.blue = (np.asarray(rgb, dtype=np.uint16) * 257).T  # 8-bit scaled to 16-bit
    if intensity is not None:
        las.intensity = intensity
    las.write(path)


@pytest.mark.parametrize("suffix", ["las", "laz"])
def test_las_renders_the_same_as_the_equivalent_ply(tmp_path, suffix):
    if suffix == "laz":
        laspy = pytest.importorskip("laspy", reason="laspy (the 'las' extra) is not installed")
        if not laspy.LazBackend.detect_available():
            pytest.skip("no LAZ backend (lazrs) installed")
    points, colours = _grid_cloud(np.array([350_000.0, 5_600_000.0, 40.0]))
    _las(tmp_path / f"grid.{suffix}", points, rgb=colours[:, :3])
    _write_ply(tmp_path / "grid.ply", points, colours)
    pose = look_at(points.mean(axis=0) + np.array([0.0, 0.0, 4.0]), points.mean(axis=0))
    las_image = _render(tmp_path / f"grid.{suffix}", pose, point_size=5.0)
    np.testing.assert_array_equal(las_image, _render(tmp_path / "grid.ply", pose, point_size=5.0))
    assert (las_image.sum(axis=-1) > 0).sum() > 20 * 10


def test_las_without_rgb_is_grey_by_intensity(tmp_path):
    points = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    _las(tmp_path / "grey.las", points, intensity=np.array([1000, 4000], dtype=np.uint16))
    pose = look_at(np.array([0.5, 0.0, 3.0]), np.array([0.5, 0.0, 0.0]))
    image = _render(tmp_path / "grey.las", pose, point_size=6.0).astype(int)
    dim, bright = _project(pose, points).astype(int)
    np.testing.assert_array_equal(image[dim[1], dim[0]], [64, 64, 64])  # 1000 / 4000 of 255, rounded
    np.testing.assert_array_equal(image[bright[1], bright[0]], [255, 255, 255])


def test_a_broken_las_file_is_a_scene_error_naming_it(tmp_path):
    pytest.importorskip("laspy", reason="laspy (the 'las' extra) is not installed")
    (tmp_path / "broken.las").write_bytes(b"LASF but not really a las file")
    with pytest.raises(SceneError, match=r"broken\.las.*not a readable LAS"):
        load_scene(tmp_path / "broken.las", None)


@pytest.mark.parametrize("options", [{"point_size": 0.0}, {"point_size_world": -1.0}, {"point_size": float("nan")}])
def test_bad_point_sizes_are_scene_errors(tmp_path, options):
    trimesh.PointCloud([[0.0, 0.0, 0.0]]).export(tmp_path / "one.ply")
    with pytest.raises(SceneError, match=next(iter(options))):
        load_scene(tmp_path / "one.ply", None, **options)


def test_the_spec_takes_point_size_or_point_size_world_not_both(tmp_path):
    from flythrough.errors import SpecError
    from flythrough.spec import load_spec

    (tmp_path / "scan.ply").write_text("ply\n")
    base = '[scene]\nmesh = "scan.ply"\n{}\n[path.position]\nkeys = [[0, 0, 5], [1, 0, 5]]\ntimes = [0, 1]\n'
    (tmp_path / "world.toml").write_text(base.format("point_size_world = 0.02"))
    assert load_spec(tmp_path / "world.toml").scene.point_size_world == 0.02
    assert load_spec(tmp_path / "world.toml").scene.point_size == 2.0
    (tmp_path / "both.toml").write_text(base.format("point_size = 3\npoint_size_world = 0.02"))
    with pytest.raises(SpecError, match=r"scene.*point_size \(pixels\) or point_size_world"):
        load_spec(tmp_path / "both.toml")
    (tmp_path / "zero.toml").write_text(base.format("point_size = 0"))
    with pytest.raises(SpecError, match=r"scene\.point_size"):
        load_spec(tmp_path / "zero.toml")


def test_the_scene_checks_see_points_as_spheres_of_point_size_world(tmp_path):
    """Clearance to a point cloud: the distance to the nearest point, less half of point_size_world."""
    from flythrough.animation.camera import shot_poses
    from flythrough.run.pipeline import produce
    from flythrough.spec import load_spec

    trimesh.PointCloud([[0.0, 0.0, 0.0], [0.0, 0.0, -50.0]]).export(tmp_path / "cloud.ply")
    spec = ('[scene]\nmesh = "cloud.ply"\n{}\n[output]\nfps = 4\n[path.position]\nkind = "linear"\n'
            'keys = [[-3, 0, 2], [3, 0, 2]]\ntimes = [0, 1]\n[path]\ntarget = [0, 0, -10]\n')
    for size, radius in (("point_size_world = 0.5", 0.25), ("point_size = 4", 0.0)):
        (tmp_path / "shot.toml").write_text(spec.format(size))
        shot = load_spec(tmp_path / "shot.toml")
        distance = np.linalg.norm(shot_poses(shot).camera_to_world[:, :3, 3], axis=1)  # to the point at 0
        np.testing.assert_allclose(produce(shot).check.frame_clearance, distance - radius, atol=1e-9)

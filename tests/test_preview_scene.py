"""The scene in the previews: orthographic renders aligned with the plots' axes, and the strip of key views."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh
from factory import write_spec
from PIL import Image
from render_helpers import needs_gl

from flythrough.cli import main
from flythrough.preview import path_figure, scene_box
from flythrough.preview.backdrop import SceneBackdrop, view_camera
from flythrough.preview.keys import key_panels, key_strip_figure
from flythrough.preview.paths import world_views
from flythrough.spec import load_spec

pytestmark = needs_gl

#: Where the red cube sits: a scene point whose plot coordinates every view knows.
CUBE = np.array([2.0, 0.5, -1.5])
PATH = "keys = [[-5, 1.5, 4], [0, 2.5, 5], [5, 1.5, 4]]"


def write_mesh(path: Path, solid: trimesh.Trimesh) -> Path:
    solid.unmerge_vertices()
    solid.visual.vertex_colors = np.array([230, 20, 20, 255], dtype=np.uint8)
    solid.export(path)
    return path


def spec(tmp_path: Path, mesh: Path, *, name: str = "shot", path: str = PATH, view: str = 'look = "ahead"') -> Path:
    text = f"""
[scene]
mesh = "{mesh.name}"

[output]
duration = 2
fps = 10
width = 320
height = 180

[path]
{view}

[path.position]
{path}
"""
    return write_spec(tmp_path, text, name=f"{name}.toml")


def cube_mesh(tmp_path: Path) -> Path:
    box = trimesh.creation.box((0.8, 0.8, 0.8))
    box.apply_translation(CUBE)
    return write_mesh(tmp_path / "cube.ply", box)


def figure_pixels(figure) -> np.ndarray:
    figure.canvas.draw()
    return np.asarray(figure.canvas.buffer_rgba())[..., :3].astype(int)


def test_view_camera_looks_along_the_views_depth_axis_from_the_viewers_side() -> None:
    views = world_views(np.array([0.0, 1.0, 0.0]))
    top = view_camera(views["top"], np.zeros(3), 10.0)
    np.testing.assert_allclose(top[:3, 3], [0, 10, 0])  # above the scene, looking down
    np.testing.assert_allclose(top[:3, 0], [1, 0, 0])  # screen right is +x
    np.testing.assert_allclose(top[:3, 1], [0, 0, -1])  # screen up is -z: z grows down the page
    front = view_camera(views["front"], np.zeros(3), 10.0)
    np.testing.assert_allclose(front[:3, 3], [0, 0, 10])
    side = view_camera(views["side"], np.zeros(3), 10.0)
    np.testing.assert_allclose(side[:3, 3], [10, 0, 0])  # from the right
    for pose in (top, front, side):
        np.testing.assert_allclose(pose[:3, :3] @ pose[:3, :3].T, np.eye(3), atol=1e-12)
        assert np.linalg.det(pose[:3, :3]) == pytest.approx(1.0)


def test_a_scene_point_lands_on_its_plot_coordinates_in_every_view(tmp_path: Path) -> None:
    shot = load_spec(spec(tmp_path, cube_mesh(tmp_path)))
    with SceneBackdrop(shot) as backdrop:
        assert backdrop.failure is None
        figure = path_figure(shot, size=(1200, 800), bounds=scene_box(shot), backdrop=backdrop)
    pixels = figure_pixels(figure)
    height = pixels.shape[0]
    # red by hue, not level: the cube's flat-shaded top (crease angle) is lit to (238, 110, 110) from above
    red = (pixels[..., 0] > 150) & (pixels[..., 0] - pixels[..., 1] > 90) & (pixels[..., 0] - pixels[..., 2] > 90)
    views = world_views(np.asarray(shot.scene.up))
    axes = {ax.get_title(): ax for ax in figure.axes}
    for name, ((h, _), (v, _)) in views.items():
        ax = axes[f"{name} view"]
        box = ax.get_window_extent()
        rows, cols = np.nonzero(red[int(height - box.y1):int(height - box.y0), int(box.x0):int(box.x1)])
        assert len(rows) > 200, f"{name}: the cube is not drawn"
        found = np.array([cols.mean() + int(box.x0), height - (rows.mean() + int(height - box.y1))])
        expected = ax.transData.transform((CUBE[h], CUBE[v]))
        # the cube's face toward the viewer is centred on its centre: its pixels' centroid is the projection
        np.testing.assert_allclose(found, expected, atol=2.0, err_msg=f"{name} view")


def test_the_scene_drawing_differs_between_two_meshes_under_the_same_path(tmp_path: Path) -> None:
    sphere = trimesh.creation.icosphere(subdivisions=2, radius=0.6)
    sphere.apply_translation(CUBE)
    meshes = [cube_mesh(tmp_path), write_mesh(tmp_path / "sphere.ply", sphere)]
    drawn = []
    for number, mesh in enumerate(meshes):
        shot = load_spec(spec(tmp_path, mesh, name=f"shot{number}"))
        with SceneBackdrop(shot) as backdrop:
            path_figure(shot, bounds=scene_box(shot), backdrop=backdrop)
        drawn.append(backdrop.images)
    for name in ("top", "front", "side"):
        cube, ball = (images[name][..., 3] > 0 for images in drawn)
        assert cube.sum() > 100 and ball.sum() > 100
        # a 0.8 square's silhouette against a disc of radius 0.6: they differ by about 0.5 of the square's area
        assert (cube != ball).sum() > 0.3 * cube.sum(), name


def test_the_key_strip_has_one_panel_per_key_labelled_with_index_and_time(tmp_path: Path) -> None:
    shot = load_spec(spec(tmp_path, cube_mesh(tmp_path), path=PATH + "\ntimes = [0, 0.5, 2]",
                          view=f"target = {CUBE.tolist()}"))
    panels = key_panels(shot)
    assert [p.label for p in panels] == ["key 0 · 0.00 s", "key 1 · 0.50 s", "key 2 · 2.00 s"]
    figure = key_strip_figure(shot, width=160)
    images = [ax.get_images() for ax in figure.axes]
    assert [len(i) for i in images] == [1, 1, 1]
    assert [ax.get_title() for ax in figure.axes] == [p.label for p in panels]
    arrays = [np.asarray(i[0].get_array()) for i in images]
    assert all(a.shape == (90, 160, 3) for a in arrays)
    for a in arrays:  # each looks at the cube: it is in the middle of the picture
        rows, cols = np.nonzero(np.abs(a.astype(int) - a[0, 0]).sum(axis=-1) > 30)  # not the background
        assert len(rows) > 30
        np.testing.assert_allclose([cols.mean(), rows.mean()], [79.5, 44.5], atol=3.0)
    assert not np.array_equal(arrays[0], arrays[2])  # from another side


def test_approximating_families_show_the_path_point_nearest_each_key(tmp_path: Path) -> None:
    keys = [[-6, 1.5, 4], [-4, 2.5, 5], [-1, 2, 5], [1, 2.5, 5], [4, 1.5, 5], [6, 2, 4]]
    shot = load_spec(spec(tmp_path, cube_mesh(tmp_path), path=f"kind = \"bspline\"\nkeys = {keys}"))
    panels = key_panels(shot)
    assert [p.label.split(" ·")[0] for p in panels] == [f"near key {i}" for i in range(6)]
    # the B-spline starts and ends inside its control polygon: the end keys' nearest points are its ends,
    # so the start and the end need no panels of their own
    assert panels[0].time == 0.0 and panels[-1].time == 2.0
    assert 0.0 < panels[2].time < panels[3].time < 2.0


def test_preview_keys_on_the_command_line(tmp_path: Path) -> None:
    path = spec(tmp_path, cube_mesh(tmp_path), path="closed = true\n" + PATH.replace("]]", "], [0, 1, -6]]"))
    text = path.read_text().replace("[path.position]\nclosed = true", "[path.position]").replace(
        '[path]\n', '[path]\nclosed = true\n')
    path.write_text(text)
    out = tmp_path / "keys.png"
    assert main(["preview", str(path), "--keys", "-o", str(out)]) == 0
    with Image.open(out) as image:
        assert image.size[0] > 4 * 320  # four keys of a closed path: four panels in one row
    assert len(key_panels(load_spec(path))) == 4
    with pytest.raises(SystemExit) as refused:  # argparse: one of --keys and --timing
        main(["preview", str(path), "--keys", "--timing", "-o", str(tmp_path / "both.png")])
    assert refused.value.code == 2 and not (tmp_path / "both.png").exists()


@pytest.mark.parametrize("camera", ['projection = "equirectangular"', 'projection = "fisheye"\nfisheye_fov = 190',
                                    'projection = "orthographic"\northo_height = 3.0'])
def test_a_key_panel_is_the_frame_render_draws_through_its_projection(tmp_path: Path, camera: str) -> None:
    """The first key's panel (0 s) against frame 0 of `render` of the same spec at the same size."""
    from flythrough.preview.keys import key_renders

    path = spec(tmp_path, cube_mesh(tmp_path), path=PATH + "\ntimes = [0, 0.5, 2]", view=f"target = {CUBE.tolist()}")
    path.write_text(path.read_text().replace("width = 320\nheight = 180", "width = 160\nheight = 80")
                    + f"\n[camera]\n{camera}\n")
    shot = load_spec(path)
    images, _ = key_renders(shot, key_panels(shot), width=160)
    assert main(["render", str(path), "-o", str(tmp_path / "out"), "--frames", "0:1", "--quiet"]) == 0
    with Image.open(tmp_path / "out" / "frame_000000.png") as frame:
        expected = np.asarray(frame.convert("RGB")).astype(int)
    assert images[0].shape == expected.shape == (80, 160, 3)
    assert np.abs(images[0].astype(int) - expected).max() <= 2
    assert (np.abs(expected - expected[0, 0]).sum(axis=-1) > 30).sum() > 10  # the cube is in the picture

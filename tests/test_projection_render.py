"""Resampled projections rendered through OpenGL: points at known directions land where the formulas say, a
seam-crossing edge stays continuous, the demo street has no seam, lines bend as OpenCV's models say, an
orthographic cube keeps its size, and the stereo pair is as far apart as omni-directional stereo puts it."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import pytest
import trimesh
from golden import read_png
from render_helpers import needs_gl, render_poses

from flythrough.animation.lens import CUBE_FACES, Lens, focal_length, project
from flythrough.render.projection import plan
from flythrough.scene.scene import load_scene

pytestmark = needs_gl

W360, H360 = 512, 256


def _scene(tmp_path: Path, meshes: dict[str, trimesh.Trimesh]):
    """Face-coloured meshes rendered unlit (ambient 1, no lights) on black."""
    scene = trimesh.Scene()
    for name, mesh in meshes.items():
        scene.add_geometry(mesh, node_name=name, geom_name=name)
    path = tmp_path / "scene.glb"
    scene.export(path)
    return load_scene(path, None, background=(0.0, 0.0, 0.0), ambient=1.0, lights=False)


def _coloured(mesh: trimesh.Trimesh, colour=(255, 255, 255)) -> trimesh.Trimesh:
    mesh.visual.face_colors = [*colour, 255]
    return mesh


def _ball(direction: np.ndarray, distance: float, radius: float) -> trimesh.Trimesh:
    ball = trimesh.creation.icosphere(subdivisions=4, radius=radius)
    ball.apply_translation(np.asarray(direction) * distance)
    return _coloured(ball)


def _render(scene, lens: Lens, out: Path, *, width: int, height: int, pose=None, fov=90.0, depth=None, **fields):
    pose = np.eye(4) if pose is None else pose
    render_poses(scene, pose[None], fov, width=width, height=height, out_dir=out, quiet=True, lens=lens,
                 depth=depth, near=0.05, far=50.0, **({"msaa": 0} | fields))
    return read_png(out / "frame_000000.png")


def _weights(image: np.ndarray) -> np.ndarray:
    x = image[..., :3].astype(np.float64) / 255.0
    return np.where(x <= 0.04045, x / 12.92, ((x + 0.055) / 1.055) ** 2.4).mean(axis=-1)


def _centroid(image: np.ndarray) -> np.ndarray:
    """(u, v) intensity centroid in linear light, pixel centres at +0.5."""
    weight = _weights(image)
    v, u = np.mgrid[: weight.shape[0], : weight.shape[1]] + 0.5
    return np.array([(weight * u).sum(), (weight * v).sum()]) / weight.sum()


def _direction(longitude: float, latitude: float) -> np.ndarray:
    lon, lat = math.radians(longitude), math.radians(latitude)
    return np.array([math.cos(lat) * math.sin(lon), math.sin(lat), -math.cos(lat) * math.cos(lon)])


@pytest.mark.parametrize(("longitude", "latitude"), [(20.0, 10.0), (45.0, 0.0), (-120.0, 25.0), (170.0, -35.0)])
def test_a_point_lands_at_its_longitude_and_latitude(tmp_path, longitude, latitude):
    """A small ball (0.8 degrees across) at a known direction: its centroid at the equirectangular pixel of that
    direction to 0.5 px, on a face, an edge (45 degrees) or across the back."""
    direction = _direction(longitude, latitude)
    scene = _scene(tmp_path, {"ball": _ball(direction, 5.0, 0.035)})
    image = _render(scene, Lens("equirectangular"), tmp_path / "out", width=W360, height=H360)
    expected, _ = project(Lens("equirectangular"), direction, width=W360, height=H360)
    assert np.linalg.norm(_centroid(image) - expected) < 0.5


def test_a_point_lands_on_the_fisheye_circle_of_its_angle(tmp_path):
    lens, side = Lens("fisheye", fisheye_fov=200.0), 240
    errors = []
    for i, (theta, azimuth) in enumerate([(30.0, 40.0), (75.0, -110.0), (95.0, 170.0)]):
        t, a = math.radians(theta), math.radians(azimuth)
        direction = np.array([math.sin(t) * math.cos(a), math.sin(t) * math.sin(a), -math.cos(t)])
        (tmp_path / str(i)).mkdir()
        scene = _scene(tmp_path / str(i), {"ball": _ball(direction, 5.0, 0.15)})  # 3.4 degrees, 4 px across
        image = _render(scene, lens, tmp_path / str(i) / "out", width=side, height=side, ssaa=2)
        r = focal_length(lens, side) * t  # r = f theta
        expected = np.array([side / 2 + r * math.cos(a), side / 2 - r * math.sin(a)])
        errors.append(np.linalg.norm(_centroid(image) - expected))
    assert max(errors) < 0.5, errors


def _bar(start: np.ndarray, end: np.ndarray, thickness: float) -> trimesh.Trimesh:
    """A thin box from ``start`` to ``end`` (a bright line in the scene)."""
    axis = np.asarray(end, float) - start
    box = trimesh.creation.box(extents=[np.linalg.norm(axis), thickness, thickness])
    x = axis / np.linalg.norm(axis)
    y = np.cross([0.0, 0.0, 1.0], x) if abs(x[2]) < 0.9 else np.cross([0.0, 1.0, 0.0], x)
    y /= np.linalg.norm(y)
    pose = np.eye(4)
    pose[:3, :3] = np.column_stack([x, y, np.cross(x, y)])
    pose[:3, 3] = (np.asarray(start, float) + end) / 2
    box.apply_transform(pose)
    return _coloured(box)


def test_a_seam_crossing_edge_stays_continuous(tmp_path):
    """A horizontal bar below the horizon running across the front/right cube edge (longitude 45): its row per
    column (intensity centroid) follows the closed-form curve of its centre line on both faces, with no step at
    the seam."""
    start, end = np.array([-1.0, -1.0, -3.0]), np.array([4.0, -1.0, -0.5])
    scene = _scene(tmp_path, {"bar": _bar(start, end, 0.1)})
    image = _render(scene, Lens("equirectangular"), tmp_path / "out", width=W360, height=H360, ssaa=2)
    weight = _weights(image)
    columns = np.arange(int(W360 * (25 / 360 + 0.5)), int(W360 * (65 / 360 + 0.5)))
    rows = np.arange(H360) + 0.5
    centre = (weight[:, columns] * rows[:, None]).sum(axis=0) / weight[:, columns].sum(axis=0)
    line, _ = project(Lens("equirectangular"), start + np.linspace(0, 1, 20001)[:, None] * (end - start),
                      width=W360, height=H360)
    error = centre - np.interp(columns + 0.5, line[:, 0], line[:, 1])  # u grows along the bar
    seam = round(W360 * (45 / 360 + 0.5)) - columns[0]  # the first column right of longitude 45
    assert np.abs(error).max() < 0.15, np.abs(error).max()  # measured: 0.08 px
    assert abs(error[seam] - error[seam - 1]) < 0.1, error[seam - 2:seam + 2]


def test_the_demo_street_has_no_visible_seam(tmp_path):
    """A 360 frame of the gallery street: across every cube edge neighbouring pixels differ on average no more
    than across the neighbouring pixel columns (the median over the seam's pixels of the difference across it,
    against the same one column to each side)."""
    from flythrough.run.driver import RenderOptions, render_frames
    from flythrough.run.pipeline import produce
    from flythrough.spec import load_spec

    spec = Path(__file__).resolve().parents[1] / "scenes" / "demo" / "demo.toml"
    written = load_spec(spec)
    shot = written.model_copy(update={"camera": written.camera.model_copy(update={"projection": "equirectangular"})})
    production = produce(shot, size=(W360, H360))
    scene = load_scene(None, "gallery", background=shot.scene.background, ambient=shot.scene.ambient)
    render_frames(scene, production, RenderOptions(out_dir=tmp_path, frames="60:61", quiet=True))
    image = read_png(tmp_path / "frame_000060.png").astype(np.float64)
    made = plan(production.lens, W360, H360)
    face = (made.nearest // (made.size[0] * made.size[1])).reshape(H360, W360)
    step = np.abs(np.diff(image, axis=1)).max(axis=-1)
    seam = face[:, 2:-1] != face[:, 1:-2]
    rows, cols = np.nonzero(seam)
    cols = cols + 1
    across = step[rows, cols]
    beside = np.maximum(step[rows, cols - 1], step[rows, cols + 1])
    assert np.mean(across) <= np.mean(beside) + 0.5, (np.mean(across), np.mean(beside))
    assert np.percentile(across - beside, 99) <= 8, np.percentile(across - beside, 99)


def _ribbon(y: float, z: float, width: float, reach: float) -> trimesh.Trimesh:
    """A flat horizontal strip facing the camera, ``width`` tall, centred on the line at height y, depth z, from
    x = -reach to reach."""
    corners = [[-reach, y - width / 2, z], [reach, y - width / 2, z], [reach, y + width / 2, z],
               [-reach, y + width / 2, z]]
    return _coloured(trimesh.Trimesh(corners, [[0, 1, 2], [0, 2, 3]], process=False))


def _line_rows(image: np.ndarray, columns: np.ndarray) -> np.ndarray:
    """The row (intensity centroid, pixel centres at +0.5) of a bright line in each column of the top half."""
    weight = _weights(image)[: image.shape[0] // 2 + 10, columns]
    rows = np.arange(len(weight)) + 0.5
    return (weight * rows[:, None]).sum(axis=0) / weight.sum(axis=0)


def _opencv_line(project_points, y: float, z: float, reach: float, focal: float, width: int, height: int,
                 coefficients, columns: np.ndarray) -> np.ndarray:
    """The rows where OpenCV's ``project_points`` puts the line (x, y, z), |x| <= reach, at the columns' centres."""
    xs = np.linspace(-reach, reach, 8001)
    points = np.column_stack([xs, np.full_like(xs, -y), np.full_like(xs, -z)])  # OpenCV's axes: y down, z ahead
    matrix = np.array([[focal, 0, width / 2 - 0.5], [0, focal, height / 2 - 0.5], [0, 0, 1]])  # centres on integers
    projected = project_points(points, matrix, np.array(coefficients, float))
    return np.interp(columns + 0.5, projected[:, 0] + 0.5, projected[:, 1] + 0.5)


# The renders are antialiased (4 x 4 SSAA, 4x MSAA) so that a centroid is good to a few hundredths of a pixel.
@pytest.mark.parametrize("coefficients", [(-0.18, 0.03, 0.0, 0.0), (0.1, 0.0, 0.002, -0.003)],
                         ids=["barrel", "pincushion-tangential"])
def test_a_straight_line_bends_as_opencv_project_points_puts_it(tmp_path, coefficients):
    """A straight strip in front of a distorted perspective camera: its row in every column is where
    cv2.projectPoints puts the line, to 0.1 px (measured: 0.06-0.07); the undistorted render keeps it straight."""
    width, height, fov, y, z = 320, 180, 70.0, 0.55, -2.0
    scene = _scene(tmp_path, {"strip": _ribbon(y, z, 0.04, 3.0)})
    columns = np.arange(30, width - 30)
    focal = (height / 2) / math.tan(math.radians(fov / 2))
    image = _render(scene, Lens(distortion=coefficients), tmp_path / "bent", width=width, height=height, fov=fov,
                    ssaa=4, msaa=4)
    expected = _opencv_line(lambda p, k, c: cv2.projectPoints(p, np.zeros(3), np.zeros(3), k, c)[0][:, 0], y, z,
                            3.0, focal, width, height, coefficients, columns)
    error = np.abs(_line_rows(image, columns) - expected)
    assert error.max() < 0.1, error.max()
    assert np.ptp(expected) > 2.5  # it does bend
    straight = _render(scene, Lens(), tmp_path / "straight", width=width, height=height, fov=fov, ssaa=4, msaa=4)
    rows = _line_rows(straight, columns)
    assert np.ptp(rows) < 0.1 and abs(rows.mean() - (height / 2 - focal * y / -z)) < 0.1


def test_a_straight_line_bends_as_opencv_fisheye_project_points_puts_it(tmp_path):
    """The same strip through a distorted equidistant fisheye: where cv2.fisheye.projectPoints puts it, to 0.1 px."""
    width, height, y, z = 320, 240, 0.55, -2.0
    coefficients = (0.05, -0.01, 0.002, -0.0005)
    lens = Lens("fisheye", fisheye_fov=160.0, distortion=coefficients)
    scene = _scene(tmp_path, {"strip": _ribbon(y, z, 0.04, 6.0)})  # to 72 degrees off axis
    columns = np.arange(60, width - 60)
    image = _render(scene, lens, tmp_path / "out", width=width, height=height, ssaa=4, msaa=4)
    expected = _opencv_line(
        lambda p, k, c: cv2.fisheye.projectPoints(p[None], np.zeros(3), np.zeros(3), k, c)[0][0], y, z, 6.0,
        focal_length(lens, height), width, height, coefficients, columns)
    error = np.abs(_line_rows(image, columns) - expected)
    assert error.max() < 0.1, error.max()
    assert np.ptp(expected) > 5  # a fisheye bows it (by 9.6 px here)


def test_an_orthographic_cube_keeps_its_size_and_its_parallel_edges(tmp_path):
    """A 1-unit cube seen along a diagonal through an orthographic camera: the frame's height spans
    ortho_height, so the cube's vertical edge is 1 / ortho_height of the frame wherever it stands."""
    width, height, span = 240, 180, 3.0
    cube = _coloured(trimesh.creation.box(extents=[1.0, 1.0, 1.0]))
    scene = _scene(tmp_path, {"cube": cube})
    pose = np.eye(4)
    pose[:3, 3] = [0.0, 0.0, 6.0]
    image = _render(scene, Lens("orthographic"), tmp_path / "out", width=width, height=height, pose=pose,
                    ortho_height=span)
    covered = _weights(image) > 0.5
    rows = np.flatnonzero(covered.any(axis=1))
    cols = np.flatnonzero(covered.any(axis=0))
    assert len(rows) == pytest.approx(height / span, abs=1)  # 60 px: exact to the pixel
    assert len(cols) == pytest.approx(height / span, abs=1)  # square pixels, no perspective
    far = np.eye(4)
    far[:3, 3] = [0.0, 0.0, 30.0]
    image = _render(scene, Lens("orthographic"), tmp_path / "far", width=width, height=height, pose=far,
                    ortho_height=span)
    assert (_weights(image) > 0.5).any(axis=1).sum() == len(rows)  # the same size from 5x farther away


def test_the_stereo_pair_is_omni_directional_stereo(tmp_path):
    """A ball 1.5 units ahead: in the left eye's panorama (top half) it stands 2 asin(r / D) further right than in
    the right eye's (bottom half), r = ipd / 2: the parallax of two eyes 6.4 cm apart."""
    distance, ipd = 1.5, 0.064
    scene = _scene(tmp_path, {"ball": _ball(np.array([0.0, 0.0, -1.0]), distance, 0.02)})
    lens = Lens("equirectangular", stereo="top-bottom", ipd=ipd)
    image = _render(scene, lens, tmp_path / "out", width=W360, height=W360)
    left, right = _centroid(image[: W360 // 2]), _centroid(image[W360 // 2:])
    expected = 2 * math.asin(ipd / 2 / distance) * W360 / (2 * math.pi)
    assert left[0] - right[0] == pytest.approx(expected, abs=0.25)
    assert left[1] == pytest.approx(right[1], abs=0.1)


def test_a_panoramas_depth_is_the_distance_along_the_ray(tmp_path):
    direction = _direction(120.0, 20.0)
    scene = _scene(tmp_path, {"ball": _ball(direction, 4.0, 0.5)})
    _render(scene, Lens("equirectangular"), tmp_path / "out", width=W360, height=H360, depth="npy")
    depth = np.load(tmp_path / "out" / "depth" / "frame_000000.npy")
    (u, v), _ = project(Lens("equirectangular"), direction, width=W360, height=H360)
    assert depth[int(v), int(u)] == pytest.approx(3.5, abs=0.02)  # the ball's near side, along the ray
    assert depth[0, 0] == 0.0


def test_every_cube_face_is_lit_by_the_frames_headlight(tmp_path):
    """A lit grey scene seen all round: the six faces' renders agree where they meet (no lighting seam)."""
    sphere = trimesh.creation.icosphere(subdivisions=4, radius=10.0)
    sphere.invert()
    scene_file = tmp_path / "room.glb"
    trimesh.Scene({"room": sphere}).export(scene_file)
    scene = load_scene(scene_file, None, background=(0, 0, 0), ambient=0.3, lights=True)
    image = _render(scene, Lens("equirectangular"), tmp_path / "out", width=W360, height=H360).astype(float)
    column = int(W360 * (45 / 360 + 0.5))
    rows = slice(H360 // 3, 2 * H360 // 3)
    assert np.abs(image[rows, column] - image[rows, column - 1]).max() <= 3
    assert CUBE_FACES.shape == (6, 3, 3)


def test_the_demo_rendered_as_a_360_video_is_recognised_as_one(tmp_path):
    """`flythrough render scenes/demo/demo.toml --video` with projection = "equirectangular" (a short, small
    copy): the mp4 carries the spherical boxes a player reads."""
    from cli_helpers import run_cli
    from test_spherical import _ffmpeg_side_data
    from test_video import read_video

    from flythrough.output.spherical import read_spherical

    text = (Path(__file__).resolve().parents[1] / "scenes" / "demo" / "demo.toml").read_text()
    text = text.replace("fov = 55.0", 'projection = "equirectangular"').replace("width = 1280", "width = 256")
    text = text.replace("height = 720", "height = 128").replace("duration = 8.0", "duration = 0.2")
    text = text.replace('dir = "../../renders/demo"', f'dir = "{tmp_path / "out"}"')
    spec = tmp_path / "demo360.toml"
    spec.write_text(text)
    made = run_cli("render", spec, "--video", "--quiet")
    assert made.returncode == 0, made.stderr
    video = tmp_path / "out" / "demo360.mp4"
    assert read_spherical(video)["v2"] == {"stereo": "mono", "projection": "equirectangular", "source": "flythrough"}
    assert "Spherical Mapping: equirectangular" in _ffmpeg_side_data(video)
    frames, _ = read_video(video)
    assert len(frames) == 6 and frames[0].shape == (128, 256, 3) and frames[0].std() > 10  # not a blank frame


def test_a_size_that_is_not_two_to_one_is_refused_before_any_frame(tmp_path):
    """--size overrides the spec's 2:1 frame after it was validated: the render refuses it, exit 2, nothing written."""
    from cli_helpers import run_cli

    spec = tmp_path / "pano.toml"
    spec.write_text('[scene]\nbuiltin = "shapes"\n[output]\nwidth = 128\nheight = 64\nfps = 4\nframes = 2\n'
                    '[camera]\nprojection = "equirectangular"\n[path]\ntarget = [0, 0.5, 0]\n[path.position]\n'
                    'keys = [[4, 1.6, 0], [0, 2, 4]]\n')
    done = run_cli("render", spec, "-o", tmp_path / "out", "--size", "640x360")
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert ("camera.projection = 'equirectangular': an equirectangular frame is 2:1; got 640x360 (--size or "
            "[output] width and height)") in done.stderr
    assert not (tmp_path / "out").exists()


def test_a_panoramas_alpha_edges_carry_the_surface_colour(tmp_path):
    """With --alpha, every cube face is un-mixed from the background before the resampling (as the sample average
    does): the partly covered pixels round a white ball on black hold white, not white darkened by the black."""
    scene = _scene(tmp_path, {"ball": _ball(_direction(30.0, 10.0), 3.0, 0.6)})
    rgba = _render(scene, Lens("equirectangular"), tmp_path / "out", width=W360, height=H360, alpha=True, msaa=4)
    edge = (rgba[..., 3] > 0) & (rgba[..., 3] < 255)
    assert edge.sum() > 30
    assert rgba[edge][:, :3].min() >= 250, np.sort(rgba[edge][:, :3].min(axis=1))[:10]

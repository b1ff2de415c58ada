"""Motion blur, depth of field and determinism, rendered: streak lengths and blur circles measured in pixels
against their closed forms, sharpness of the focus plane against the pinhole render, byte-identical reruns
and shards."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest
import trimesh
from golden import read_png
from render_helpers import look_at, needs_gl, render_poses

from flythrough.animation.camera import shot_poses
from flythrough.animation.exposure import Exposure, shot_exposure
from flythrough.animation.samples import sample_pattern
from flythrough.cli import main
from flythrough.scene.scene import load_scene
from flythrough.spec import parse_spec

pytestmark = needs_gl
W, H, FOV = 160, 120, 40.0
#: Pixels per scene unit at distance d: H / (2 d tan(fov / 2)).
PIXELS_PER_UNIT_AT_1 = H / (2.0 * np.tan(np.radians(FOV) / 2.0))


def _linear(image: np.ndarray) -> np.ndarray:
    """sRGB bytes -> linear light, grey (mean of the channels)."""
    x = image[..., :3].astype(np.float64) / 255.0
    return np.where(x <= 0.04045, x / 12.92, ((x + 0.055) / 1.055) ** 2.4).mean(axis=-1)


def _flat_scene(tmp_path: Path, meshes: dict[str, trimesh.Trimesh]) -> Path:
    """A .glb of named, face-coloured meshes (rendered unlit: ambient 1, no lights, black background)."""
    scene = trimesh.Scene()
    for name, mesh in meshes.items():
        scene.add_geometry(mesh, node_name=name, geom_name=name)
    path = tmp_path / "scene.glb"
    scene.export(path)
    return path


def _load(path: Path):
    return load_scene(path, None, background=(0.0, 0.0, 0.0), ambient=1.0, lights=False)


def _white(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    mesh.visual.face_colors = [255, 255, 255, 255]
    return mesh


def _checker(x0: float, x1: float, y0: float, y1: float, z: float, cell: float, *, split: float | None = None):
    """A plane at depth z facing +Z, black and white cells of `cell` units; below y = 0 with `split` it is white
    left of x = split and black right of it (a straight edge to measure blur on)."""
    vertices, faces, colours = [], [], []
    for i, x in enumerate(np.arange(x0, x1 - 1e-9, cell)):
        for j, y in enumerate(np.arange(y0, y1 - 1e-9, cell)):
            base = len(vertices)
            white = (i + j) % 2 == 0 if split is None or y >= 0 else x + cell / 2 < split
            depth = z + (1e-4 if white else 0.0)  # cells of two colours share no vertex (loading merges them)
            vertices += [[x, y, depth], [x + cell, y, depth], [x + cell, y + cell, depth], [x, y + cell, depth]]
            faces += [[base, base + 1, base + 2], [base, base + 2, base + 3]]
            colours += [[255, 255, 255, 255] if white else [0, 0, 0, 255]] * 2
    mesh = trimesh.Trimesh(np.array(vertices), np.array(faces), process=False)
    mesh.visual.face_colors = np.array(colours, dtype=np.uint8)
    return mesh


def _render(scene, pose, out_dir: Path, *, exposure: Exposure | None = None, frames=None, fov=FOV) -> list:
    poses = np.asarray(pose).reshape(-1, 4, 4)
    render_poses(scene, poses, fov, width=W, height=H, out_dir=out_dir, quiet=True, msaa=0, exposure=exposure,
                  frames=frames)
    return [read_png(path) for path in sorted(out_dir.glob("frame_*.png"))]


# --- motion blur ------------------------------------------------------------------------------------------

DISTANCE, RADIUS, SHUTTER, FPS = 5.0, 0.2, 0.5, 30.0


def _row_extent(image: np.ndarray, level: float) -> tuple[int, int]:
    """Width and height in pixels of what is brighter than `level` (linear light)."""
    rows, cols = np.nonzero(_linear(image) > level)
    return int(cols.max() - cols.min() + 1), int(rows.max() - rows.min() + 1)


def _ball_exposure(speed: float, shutter: float, samples: int = 16) -> Exposure:
    """A fixed camera on +Z looking at the origin; the ball moving along +X at `speed` units/s, at 0 at t = 0."""
    pattern = sample_pattern(samples)
    times = pattern.time[None] * shutter / FPS
    camera = look_at(np.array([0.0, 0.0, DISTANCE]), np.zeros(3))
    ball = np.repeat(np.eye(4)[None, None], samples, axis=1)
    ball[..., 0, 3] = speed * times
    return Exposure(
        camera_to_world=np.repeat(camera[None, None], samples, axis=1), fov=np.full((1, samples), FOV),
        lens=np.zeros((1, samples, 2)), focus=np.full((1, samples), np.inf), jitter=pattern.jitter, time=times,
        objects={"ball": (ball, np.eye(4)[None])},
    )


def _streak_length(image: np.ndarray, disc: np.ndarray, samples: int) -> float:
    """The streak's length: its extent at half one sample's brightness, less the still disc's diameter."""
    return _row_extent(image, 0.5 / samples)[0] - _row_extent(disc, 0.5)[0]


@pytest.fixture(scope="module")
def ball_scene(tmp_path_factory):
    return _load(_flat_scene(tmp_path_factory.mktemp("ball"), {"ball": _white(trimesh.creation.icosphere(3, RADIUS))}))


def test_a_moving_ball_leaves_a_streak_of_its_speed_times_the_shutter(ball_scene, tmp_path):
    speed = 60.0  # units per second: 1 unit during the shutter, 33 pixels at the ball's distance
    camera = look_at(np.array([0.0, 0.0, DISTANCE]), np.zeros(3))
    (disc,) = _render(ball_scene, camera, tmp_path / "still", exposure=_ball_exposure(speed, 0.0))
    (blurred,) = _render(ball_scene, camera, tmp_path / "blur", exposure=_ball_exposure(speed, SHUTTER))
    expected = speed * SHUTTER / FPS * PIXELS_PER_UNIT_AT_1 / DISTANCE
    assert _streak_length(blurred, disc, 16) == pytest.approx(expected, abs=1.5 + 0.1 * expected)
    assert _row_extent(blurred, 0.5 / 16)[1] == _row_extent(disc, 0.5)[1]  # blurred along the motion only


def test_zero_shutter_gives_the_still_disc(ball_scene, tmp_path):
    camera = look_at(np.array([0.0, 0.0, DISTANCE]), np.zeros(3))
    (disc,) = _render(ball_scene, camera, tmp_path / "a", exposure=_ball_exposure(60.0, 0.0))
    (pinhole,) = _render(ball_scene, camera, tmp_path / "b")
    assert disc.tobytes() == pinhole.tobytes()  # 16 samples at the same instant average to the one image
    diameter = 2 * RADIUS * PIXELS_PER_UNIT_AT_1 / DISTANCE
    width, height = _row_extent(disc, 0.5)
    assert abs(width - diameter) <= 1.5 and abs(height - diameter) <= 1.5
    assert (_linear(disc) > 0.5).sum() == pytest.approx(np.pi * diameter**2 / 4, rel=0.1)


def test_a_moving_camera_blurs_a_still_scene_by_the_same_rule(tmp_path):
    mesh = _flat_scene(tmp_path, {"ball": _white(trimesh.creation.icosphere(3, RADIUS))})
    spec = {
        "scene": {"mesh": str(mesh), "background": [0, 0, 0], "ambient": 1.0, "lights": False},
        "output": {"width": W, "height": H, "fps": FPS, "frames": 31},
        "camera": {"fov": FOV, "shutter": SHUTTER, "motion_samples": 16},
        "path": {"timing": "constant", "position": {"kind": "linear", "keys": [[-30, 0, DISTANCE], [30, 0, DISTANCE]]},
                 "look_at": {"kind": "linear", "keys": [[-30, 0, 0], [30, 0, 0]]}},
    }
    shot = parse_spec(spec, source=tmp_path / "pan.toml")
    still = parse_spec({**spec, "camera": {"fov": FOV}}, source=tmp_path / "pan.toml")
    scene = _load(mesh)
    poses = shot_poses(shot).camera_to_world
    (blurred,) = _render(scene, poses, tmp_path / "blur", exposure=shot_exposure(shot), frames="15:16")
    (disc,) = _render(scene, poses, tmp_path / "still", exposure=shot_exposure(still), frames="15:16")
    speed = 60.0 / shot.output.duration  # the path's length over the shot, at constant speed
    expected = speed * SHUTTER / FPS * PIXELS_PER_UNIT_AT_1 / DISTANCE
    assert _streak_length(blurred, disc, 16) == pytest.approx(expected, abs=1.5 + 0.1 * expected)
    # centred shutter: the streak is centred where the still frame shows the ball
    centre = lambda image, level: np.nonzero(_linear(image) > level)[1].mean()  # noqa: E731
    assert centre(blurred, 0.5 / 16) == pytest.approx(centre(disc, 0.5), abs=1.0)


# --- depth of field ---------------------------------------------------------------------------------------

FOCUS, FAR, APERTURE = 3.0, 12.0, 0.3
NEAR_REGION = (slice(32, 88), slice(30, 78))  # rows, columns inside the near plane
FAR_REGION = (slice(4, 50), slice(92, 156))  # the far plane's checker, right of the near plane
EDGE_ROWS, EDGE_COLUMNS = slice(72, 116), slice(86, 130)  # the far plane's white | black edge at x = 2


def _laplacian_variance(image: np.ndarray, region) -> float:
    grey = image[..., :3].astype(np.float64).mean(axis=-1)[region]
    lap = grey[1:-1, :-2] + grey[1:-1, 2:] + grey[:-2, 1:-1] + grey[2:, 1:-1] - 4 * grey[1:-1, 1:-1]
    return float(lap.var())


def _blur_diameter(image: np.ndarray) -> float:
    """The blur circle's diameter from the edge: the edge's line spread of a uniform disc of diameter c has
    standard deviation c / 4 (less a pixel's own 1/12 px^2)."""
    profile = _linear(image)[EDGE_ROWS, EDGE_COLUMNS].mean(axis=0)
    spread = np.clip(-np.diff(profile), 0.0, None)
    x = np.arange(len(spread))
    mean = (x * spread).sum() / spread.sum()
    variance = ((x - mean) ** 2 * spread).sum() / spread.sum()
    return 4.0 * np.sqrt(max(variance - 1.0 / 12.0, 0.0))


@pytest.fixture(scope="module")
def planes(tmp_path_factory):
    folder = tmp_path_factory.mktemp("planes")
    near = _checker(-1.5, 0.1, -1.0, 1.0, -FOCUS, 0.1)
    far = _checker(-8.0, 8.0, -5.0, 5.0, -FAR, 0.4, split=2.0)
    return _flat_scene(folder, {"near": near, "far": far})


def _lens_exposure(aperture: float, focus: float, samples: int = 64) -> Exposure:
    pattern = sample_pattern(samples)
    camera = np.repeat(look_at(np.zeros(3), np.array([0.0, 0.0, -1.0]))[None, None], samples, axis=1)
    lens = pattern.lens[None] * aperture / 2
    camera[..., :2, 3] += lens  # the camera's right and up are the world's X and Y
    return Exposure(camera_to_world=camera, fov=np.full((1, samples), FOV), lens=lens,
                    focus=np.full((1, samples), focus), jitter=pattern.jitter, time=np.zeros((1, samples)))


@pytest.fixture(scope="module")
def lens_renders(planes, tmp_path_factory):
    folder = tmp_path_factory.mktemp("lens")
    scene = _load(planes)
    pose = look_at(np.zeros(3), np.array([0.0, 0.0, -1.0]))
    (pinhole,) = _render(scene, pose, folder / "pinhole")
    (lens,) = _render(scene, pose, folder / "lens", exposure=_lens_exposure(APERTURE, FOCUS))
    return pinhole, lens


def test_the_planes_fill_their_regions(lens_renders):
    pinhole, _ = lens_renders
    for region in (NEAR_REGION, FAR_REGION):
        grey = pinhole[region].mean(axis=-1)
        assert 0.3 < (grey > 128).mean() < 0.7  # checkered: about half white
    edge = pinhole[EDGE_ROWS, EDGE_COLUMNS].mean(axis=(0, 2))
    assert edge[0] == 255 and edge[-1] == 0


def test_the_focus_plane_is_as_sharp_as_the_pinhole_and_the_far_plane_blurs(lens_renders):
    pinhole, lens = lens_renders
    near = _laplacian_variance(lens, NEAR_REGION) / _laplacian_variance(pinhole, NEAR_REGION)
    far = _laplacian_variance(lens, FAR_REGION) / _laplacian_variance(pinhole, FAR_REGION)
    assert near == pytest.approx(1.0, abs=0.05)
    assert far < 0.3


def test_the_blur_circle_is_the_thin_lens_circle_of_confusion(lens_renders):
    pinhole, lens = lens_renders
    # by hand: the aperture seen from the focus plane shrinks by (d - F) / d; F tan(fov / 2) is half the height
    expected = APERTURE * (FAR - FOCUS) / FAR * PIXELS_PER_UNIT_AT_1 / FOCUS
    assert _blur_diameter(lens) == pytest.approx(expected, rel=0.25)
    assert _blur_diameter(pinhole) < 1.5


def test_focus_on_the_look_at_point_keeps_it_sharp_as_it_moves(planes, tmp_path):
    """A dolly towards the far plane, looking at a point on it: auto-focus holds it sharp, a fixed focus does not."""
    spec = {
        "scene": {"mesh": str(planes), "background": [0, 0, 0], "ambient": 1.0, "lights": False},
        "output": {"width": W, "height": H, "fps": 1.0, "frames": 3},
        "camera": {"fov": FOV, "aperture": 0.2, "lens_samples": 32},
        "path": {"timing": "constant", "position": {"kind": "linear", "keys": [[1.5, 2.0, 0.0], [1.5, 2.0, -8.0]]},
                 "target": [1.5, 2.0, -FAR]},
    }
    centre = (slice(H // 2 - 10, H // 2 + 10), slice(W // 2 - 10, W // 2 + 10))
    ratios = {}
    for name, camera in [("pinhole", {"fov": FOV}), ("look_at", spec["camera"]),
                         ("fixed", {**spec["camera"], "focus": FAR})]:
        shot = parse_spec({**spec, "camera": camera}, source=tmp_path / f"{name}.toml")
        images = _render(_load(planes), shot_poses(shot).camera_to_world, tmp_path / name,
                         exposure=shot_exposure(shot))
        ratios[name] = np.array([_laplacian_variance(image, centre) for image in images])
    np.testing.assert_allclose(ratios["look_at"] / ratios["pinhole"], 1.0, atol=0.05)
    assert ratios["fixed"][-1] / ratios["pinhole"][-1] < 0.5  # 4 units away, focused at 12


# --- determinism ------------------------------------------------------------------------------------------


def test_two_renders_and_a_sharded_render_are_byte_identical(tmp_path):
    spec = tmp_path / "shot.toml"
    spec.write_text(
        '[scene]\nbuiltin = "shapes"\n[output]\nwidth = 64\nheight = 48\nfps = 10\nframes = 4\n'
        '[camera]\nshutter = 0.5\nmotion_samples = 4\naperture = 0.15\nlens_samples = 8\n'
        '[path]\n[path.position]\nkeys = [[-4, 2, 5], [0, 3, 4], [4, 2, 5]]\n[path.look_at]\nkeys = [[0, 0.5, 0]]\n'
        '[path.focus]\nkeys = [4.0, 6.0, 4.0]\n'
    )
    runs = {
        "a": [["-o", str(tmp_path / "a")]],
        "b": [["-o", str(tmp_path / "b")]],
        "shards": [["-o", str(tmp_path / "shards"), "--shard", f"{i}/2"] for i in range(2)],
    }
    digests = {}
    for name, calls in runs.items():
        for extra in calls:
            assert main(["render", str(spec), "--quiet", "--ssaa", "2", *extra]) == 0
        files = sorted((tmp_path / name).glob("frame_*.png"))
        assert len(files) == 4
        digests[name] = [hashlib.sha256(path.read_bytes()).hexdigest() for path in files]
    assert digests["a"] == digests["b"] == digests["shards"]
    manifest = json.loads((tmp_path / "a" / "manifest.json").read_text())
    assert manifest["samples"]["count"] == 8 and manifest["ssaa"] == 2
    assert main(["render", str(spec), "--quiet", "--draft", "-o", str(tmp_path / "draft")]) == 0
    draft = read_png(tmp_path / "draft" / "frame_000001.png")
    blurred = read_png(tmp_path / "a" / "frame_000001.png")
    assert json.loads((tmp_path / "draft" / "manifest.json").read_text())["samples"]["count"] == 1
    assert _laplacian_variance(draft, np.s_[:, :]) > 1.2 * _laplacian_variance(blurred, np.s_[:, :])


def test_draft_with_ssaa_is_refused(tmp_path, capsys):
    assert main(["render", "shapes", "--draft", "--ssaa", "2", "-o", str(tmp_path)]) == 2
    assert "--draft renders one sample per frame" in capsys.readouterr().err


def test_depth_maps_come_from_the_centre_sample_and_say_so(planes, tmp_path):
    scene = _load(planes)
    pose = look_at(np.zeros(3), np.array([0.0, 0.0, -1.0]))
    for name, exposure in (("pinhole", None), ("lens", _lens_exposure(APERTURE, FOCUS, samples=8))):
        render_poses(scene, pose[None], FOV, width=W, height=H, out_dir=tmp_path / name, quiet=True, msaa=0,
                      exposure=exposure, depth="npy")
    pinhole, lens = (np.load(tmp_path / name / "depth" / "frame_000000.npy") for name in ("pinhole", "lens"))
    assert lens.tobytes() == pinhole.tobytes()
    assert pinhole[NEAR_REGION] == pytest.approx(FOCUS, abs=1e-3)  # the near plane, 3 units along the view
    assert json.loads((tmp_path / "lens" / "manifest.json").read_text())["depth"]["sample"].startswith("centre")

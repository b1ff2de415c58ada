"""``flythrough import``: readers of the three capture formats, the least-squares fit, and the written spec.

The synthetic capture (tests/capture_helpers.py) is an arc of 300 noisy, jittered cameras written as each tool
writes it; the fit is judged against the noise-free arc, which no reader sees.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import capture_helpers as C
import numpy as np
import pytest
import tomllib

from flythrough.animation.camera import poses_at, shot_poses
from flythrough.capture import fit as F
from flythrough.capture.build import fitted, per_camera
from flythrough.capture.nerfstudio import read_camera_path
from flythrough.capture.read import read_capture
from flythrough.capture.transforms import read_transforms
from flythrough.cli import main
from flythrough.errors import InputError
from flythrough.export.nerfstudio import nerfstudio_path
from flythrough.export.spec_text import to_toml
from flythrough.spec import load_spec, parse_spec

SCENE = {"builtin": "shapes"}


@pytest.fixture(scope="module")
def matrices() -> np.ndarray:
    return C.capture()


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory, matrices: np.ndarray) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("capture")
    return {
        "camera_path": C.write_camera_path(folder / "camera_path.json", matrices),
        "transforms": C.write_transforms(folder / "transforms.json", matrices),
        "colmap": C.write_colmap(folder / "sparse" / "0", matrices),
    }


def _import(source: Path, out: Path, *args: str) -> str:
    assert main(["import", str(source), "-o", str(out), "--builtin", "shapes", *args]) == 0
    return out.read_text()


def _header(text: str) -> str:
    """The spec's leading comment as one line of text (the writer wraps it)."""
    lines = []
    for line in text.splitlines():
        if not line.startswith("#"):
            break
        lines.append(line.lstrip("# "))
    return " ".join(lines)


@pytest.mark.parametrize("kind", ["camera_path", "transforms", "colmap"])
def test_every_format_reads_the_same_cameras(files: dict[str, Path], matrices: np.ndarray, kind: str):
    source = files[kind] if kind != "colmap" else files[kind].parent  # a COLMAP folder is read too
    captured = read_capture(source)
    assert len(captured) == 300
    np.testing.assert_allclose(captured.camera_to_world, matrices, atol=1e-12)
    np.testing.assert_allclose(captured.fov, C.fov_degrees(), rtol=1e-12)
    assert (captured.width, captured.height) == (C.WIDTH, C.HEIGHT)


def test_keys_12_fits_far_below_the_noise(files: dict[str, Path], tmp_path: Path):
    text = _import(files["transforms"], tmp_path / "fit.toml", "--keys", "12")
    shot = load_spec(tmp_path / "fit.toml")
    assert len(shot.path.position.keys) == 12 and shot.path.position.kind == "natural"
    assert shot.path.timing == "constant" and not shot.path.closed  # a 150-degree arc is open
    assert shot.path.target is not None  # it orbits the centre: the point nearest every optical axis
    np.testing.assert_allclose(shot.path.target, C.CENTRE, atol=0.05)
    poses = shot_poses(shot)
    rms = math.sqrt(np.mean(C.distance_to_arc(poses.position) ** 2))
    print(f"RMS to the true arc {rms / C.SIGMA:.3f} sigma")
    assert rms < 0.5 * C.SIGMA, f"RMS {rms} against sigma {C.SIGMA}"
    # The comment says what it was fitted from, the deviation and N.
    header = _header(text)
    assert "from transforms.json, 300 cameras" in header and "N = 12 keys" in header
    stated = float(header.split("RMS ", 1)[1].split(",")[0])
    # Measured at each sample's nearest point on the fit, the residual is the noise across the arc: sigma √2.
    assert stated == pytest.approx(C.SIGMA * math.sqrt(2), rel=0.1)
    assert main(["validate", str(tmp_path / "fit.toml")]) == 0


def test_the_fit_is_a_pure_function_of_the_file(files: dict[str, Path], tmp_path: Path):
    first = _import(files["camera_path"], tmp_path / "a" / "shot.toml", "--keys", "12")
    second = _import(files["camera_path"], tmp_path / "b" / "shot.toml", "--keys", "12")
    assert first == second


def _numbers(value: object) -> list[float]:
    if isinstance(value, dict):
        return [x for key in sorted(value) for x in _numbers(value[key])]
    if isinstance(value, list):
        return [x for item in value for x in _numbers(item)]
    return [float(value)] if isinstance(value, int | float) and not isinstance(value, bool) else []


def test_colmap_and_transforms_give_the_same_spec(files: dict[str, Path], tmp_path: Path):
    colmap = tomllib.loads(_import(files["colmap"], tmp_path / "c.toml", "--keys", "12"))
    transforms = tomllib.loads(_import(files["transforms"], tmp_path / "t.toml", "--keys", "12"))
    assert set(colmap["path"]) == set(transforms["path"])
    np.testing.assert_allclose(_numbers(colmap), _numbers(transforms), rtol=0, atol=1e-9)


def test_uneven_capture_speed_does_not_bunch_the_keys(matrices: np.ndarray):
    """Keys fitted over the capture's own arc length sit evenly along the arc although the capture is uneven."""
    points = matrices[:, :3, 3]
    keys, _ = F.fit_path(points, 8, closed=False)
    angles = np.unwrap(np.arctan2(keys[:, 2], keys[:, 0]))
    np.testing.assert_allclose(np.diff(angles), C.SWEEP / 7, rtol=0.05)  # measured within 1.5 %
    # The raw chord lengths measure the noise: keys fitted on them crowd where the capture was slow.
    crowded = F.fit_keys(points, F.arc_parameters(points, closed=False), 8, closed=False)
    assert np.ptp(np.diff(np.unwrap(np.arctan2(crowded[:, 2], crowded[:, 0])))) > 0.5 * C.SWEEP / 7


def test_smoothing_picks_the_fewest_keys_within_the_tolerance(matrices: np.ndarray):
    points = matrices[:, :3, 3]

    def rms(count: int) -> float:
        keys, u = F.fit_path(points, count, closed=False)
        return math.sqrt(np.mean(F.residuals(points, u, keys, closed=False) ** 2))

    tolerance = 1.02 * rms(6)
    count = F.keys_for_smoothing(points, tolerance, closed=False)
    assert rms(count) <= tolerance and all(rms(n) > tolerance for n in range(2, count))
    assert F.keys_for_smoothing(points, 10.0, closed=False) == 2  # far above the noise two keys do


def test_a_loop_is_closed_automatically_and_the_flags_override(tmp_path: Path):
    angle = np.linspace(0, 2 * np.pi, 121)[:-1]
    ring = np.zeros((120, 4, 4))
    for i, a in enumerate(angle):
        position = np.array([4 * math.cos(a), 1.0, 4 * math.sin(a)])
        forward = -position / np.linalg.norm(position)
        right = np.cross(forward, [0, 1, 0])
        right /= np.linalg.norm(right)
        ring[i, :3, :3] = np.column_stack([right, np.cross(right, forward), -forward])
        ring[i, :3, 3], ring[i, 3, 3] = position, 1.0
    source = C.write_transforms(tmp_path / "transforms.json", ring)
    closed = tomllib.loads(_import(source, tmp_path / "loop.toml", "--keys", "8"))
    assert closed["path"]["closed"] is True
    shot = load_spec(tmp_path / "loop.toml")
    radius = np.linalg.norm(shot_poses(shot).position[:, [0, 2]], axis=1)
    np.testing.assert_allclose(radius, 4.0, rtol=2e-3)  # a periodic fit: no seam
    assert tomllib.loads(_import(source, tmp_path / "o.toml", "--keys", "8", "--open"))["path"]["closed"] is False
    half = C.write_transforms(tmp_path / "half.json", ring[:60])
    assert tomllib.loads(_import(half, tmp_path / "h.toml", "--keys", "6"))["path"]["closed"] is False
    assert tomllib.loads(_import(half, tmp_path / "hc.toml", "--keys", "6", "--closed"))["path"]["closed"] is True


def test_a_capture_that_does_not_orbit_gets_look_at_keys(tmp_path: Path):
    """Walking down a corridor, looking ahead: no point is near every axis, so look-at points are fitted."""
    count = 80
    walk = np.zeros((count, 4, 4))
    walk[:, :3, :3] = np.eye(3)  # looking along -Z
    walk[:, :3, 3] = np.column_stack([0.2 * np.sin(np.linspace(0, 3, count)), np.full(count, 1.6),
                                      -np.linspace(0, 10, count)])
    walk[:, 3, 3] = 1.0
    source = C.write_transforms(tmp_path / "walk.json", walk)
    data = tomllib.loads(_import(source, tmp_path / "walk.toml", "--keys", "6"))
    assert "target" not in data["path"] and len(data["path"]["look_at"]["keys"]) == 6
    poses = shot_poses(load_spec(tmp_path / "walk.toml"))
    forward = -poses.camera_to_world[:, :3, 2]
    assert np.degrees(np.arccos(np.clip(forward @ [0, 0, -1], -1, 1))).max() < 1.0


# ---- per-camera import and what ns-render accepts ------------------------------------------------------------


def _camera_path(cameras: list[dict], **extra: object) -> dict:
    return {"render_width": 64, "render_height": 48, "seconds": 1.0, "camera_path": cameras, **extra}


def _camera(x: float, **extra: object) -> dict:
    matrix = np.eye(4)
    matrix[0, 3] = x
    return {"camera_to_world": matrix.reshape(16).tolist(), "fov": 50.0, **extra}


def test_one_key_per_camera_round_trips_an_export():
    data = {
        "scene": SCENE, "output": {"width": 640, "height": 360, "fps": 10.0, "duration": 3.0},
        "path": {"timing": "ease-in-out",
                 "position": {"keys": [[0, 1.6, 8], [4, 1.6, 4], [6, 2.5, -2], [2, 3, -6]]},
                 "look_at": {"keys": [[0, 1, 0], [2, 1, 0], [4, 1.5, -4], [0, 0.5, -8]]},
                 "roll": {"keys": [0, 10, -5, 0]}, "fov": {"kind": "linear", "keys": [50, 40, 45, 60]}},
    }
    shot = parse_spec(data, source=Path("/tmp/s.toml"))
    poses = shot_poses(shot)
    exported = json.loads(json.dumps(nerfstudio_path(poses, width=640, height=360, fps=10.0, duration=3.0,
                                                     closed=False)))
    imported = per_camera(read_camera_path(exported), scene=SCENE)
    back = parse_spec(tomllib.loads(to_toml(imported.data)), source=Path("/tmp/s.toml"))
    assert (back.output.width, back.output.height, back.output.frames) == (640, 360, 30)
    again = shot_poses(back)
    np.testing.assert_allclose(again.camera_to_world, poses.camera_to_world, atol=1e-9)
    np.testing.assert_allclose(again.fov, poses.fov, atol=1e-9)
    np.testing.assert_allclose(again.time, poses.time, atol=1e-12)


def test_what_ns_render_accepts_is_accepted():
    nested = _camera(1.0)
    nested["camera_to_world"] = np.reshape(nested["camera_to_world"], (4, 4)).tolist()
    captured = read_camera_path(_camera_path([_camera(0.0), nested], camera_type="PERSPECTIVE"))
    assert captured.camera_to_world.shape == (2, 4, 4) and captured.position[1, 0] == 1.0
    single = read_camera_path(_camera_path([_camera(0.0)], camera_type="Perspective"))
    assert len(single) == 1
    # One camera, as ns-render renders it: a still camera, one frame at the camera's pose.
    shot = parse_spec(per_camera(single, scene=SCENE).data, source=Path("/tmp/flythrough-test/still.toml"))
    assert len(shot.path.position.keys) == 1 and shot.output.frames == 1
    np.testing.assert_allclose(shot_poses(shot).camera_to_world, single.camera_to_world, atol=1e-12)
    with pytest.raises(InputError, match="one camera: there is no path to fit; import it without --keys"):
        fitted(single, scene=SCENE, keys=2)


def test_a_pan_on_the_spot_imports_as_a_hold():
    turned = _camera(0.0)
    turned["camera_to_world"][:3] = [0.0, 0.0, 1.0]  # the second camera on the spot looks along -x
    turned["camera_to_world"][8:11] = [-1.0, 0.0, 0.0]
    cameras = [_camera(0.0), turned, _camera(1.0)]
    imported = per_camera(read_camera_path(_camera_path(cameras)), scene=SCENE)
    shot = parse_spec(imported.data, source=Path("/tmp/flythrough-test/pan.toml"))
    poses = shot_poses(shot)
    expected = np.array([c["camera_to_world"] for c in cameras]).reshape(-1, 4, 4)
    np.testing.assert_allclose(poses.camera_to_world, expected, atol=1e-9)
    middle = poses_at(shot, np.linspace(0.0, 0.5, 11))  # the hold: still while it pans
    assert np.abs(middle.position - expected[0, :3, 3]).max() <= 1e-12


@pytest.mark.parametrize("loop", [False, True])
def test_a_pure_pan_on_the_spot_imports_as_a_still_that_turns(loop: bool):
    cameras = []
    for angle in np.radians([0.0, 30.0, 75.0, 120.0]):  # every camera at one position, turning about +Y
        matrix = np.eye(4)
        matrix[:3, :3] = [[np.cos(angle), 0, np.sin(angle)], [0, 1, 0], [-np.sin(angle), 0, np.cos(angle)]]
        matrix[:3, 3] = [1.0, 2.0, 3.0]
        cameras.append({"camera_to_world": matrix.reshape(16).tolist(), "fov": 50.0 + angle})
    captured = read_camera_path(_camera_path(cameras, is_cycle=loop))
    imported = per_camera(captured, scene=SCENE)
    shot = parse_spec(imported.data, source=Path("/tmp/flythrough-test/pan.toml"))
    assert shot.path.position.keys == [(1.0, 2.0, 3.0)] and shot.output.frames == 4
    poses = shot_poses(shot)
    np.testing.assert_allclose(poses.camera_to_world, captured.camera_to_world, atol=1e-9)
    np.testing.assert_allclose(poses.fov, captured.fov, atol=1e-9)
    assert "a pan on the spot" in imported.header
    with pytest.raises(InputError, match=r"a pan on the spot\): there is no path to fit"):
        fitted(captured, scene=SCENE, keys=3)


def test_bad_camera_paths_name_the_field():
    with pytest.raises(InputError, match="render_height: expected a positive whole number"):
        read_camera_path({"render_width": 64, "camera_path": [_camera(0)]})
    with pytest.raises(InputError, match=r"camera_type: expected one of perspective, .*got 'vr180' \(two half "):
        read_camera_path(_camera_path([_camera(0), _camera(1)], camera_type="VR180"))
    with pytest.raises(InputError, match=r"camera_type: expected one of .*got 'cubemap'"):
        read_camera_path(_camera_path([_camera(0), _camera(1)], camera_type="cubemap"))
    with pytest.raises(InputError, match=r"camera_path\[1\].camera_to_world: expected 16 finite numbers"):
        read_camera_path(_camera_path([_camera(0), {"camera_to_world": [1, 2, 3], "fov": 50}]))
    with pytest.raises(InputError, match=r"camera_path\[0\].fov: expected a finite number"):
        read_camera_path(_camera_path([{"camera_to_world": np.eye(4).ravel().tolist()}]))
    skewed = _camera(0)
    skewed["camera_to_world"][0] = 2.0
    with pytest.raises(InputError, match=r"camera_path\[0\].camera_to_world: expected a rigid"):
        read_camera_path(_camera_path([skewed]))


def test_what_cannot_be_carried_over_is_warned_by_field():
    cameras = [_camera(0, aspect=64 / 48, render_time=0.0), _camera(1, aspect=2.0, render_time=0.5)]
    warnings = read_camera_path(_camera_path(cameras, crop={"crop_center": [0, 0, 0]})).warnings
    assert [w.split(":")[0] for w in warnings] == ["crop", "camera_path[0].render_time", "camera_path[1].aspect"]


def test_the_cli_warns_and_refuses_unknown_files(tmp_path: Path, capsys: pytest.CaptureFixture[str]):
    source = tmp_path / "camera_path.json"
    source.write_text(json.dumps(_camera_path([_camera(0, aspect=2.0), _camera(1, aspect=2.0)])))
    assert main(["import", str(source), "-o", str(tmp_path / "s.toml"), "--builtin", "shapes"]) == 0
    assert "warning: camera_path[0].aspect: 2 differs from the render's 1.33333" in capsys.readouterr().err
    other = tmp_path / "other.json"
    other.write_text(json.dumps({"points": []}))
    assert main(["import", str(other), "-o", str(tmp_path / "t.toml"), "--builtin", "shapes"]) == 2
    error = capsys.readouterr().err
    assert "other.json: JSON with points; expected a nerfstudio camera_path.json" in error
    assert not (tmp_path / "t.toml").exists()
    text = tmp_path / "notes.txt"
    text.write_text("hello world\n")
    assert main(["import", str(text), "-o", str(tmp_path / "t.toml"), "--builtin", "shapes"]) == 2
    assert "image line 1: expected IMAGE_ID QW QX QY QZ" in capsys.readouterr().err


def test_fitted_refuses_more_keys_than_cameras(matrices: np.ndarray):
    captured = read_camera_path(json.loads(json.dumps({"render_width": 64, "render_height": 48, "camera_path": [
        {"camera_to_world": m.reshape(16).tolist(), "fov": 50.0} for m in matrices[:5]]})))
    with pytest.raises(InputError, match="--keys: expected 2 to 5 keys"):
        fitted(captured, scene=SCENE, keys=6)


VIEWER = Path(__file__).parent / "data" / "nerfstudio"


def test_a_viewer_cycle_imports_camera_for_camera_as_a_loop():
    data = json.loads((VIEWER / "viewer_cycle.json").read_text())
    captured = read_camera_path(data)
    shot = parse_spec(per_camera(captured, scene=SCENE).data, source=Path("/tmp/s.toml"))
    assert shot.path.closed and shot.output.frames == len(captured) and shot.output.duration == data["seconds"]
    np.testing.assert_allclose(shot_poses(shot).camera_to_world, captured.camera_to_world, atol=1e-9)


def test_smoothing_through_the_cli_states_the_keys_it_chose(files: dict[str, Path], tmp_path: Path):
    text = _import(files["camera_path"], tmp_path / "s.toml", "--smoothing", "0.08")
    count = len(tomllib.loads(text)["path"]["position"]["keys"])
    header = _header(text)
    assert f"--smoothing 0.08 chose {count} keys" in header and f"N = {count} keys" in header
    assert float(header.split("RMS ", 1)[1].split(",")[0]) <= 0.08


def test_colmap_without_cameras_txt_or_with_distortion_warns(tmp_path: Path, matrices: np.ndarray):
    images = C.write_colmap(tmp_path / "a", matrices[:20])
    (tmp_path / "a" / "cameras.txt").unlink()
    captured = read_capture(images)
    assert captured.fov is None and captured.warnings[0].startswith("cameras.txt: not found beside images.txt")
    images = C.write_colmap(tmp_path / "b", matrices[:20])
    (tmp_path / "b" / "cameras.txt").write_text(f"1 SIMPLE_RADIAL {C.WIDTH} {C.HEIGHT} {C.FOCAL} 320 240 0.01\n")
    captured = read_capture(images)
    np.testing.assert_allclose(captured.fov, C.fov_degrees(), rtol=1e-12)
    assert captured.lens == {"distortion": [0.01, 0.0, 0.0, 0.0]} and captured.warnings == ()  # carried over
    (tmp_path / "b" / "cameras.txt").write_text(
        f"1 FULL_OPENCV {C.WIDTH} {C.HEIGHT} {C.FOCAL} {C.FOCAL} 320 240 0.01 0.002 0 0 0.0005 0 0 0\n")
    captured = read_capture(images)
    assert captured.lens == {"distortion": [0.01, 0.002, 0.0, 0.0]}
    assert captured.warnings == ("cameras.txt: camera 1's lens terms beyond OpenCV's four are not carried over "
                                 "(flythrough's distortion is [k1, k2, p1, p2], or [k1..k4] for a fisheye)",)
    (tmp_path / "b" / "cameras.txt").write_text(f"2 PINHOLE {C.WIDTH} {C.HEIGHT} 1 1 1 1\n")
    with pytest.raises(InputError, match=r"cameras\.txt: has no CAMERA_ID 1 that images\.txt uses"):
        read_capture(images)


def test_a_loop_that_repeats_its_first_camera_says_what_to_do():
    ring = read_camera_path(_camera_path([_camera(0.0), _camera(1.0), _camera(0.0)], is_cycle=True))
    with pytest.raises(InputError, match=r"the last camera repeats the first's position .* drop the last camera"):
        per_camera(ring, scene=SCENE)
    assert per_camera(ring, scene=SCENE, closed=False).data["path"]["closed"] is False


def test_smoothing_below_the_noise_stops_at_the_most_keys_and_says_so(monkeypatch: pytest.MonkeyPatch):
    monkeypatch.setattr(F, "MAX_SMOOTHING_KEYS", 20)  # the rule, on a capture small enough to be quick
    captured = read_camera_path({"render_width": 64, "render_height": 48, "camera_path": [
        {"camera_to_world": m.reshape(16).tolist(), "fov": 50.0} for m in C.capture(60)]})
    imported = fitted(captured, scene=SCENE, smoothing=1e-6)
    assert len(imported.data["path"]["position"]["keys"]) == 20
    assert "the most it takes, and still lies" in " ".join(imported.header.splitlines())


def test_instant_ngp_intrinsics_give_the_same_fov(tmp_path: Path, matrices: np.ndarray):
    """instant-ngp writes camera_angle_x (horizontal, radians) with w and h; nerfstudio fl_y with h."""
    frames = [{"file_path": f"{i}.png", "transform_matrix": m.tolist()} for i, m in enumerate(matrices[:10])]
    angle_x = 2 * math.atan(C.WIDTH / (2 * C.FOCAL))
    ngp = read_transforms({"camera_angle_x": angle_x, "w": C.WIDTH, "h": C.HEIGHT, "aabb_scale": 16,
                           "frames": frames})
    np.testing.assert_allclose(ngp.fov, C.fov_degrees(), rtol=1e-12)
    vertical = read_transforms({"camera_angle_y": math.radians(C.fov_degrees()), "frames": frames})
    np.testing.assert_allclose(vertical.fov, C.fov_degrees(), rtol=1e-12)
    per_frame = read_transforms({"frames": [{**f, "fl_y": C.FOCAL, "h": C.HEIGHT, "w": C.WIDTH} for f in frames]})
    np.testing.assert_allclose(per_frame.fov, C.fov_degrees(), rtol=1e-12)
    bare = read_transforms({"frames": frames})
    assert bare.fov is None and bare.warnings[0].startswith("fl_y: no intrinsics")


def test_a_colmap_binary_model_says_how_to_convert_it(tmp_path: Path):
    (tmp_path / "images.bin").write_bytes(b"\x00\x01binary")
    for given in (tmp_path, tmp_path / "images.bin"):
        with pytest.raises(InputError, match="a COLMAP binary model; convert it to text first: colmap model_conv"):
            read_capture(given)


@pytest.mark.parametrize("dataset", ["nerfstudio", "instant-ngp"])
def test_flythroughs_own_dataset_imports_back_to_the_spec_poses(dataset: str, tmp_path: Path):
    """spec -> transforms.json (+Z up, applied_transform) -> import -> the spec's poses, in the spec's world."""
    from flythrough.export.dataset import DatasetFrame, transforms
    from flythrough.scene.load import scene_bounds

    shot = load_spec(VIEWER / "dataset_shot.toml")
    poses = shot_poses(shot)
    frames = [DatasetFrame(index=i, file_path=f"images/{i:04d}.png", camera_to_world=m, fov=float(f))
              for i, (m, f) in enumerate(zip(poses.camera_to_world, poses.fov, strict=True))]
    data = transforms(dataset, frames, width=64, height=48, up=shot.scene.up, bounds=scene_bounds("shapes"))
    source = tmp_path / "transforms.json"
    source.write_text(json.dumps(data))
    captured = read_capture(source)
    np.testing.assert_allclose(captured.camera_to_world, poses.camera_to_world, atol=1e-12)
    _import(source, tmp_path / "back.toml")
    again = shot_poses(load_spec(tmp_path / "back.toml"))
    assert len(again) == len(poses)
    np.testing.assert_allclose(again.camera_to_world, poses.camera_to_world, atol=1e-9)
    np.testing.assert_allclose(again.fov, poses.fov, atol=1e-9)


def test_applied_transform_and_scale_are_undone():
    """nerfstudio's processing record: saved = applied_scale x (applied_transform @ original)."""
    original = np.eye(4)
    original[:3, 3] = [1.0, 2.0, 3.0]
    applied = np.array([[0.0, 1.0, 0.0, 0.5], [1.0, 0.0, 0.0, 0.0], [0.0, 0.0, -1.0, 0.0]])  # ns-process-data's
    saved = np.vstack([applied, [0, 0, 0, 1]]) @ original
    saved[:3, 3] *= 2.0
    frames = [{"file_path": "a.png", "transform_matrix": saved.tolist()}]
    captured = read_transforms({"applied_transform": applied.tolist(), "applied_scale": 2.0, "frames": frames})
    np.testing.assert_allclose(captured.camera_to_world[0], original, atol=1e-12)
    with pytest.raises(InputError, match="applied_transform: expected a rotation and translation"):
        read_transforms({"applied_transform": (2 * np.eye(4))[:3].tolist(), "frames": frames})


def test_keys_keep_the_roll_of_cameras_that_bank(tmp_path: Path, matrices: np.ndarray):
    banked = matrices[::5].copy()
    angle = np.radians(np.linspace(0.0, 20.0, len(banked)))  # bank up to 20 degrees about the view
    turn = np.zeros((len(banked), 3, 3))
    turn[:, 0, 0], turn[:, 0, 1], turn[:, 1, 0], turn[:, 1, 1], turn[:, 2, 2] = (np.cos(angle), -np.sin(angle),
                                                                                np.sin(angle), np.cos(angle), 1.0)
    banked[:, :3, :3] = banked[:, :3, :3] @ turn
    imported = fitted(read_capture(C.write_transforms(tmp_path / "banked.json", banked)), scene=SCENE, keys=8)
    header = " ".join(imported.header.split())
    roll = re.search(r"the cameras roll up to ([0-9.]+) deg, kept by up points", header)
    assert "up" in imported.data["path"] and roll and 5.0 < float(roll[1]) <= 20.0  # part of it is the up's tilt
    poses = shot_poses(parse_spec(imported.data, source=tmp_path / "roll.toml"))
    ups = np.einsum("nij,nj->ni", poses.camera_to_world[[0, -1], :3, :3].transpose(0, 2, 1), banked[[0, -1], :3, 1])
    assert np.degrees(np.arccos(np.clip(ups[:, 1], -1, 1))).max() < 2.0  # the frames' ups follow the cameras'
    plain = fitted(read_capture(C.write_transforms(tmp_path / "plain.json", matrices[::5])), scene=SCENE, keys=8)
    assert "up" not in plain.data["path"]
    # Level cameras looking down at the centre: the world up is theirs (+Y), not their mean up (tilted 9 degrees).
    np.testing.assert_allclose(plain.data["scene"]["up"], [0.0, 1.0, 0.0], atol=1e-12)


def test_a_nerfstudio_path_states_its_world_up(matrices: np.ndarray):
    """nerfstudio's world is +Z up: a viewer file's cameras are level with it; a file with applied_transform
    (flythrough's exports) has it turned back into the original world, so that exporting the import again gives
    the same applied_transform."""
    turned = np.array([[1.0, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]])  # +Y up to +Z up
    cameras = [{"camera_to_world": (turned @ m).reshape(16).tolist(), "fov": 50.0} for m in matrices[::5]]
    viewer = fitted(read_camera_path({"render_width": 64, "render_height": 48, "camera_path": cameras}),
                    scene=SCENE, keys=8)
    np.testing.assert_allclose(viewer.data["scene"]["up"], [0.0, 0.0, 1.0], atol=1e-12)
    assert "up" not in viewer.data["path"]  # level with +Z: no roll to keep
    ours = per_camera(read_camera_path({"render_width": 64, "render_height": 48, "camera_path": cameras,
                                        "applied_transform": turned[:3].tolist()}), scene=SCENE)
    np.testing.assert_allclose(ours.data["scene"]["up"], [0.0, 1.0, 0.0], atol=1e-12)


def test_an_import_that_makes_no_spec_names_the_input(tmp_path: Path, capsys: pytest.CaptureFixture[str]):
    source = tmp_path / "camera_path.json"
    looking = _camera(0.0)
    source.write_text(json.dumps(_camera_path([looking, _camera(1.0)], render_width=100000)))
    assert main(["import", str(source), "-o", str(tmp_path / "out.toml"), "--builtin", "shapes"]) == 2
    err = capsys.readouterr().err
    assert f"{source}: its cameras make no valid spec" in err and "nothing was written to" in err
    assert not (tmp_path / "out.toml").exists()

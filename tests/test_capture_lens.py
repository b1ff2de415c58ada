"""Camera models in and out: nerfstudio viewer files of every camera type (viewer_fisheye.json and
viewer_equirectangular.json were written by an emulation of the viewer's render panel, its camera_type dropdown
lower-cased as the panel writes it; tests/data/nerfstudio/viewer_driver.py, the real panel, can rewrite them)
import as the projection ns-render renders and export back,
transforms.json camera_model and COLMAP cameras.txt models carry their lens, and what a format cannot hold is
refused by field."""

from __future__ import annotations

import json
import math
from pathlib import Path

import capture_helpers as C
import numpy as np
import pytest
from factory import shot

from flythrough.animation.camera import shot_poses
from flythrough.animation.lens import focal_length, lens_of, project
from flythrough.capture.build import per_camera
from flythrough.capture.keyframes import keyframed
from flythrough.capture.nerfstudio import read_camera_path, read_keyframes
from flythrough.capture.read import read_capture
from flythrough.capture.transforms import read_transforms
from flythrough.errors import InputError
from flythrough.export.nerfstudio import nerfstudio_path
from flythrough.spec import parse_spec

DATA = Path(__file__).parent / "data" / "nerfstudio"
SCENE = {"builtin": "shapes"}
SOURCE = Path("/tmp/flythrough-test/imported.toml")


def _viewer(name: str) -> dict:
    return json.loads((DATA / name).read_text())


def _imported(data: dict):
    """The spec of one key per camera of a camera path, parsed, and the capture it came from."""
    captured = read_camera_path(data)
    return parse_spec(per_camera(captured, scene=SCENE).data, source=SOURCE), captured


def _exported(shot) -> dict:
    poses = shot_poses(shot)
    out = shot.output
    return nerfstudio_path(poses, width=out.width, height=out.height, fps=out.fps, duration=out.duration,
                           closed=shot.path.closed, up=shot.scene.up, lens=lens_of(shot.camera))


def test_a_viewer_fisheye_path_imports_as_ns_renders_fisheye_and_round_trips():
    data = _viewer("viewer_fisheye.json")
    shot, captured = _imported(data)
    lens = lens_of(shot.camera)
    assert lens.projection == "fisheye" and shot.output.height == data["render_height"]
    # ns-render: f = (h/2) / tan(fov/2) (three.js), equidistant r = f theta; fov 90 at h 480: f = 240 px
    ns_focal = data["render_height"] / 2 / math.tan(math.radians(data["camera_path"][0]["fov"]) / 2)
    assert focal_length(lens, shot.output.height) == pytest.approx(ns_focal, rel=1e-12)
    theta = math.radians(70.0)
    (u, v), _ = project(lens, np.array([math.sin(theta), 0.0, -math.cos(theta)]), width=480, height=480)
    assert u - 240 == pytest.approx(ns_focal * theta, rel=1e-12) and v == pytest.approx(240.0)
    assert shot.camera.fov == 50.0 and "fov" not in shot.camera.model_fields_set  # a fisheye has no pinhole fov
    assert [w.split(":")[0] for w in captured.warnings] == ["camera_type"]  # the corners beyond the circle
    zoomed = json.loads(json.dumps(data))
    zoomed["camera_path"][3]["fov"] = 80.0
    assert read_camera_path(zoomed).warnings[0].startswith("camera_path[].fov: a fisheye's field of view cannot be "
                                                           "keyed; the spec keeps the first's, fisheye_fov = 114.59")
    back = _exported(shot)
    assert back["camera_type"] == "fisheye"  # as the viewer writes it and ns-render compares it
    np.testing.assert_allclose([c["fov"] for c in back["camera_path"]], [c["fov"] for c in data["camera_path"]],
                               atol=1e-9)
    np.testing.assert_allclose([c["camera_to_world"] for c in back["camera_path"]],
                               [c["camera_to_world"] for c in data["camera_path"]], atol=1e-9)


def test_a_viewer_equirectangular_path_round_trips():
    data = _viewer("viewer_equirectangular.json")
    shot, _ = _imported(data)
    assert lens_of(shot.camera).projection == "equirectangular"
    assert (shot.output.width, shot.output.height) == (512, 256)
    back = _exported(shot)
    assert back["camera_type"] == "equirectangular" and (back["render_width"], back["render_height"]) == (512, 256)
    np.testing.assert_allclose([c["camera_to_world"] for c in back["camera_path"]],
                               [c["camera_to_world"] for c in data["camera_path"]], atol=1e-9)
    assert back["flythrough"]["closed"] is True and len(back["camera_path"]) == len(data["camera_path"])


def test_omnidirectional_stereo_is_top_bottom_with_nerfstudios_eye_distance():
    """ns-render renders each eye at render_width x render_height and stacks the left above the right."""
    data = {**_viewer("viewer_equirectangular.json"), "camera_type": "omnidirectional"}
    shot, _ = _imported(data)
    lens = lens_of(shot.camera)
    assert (lens.projection, lens.stereo, lens.ipd) == ("equirectangular", "top-bottom", 0.064)
    assert (shot.output.width, shot.output.height) == (512, 512)
    back = _exported(shot)
    assert back["camera_type"] == "omnidirectional" and back["render_height"] == 256


def test_viewer_keyframes_of_a_fisheye_keep_its_lens():
    data = _viewer("viewer_fisheye.json")
    imported = keyframed(read_keyframes(data), scene=SCENE, sampled=read_camera_path(data))
    camera = imported.data["camera"]
    assert camera == {"projection": "fisheye", "fisheye_fov": pytest.approx(math.degrees(2.0))}  # 2 tan(45) rad
    assert "fov" not in imported.data["path"]


def test_camera_types_that_do_not_map_are_refused_by_field():
    data = _viewer("viewer_equirectangular.json")
    with pytest.raises(InputError, match=r"render_width, render_height: an equirectangular camera's frame is 2:1"):
        read_camera_path({**data, "render_height": 300})
    wide = _viewer("viewer_fisheye.json")
    for camera in wide["camera_path"]:
        camera["fov"] = 140.0  # 2 tan(70) rad = 315 degrees over the height
    with pytest.raises(InputError, match=r"camera_path\[0\]\.fov: a nerfstudio fisheye of fov 140 degrees spans "):
        read_camera_path(wide)


def test_what_a_camera_path_cannot_hold_is_refused_on_export():
    distorted = shot(camera={"distortion": [0.1, 0.0, 0.0, 0.0]})
    with pytest.raises(InputError, match=r"camera\.distortion: a nerfstudio camera path holds no lens distortion"):
        _exported(distorted)
    ortho = shot(camera={"projection": "orthographic", "ortho_height": 3.0})
    with pytest.raises(InputError, match=r"camera\.projection: a nerfstudio camera path has no orthographic"):
        _exported(ortho)


# --- transforms.json ---------------------------------------------------------------------------------------


def _transforms(**fields: object) -> dict:
    frames = [{"transform_matrix": matrix.tolist()} for matrix in C.capture(12)]
    return {"w": 640, "h": 480, "fl_x": 400.0, "fl_y": 400.0, "cx": 320, "cy": 240, **fields, "frames": frames}


def test_transforms_camera_models_carry_their_lens():
    opencv = read_transforms(_transforms(camera_model="OPENCV", k1=-0.1, k2=0.02, p1=0.001, p2=-0.002))
    assert opencv.lens == {"distortion": [-0.1, 0.02, 0.001, -0.002]}
    assert opencv.fov[0] == pytest.approx(math.degrees(2 * math.atan(240 / 400)))
    fisheye = read_transforms(_transforms(camera_model="OPENCV_FISHEYE", k1=0.05, k2=-0.01, k3=0.002, k4=0.0))
    # OpenCV's fisheye: r = f theta_d, so the frame's height spans h / f radians
    assert fisheye.lens == {"projection": "fisheye", "fisheye_fov": pytest.approx(math.degrees(480 / 400)),
                            "distortion": [0.05, -0.01, 0.002, 0.0]}
    assert fisheye.fov is None
    sphere = read_transforms(_transforms(camera_model="EQUIRECTANGULAR", w=1024, h=512))
    assert sphere.lens == {"projection": "equirectangular"} and sphere.fov is None
    shot = parse_spec(per_camera(sphere, scene=SCENE).data, source=SOURCE)
    assert lens_of(shot.camera).projection == "equirectangular" and shot.output.width == 1024
    k3 = read_transforms(_transforms(camera_model="OPENCV", k1=-0.1, k3=0.01))
    assert k3.warnings[0].startswith("k3: the sixth-order radial term is not carried over")
    with pytest.raises(InputError, match=r"frames\[0\]\.camera_model: expected one of .*got 'KANNALA'"):
        read_transforms(_transforms(camera_model="KANNALA"))


# --- COLMAP cameras.txt ------------------------------------------------------------------------------------


@pytest.mark.parametrize(("line", "lens"), [
    ("PINHOLE {w} {h} 500 500 320 240", {}),
    ("SIMPLE_RADIAL {w} {h} 500 320 240 -0.05", {"distortion": [-0.05, 0.0, 0.0, 0.0]}),
    ("RADIAL {w} {h} 500 320 240 -0.05 0.01", {"distortion": [-0.05, 0.01, 0.0, 0.0]}),
    ("OPENCV {w} {h} 500 500 320 240 -0.05 0.01 0.001 0.002", {"distortion": [-0.05, 0.01, 0.001, 0.002]}),
    ("OPENCV_FISHEYE {w} {h} 300 300 320 240 0.02 -0.01 0.003 0.0",
     {"projection": "fisheye", "fisheye_fov": math.degrees(480 / 300), "distortion": [0.02, -0.01, 0.003, 0.0]}),
])
def test_colmap_camera_models_carry_their_lens(tmp_path: Path, line: str, lens: dict):
    images = C.write_colmap(tmp_path, C.capture(12))
    (tmp_path / "cameras.txt").write_text("1 " + line.format(w=640, h=480) + "\n")
    captured = read_capture(images)
    assert captured.warnings == ()
    assert captured.lens.keys() == lens.keys()
    assert captured.lens.get("distortion") == lens.get("distortion")
    assert captured.lens.get("fisheye_fov", 0.0) == pytest.approx(lens.get("fisheye_fov", 0.0), rel=1e-12)
    shot = parse_spec(per_camera(captured, scene=SCENE).data, source=SOURCE)
    made = lens_of(shot.camera)
    assert made.projection == lens.get("projection", "perspective")
    assert made.distortion == (tuple(lens["distortion"]) if "distortion" in lens else None)

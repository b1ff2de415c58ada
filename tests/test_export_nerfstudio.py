"""nerfstudio export: the viewer's Load Path + Generate Command give back every frame (tests/viewer_emulation.py, and
nerfstudio's real panel where a checkout is given), the file's world (the dataset's +Z up, or a trained model's
frame from dataparser_transforms.json) and the import that maps it back."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from factory import AROUND, shot
from viewer_emulation import (
    NERFSTUDIO_VENV,
    load_and_generate,
    needs_real_viewer,
    nerfstudio_file,
    nerfstudio_python,
    real_load_and_generate,
)

from flythrough.animation.camera import shot_poses
from flythrough.capture.build import per_camera
from flythrough.capture.keyframes import keyframed
from flythrough.capture.nerfstudio import read_camera_path, read_keyframes
from flythrough.cli import main
from flythrough.export.nerfstudio import (
    PANEL_FOV,
    dataparser_transform,
    from_model,
    nerfstudio_path,
    nerfstudio_world,
    to_model,
    viewer_transition,
)
from flythrough.spec import load_spec, parse_spec

EXAMPLES = Path(__file__).parent / "data" / "nerfstudio"
SCENE = {"builtin": "shapes"}


def _schema(value: object) -> object:
    """The JSON types of a value, lists by their first element (None: any, the viewer writes null there)."""
    if isinstance(value, dict):
        return {key: _schema(item) for key, item in value.items()}
    if isinstance(value, list):
        return [_schema(value[0])] if value else []
    return "number" if isinstance(value, int | float) and not isinstance(value, bool) else type(value).__name__


def _export(closed: bool, fps: float, duration: float, fov: list[float] | None = None):
    path = {"closed": closed, **AROUND}
    if fov is not None:
        path["fov"] = {"keys": fov}
    s = shot(path, output={"width": 64, "height": 48, "fps": fps, "duration": duration})
    poses = shot_poses(s)
    data = json.loads(json.dumps(nerfstudio_path(poses, width=64, height=48, fps=fps, duration=s.output.duration,
                                                 closed=closed, up=s.scene.up)))
    return s, poses, data


def _relative(matrices: np.ndarray, expected: np.ndarray) -> float:
    """Largest matrix entry difference over the path's size."""
    return float(np.abs(matrices - expected).max() / np.ptp(expected[:, :3, 3], axis=0).max())


@pytest.mark.parametrize("example", ["viewer_open.json", "viewer_cycle.json"])
def test_export_has_every_field_the_viewer_writes_with_its_types(example):
    viewer = json.loads((EXAMPLES / example).read_text())
    _, _, ours = _export(False, 10.0, 2.0)
    theirs, mine = _schema(viewer), _schema(ours)
    assert set(theirs) <= set(mine)
    for key in theirs:
        if key == "keyframes":  # the viewer writes null or a number for an override it has not set
            assert set(theirs[key][0]) == set(mine[key][0])
        elif key != "camera_path":
            assert mine[key] == theirs[key], key
    assert set(theirs["camera_path"][0]) == set(mine["camera_path"][0])


def test_the_emulation_is_the_real_viewer():
    """viewer_emulation.py gives the real panel's camera_path for every file the real panel wrote."""
    for example in sorted(EXAMPLES.glob("viewer_*.json")):
        data = json.loads(example.read_text())
        if not data["camera_path"]:
            continue
        again = load_and_generate(data, fps=data["fps"], loop=data["is_cycle"], tension=data["smoothness_value"],
                                  fov=data["default_fov"])
        assert len(again["camera_path"]) == len(data["camera_path"]), example.name
        np.testing.assert_allclose([c["camera_to_world"] for c in again["camera_path"]],
                                   [c["camera_to_world"] for c in data["camera_path"]], atol=1e-12,
                                   err_msg=example.name)
        np.testing.assert_allclose([c["fov"] for c in again["camera_path"]], [c["fov"] for c in data["camera_path"]],
                                   atol=1e-12)


# Measured with the real panel (viewer_driver.py) on these shots: N of N cameras, within 7.2e-15 of the path's size
# and 2.2e-13 deg of fov.
SHOTS = [(closed, fps, duration) for closed in (False, True)
         for fps, duration in ((30.0, 6.0), (29.97, 4.0), (24.0, 3.0), (10.0, 2.0), (30.0, 7.3))]


@pytest.mark.parametrize(("closed", "fps", "duration"), SHOTS)
def test_load_path_and_generate_command_give_back_every_frame(closed: bool, fps: float, duration: float):
    s, poses, data = _export(closed, fps, duration, fov=[75.0, 50.0, 75.0, 60.0])
    back = load_and_generate(data, fps=fps)  # the panel at its defaults but its FPS, set to the shot's
    matrices = np.reshape([c["camera_to_world"] for c in back["camera_path"]], (-1, 4, 4))
    assert len(matrices) == len(poses) == s.output.frames
    expected = nerfstudio_world(s.scene.up) @ poses.camera_to_world
    assert _relative(matrices, expected) <= 1e-9
    np.testing.assert_allclose([c["fov"] for c in back["camera_path"]], poses.fov, atol=1e-9)
    assert back["seconds"] * fps == pytest.approx(len(poses))  # ns-render plays them at the shot's rate


def test_the_viewers_float_sum_still_gives_every_frame():
    """1/30 s summed 180 times is 5.9999999999999885 in floats: int(30 * that) is 179 frames of 180."""
    total = 0.0
    for _ in range(180):
        total += 1 / 30
    assert int(30.0 * total) == 179
    step = viewer_transition(1 / 30, 180, 30.0)
    total = 0.0
    for _ in range(180):
        total += step
    assert int(30.0 * total) == 180 and 0 < step - 1 / 30 < 1e-15


def test_default_fov_swallows_no_fov():
    """The panel takes a keyframe whose fov is within 1e-3 of default_fov as its slider's (75 at its default)."""
    _, _, plain = _export(False, 10.0, 2.0, fov=[50.0, 40.0, 45.0, 60.0])
    assert plain["default_fov"] == PANEL_FOV
    _, poses, at_75 = _export(False, 10.0, 2.0, fov=[75.0, 50.0, 75.0, 60.0])
    assert all(abs(frame["fov"] - at_75["default_fov"]) > 1e-3 for frame in at_75["keyframes"])
    back = load_and_generate(at_75, fps=10.0, fov=30.0)  # even with the slider moved
    np.testing.assert_allclose([c["fov"] for c in back["camera_path"]], poses.fov, atol=1e-9)


@pytest.mark.parametrize("closed", [False, True])
def test_camera_path_import_maps_back_to_the_spec_world(closed: bool):
    _, poses, data = _export(closed, 10.0, 2.0)
    assert data["flythrough"]["closed"] is closed and data["is_cycle"] is False
    for imported in (per_camera(read_camera_path(data), scene=SCENE),
                     keyframed(read_keyframes(data), scene=SCENE, sampled=read_camera_path(data))):
        again = shot_poses(parse_spec(imported.data, source=Path("/tmp/flythrough-test/back.toml")))
        assert len(again) == len(poses)
        np.testing.assert_allclose(again.camera_to_world, poses.camera_to_world, atol=1e-9)
        np.testing.assert_allclose(again.fov, poses.fov, atol=1e-9)
    assert parse_spec(per_camera(read_camera_path(data), scene=SCENE).data,
                      source=Path("/tmp/flythrough-test/back.toml")).path.closed is closed


# ---- dataparser_transforms.json (tests/data/nerfstudio/dataparser_driver.py: nerfstudio's own normalisation) ----

def test_poses_in_the_trained_models_frame_are_the_dataparsers(tmp_path: Path):
    model = tmp_path / "model.json"
    assert main(["poses", str(EXAMPLES / "dataset_shot.toml"), "-o", str(model), "--format", "nerfstudio",
                 "--dataparser-transforms", str(EXAMPLES / "dataparser_transforms.json")]) == 0
    ours = np.reshape([c["camera_to_world"] for c in json.loads(model.read_text())["camera_path"]], (-1, 4, 4))
    theirs = np.array(json.loads((EXAMPLES / "dataparser_poses.json").read_text())["camera_to_world"])
    assert np.abs(ours[:, :3] - theirs).max() < 1e-6  # the dataparser's float32
    # And back, per camera and by keyframes: the spec's own poses.
    original = shot_poses(load_spec(EXAMPLES / "dataset_shot.toml"))
    for extra in ([], ["--keyframes"]):
        out = tmp_path / f"back{len(extra)}.toml"
        assert main(["import", str(model), "-o", str(out), "--builtin", "shapes", "--dataparser-transforms",
                     str(EXAMPLES / "dataparser_transforms.json"), *extra]) == 0
        again = shot_poses(load_spec(out))
        np.testing.assert_allclose(again.camera_to_world, original.camera_to_world, atol=1e-9)


def test_dataparser_transforms_are_checked(tmp_path: Path):
    transform, scale = dataparser_transform(json.loads((EXAMPLES / "dataparser_transforms.json").read_text()))
    poses = shot_poses(load_spec(EXAMPLES / "dataset_shot.toml")).camera_to_world
    np.testing.assert_allclose(from_model(to_model(poses, transform, scale), transform, scale), poses, atol=1e-12)
    with pytest.raises(ValueError, match=r"expected ns-train's dataparser_transforms\.json"):
        dataparser_transform({"transform": np.eye(4)[:3].tolist()})
    with pytest.raises(ValueError, match="not a rotation and translation"):
        dataparser_transform({"transform": (2 * np.eye(4))[:3].tolist(), "scale": 1.0})
    flat = tmp_path / "flat.json"
    assert main(["poses", str(EXAMPLES / "dataset_shot.toml"), "-o", str(flat), "--format", "json",
                 "--dataparser-transforms", str(EXAMPLES / "dataparser_transforms.json")]) == 2



#: Where .ci/run puts Debian's CPU-only torch (python3-torch, on the system Python) with jaxtyping from PyPI.
TORCH_VENV = NERFSTUDIO_VENV.parent / "nerfstudio-torch"


def _real_dataparser() -> tuple[str, str] | None:
    """(camera_utils.py, python) of nerfstudio's pose normalisation and a Python with torch: NERFSTUDIO_CAMERA_UTILS
    and NERFSTUDIO_PYTHON, else .venv/nerfstudio's camera_utils.py and .venv/nerfstudio-torch (what .ci/run
    builds); None where they are not there."""
    utils, python = nerfstudio_file("NERFSTUDIO_CAMERA_UTILS", "cameras/camera_utils.py"), nerfstudio_python(TORCH_VENV)
    return (utils, python) if utils and python else None


@pytest.mark.skipif(_real_dataparser() is None, reason="nerfstudio's dataparser is not here: .ci/run builds "
                    ".venv/nerfstudio (its camera_utils.py) and .venv/nerfstudio-torch (Debian's python3-torch, "
                    "jaxtyping), or set NERFSTUDIO_CAMERA_UTILS to its cameras/camera_utils.py and NERFSTUDIO_PYTHON "
                    "to a Python with torch (CPU) and jaxtyping (never the project's environment)")
def test_the_real_dataparser_puts_our_dataset_where_poses_puts_it(tmp_path: Path):
    """Our --dataset nerfstudio, normalised by nerfstudio's own code now: its cameras are our model-frame poses,
    and its dataparser_transforms.json is the stored one."""
    utils, python = _real_dataparser()
    spec = EXAMPLES / "dataset_shot.toml"
    assert main(["render", str(spec), "-o", str(tmp_path / "set"), "--quiet", "--dataset", "nerfstudio"]) == 0
    shutil.copy(tmp_path / "set" / "transforms.json", tmp_path / "dataset_transforms.json")
    subprocess.run([python, str(EXAMPLES / "dataparser_driver.py"), str(tmp_path)], check=True, timeout=600,
                   capture_output=True, env={**os.environ, "NERFSTUDIO_CAMERA_UTILS": utils})
    model = tmp_path / "model.json"
    assert main(["poses", str(spec), "-o", str(model), "--format", "nerfstudio", "--dataparser-transforms",
                 str(tmp_path / "dataparser_transforms.json")]) == 0
    ours = np.reshape([c["camera_to_world"] for c in json.loads(model.read_text())["camera_path"]], (-1, 4, 4))
    theirs = np.array(json.loads((tmp_path / "dataparser_poses.json").read_text())["camera_to_world"])
    assert np.abs(ours[:, :3] - theirs).max() < 1e-6  # the dataparser's float32
    fresh, stored = (json.loads((folder / "dataparser_transforms.json").read_text()) for folder in (tmp_path, EXAMPLES))
    np.testing.assert_allclose(fresh["transform"], stored["transform"], atol=1e-12)
    assert fresh["scale"] == pytest.approx(stored["scale"], abs=1e-12)

# ---- the real viewer, where a nerfstudio checkout and an environment with its packages are given ---------------

def test_the_real_nerfstudio_is_what_ci_builds_unless_a_variable_names_another(tmp_path: Path, monkeypatch):
    """With no variables the real-nerfstudio tests find .ci/run's environments; a variable wins, even naming
    nothing (then the test skips rather than run another nerfstudio than the one asked for)."""
    for name in ("NERFSTUDIO_RENDER_PANEL", "NERFSTUDIO_CAMERA_UTILS", "NERFSTUDIO_PYTHON"):
        monkeypatch.delenv(name, raising=False)
    root = Path(__file__).parents[1]
    for venv in (NERFSTUDIO_VENV, TORCH_VENV):
        assert f" {venv.relative_to(root)}/bin/python" in (root / ".ci" / "run").read_text()
    venv = tmp_path / "venv"
    panel = venv / "lib" / "python3.11" / "site-packages" / "nerfstudio" / "viewer" / "render_panel.py"
    panel.parent.mkdir(parents=True)
    panel.write_text("")
    (venv / "bin").mkdir()
    (venv / "bin" / "python").symlink_to(sys.executable)
    assert nerfstudio_file("NERFSTUDIO_RENDER_PANEL", "viewer/render_panel.py", venv) == str(panel)
    assert nerfstudio_file("NERFSTUDIO_CAMERA_UTILS", "cameras/camera_utils.py", venv) is None
    assert nerfstudio_python(venv) == str(venv / "bin" / "python")
    assert nerfstudio_python(tmp_path / "elsewhere") is None
    other = tmp_path / "render_panel.py"
    other.write_text("")
    monkeypatch.setenv("NERFSTUDIO_RENDER_PANEL", str(other))
    monkeypatch.setenv("NERFSTUDIO_PYTHON", sys.executable)
    assert nerfstudio_file("NERFSTUDIO_RENDER_PANEL", "viewer/render_panel.py", venv) == str(other)
    assert nerfstudio_python(venv) == sys.executable
    monkeypatch.setenv("NERFSTUDIO_RENDER_PANEL", str(tmp_path / "missing.py"))
    assert nerfstudio_file("NERFSTUDIO_RENDER_PANEL", "viewer/render_panel.py", venv) is None


@needs_real_viewer
def test_the_real_viewer_gives_back_every_frame(tmp_path: Path):
    s, poses, data = _export(True, 29.97, 2.0, fov=[75.0, 50.0, 75.0, 60.0])
    back = real_load_and_generate(data, tmp_path, FPS=29.97)
    matrices = np.reshape([c["camera_to_world"] for c in back["camera_path"]], (-1, 4, 4))
    assert len(matrices) == len(poses)
    assert _relative(matrices, nerfstudio_world(s.scene.up) @ poses.camera_to_world) <= 1e-9

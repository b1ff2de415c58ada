"""``flythrough import --keyframes`` of files written by nerfstudio's real viewer (tests/data/nerfstudio, made by
viewer_driver.py from the viewer's render_panel.py): the spec renders the file's camera_path frame for frame.

Measured (position over the path's size / rotation / fov, worst frame): open 3.7e-16 / 6.2e-14 deg / 2.8e-14 deg,
cycle 1.7e-16 / 3.1e-14 / 0, loop with fov and roll keys 7.3e-16 / 1.0e-13 / 3.6e-14, hold at 29.97 fps
4.8e-16 / 6.7e-14 / 0, pan on the spot 2.2e-16 units / 3.8e-14 / 0: float rounding, the same splines.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from flythrough.animation.camera import shot_poses
from flythrough.capture.nerfstudio import read_camera_path, read_keyframes
from flythrough.cli import main
from flythrough.spec import load_spec

VIEWER = Path(__file__).parent / "data" / "nerfstudio"
SAMPLED = ["viewer_open.json", "viewer_cycle.json", "viewer_loop_fov_roll.json", "viewer_hold.json",
           "viewer_pan.json"]


def _import(source: Path, out: Path, *args: str) -> str:
    assert main(["import", str(source), "-o", str(out), "--builtin", "shapes", "--keyframes", *args]) == 0
    return " ".join(line.lstrip("# ") for line in out.read_text().splitlines() if line.startswith("#"))


@pytest.mark.parametrize("name", SAMPLED)
def test_keyframes_render_the_viewers_camera_path_frame_for_frame(tmp_path: Path, name: str):
    data = json.loads((VIEWER / name).read_text())
    header = _import(VIEWER / name, tmp_path / "keyed.toml")
    shot = load_spec(tmp_path / "keyed.toml")
    poses, sampled = shot_poses(shot), read_camera_path(data)
    assert len(poses) == len(sampled) == int(data["fps"] * data["seconds"])  # the viewer truncates
    size = float(np.ptp(sampled.position, axis=0).max()) or 1.0  # a pan on the spot has no size: units
    distance = np.linalg.norm(poses.position - sampled.position, axis=1)
    turn = (Rotation.from_matrix(poses.camera_to_world[:, :3, :3]).inv()
            * Rotation.from_matrix(sampled.camera_to_world[:, :3, :3])).magnitude()
    assert distance.max() <= 1e-9 * size and np.degrees(turn).max() <= 1e-9
    np.testing.assert_allclose(poses.fov, sampled.fov, atol=1e-9)
    # Editable: the viewer's own keyframes, its tension and loop.
    assert len(shot.path.position.keys) == len(data["keyframes"]) and shot.path.closed == data["is_cycle"]
    assert shot.path.position.options["tension"] == data["smoothness_value"]
    # The header states the gap at the frames rendered.
    stated = re.search(r"at the (\d+) frames this spec renders: position max (\S+) .* view max (\S+) deg", header)
    assert stated and int(stated[1]) == len(poses) and float(stated[2]) <= 1e-9 * size


def test_one_keyframe_is_a_still(tmp_path: Path):
    header = _import(VIEWER / "viewer_single.json", tmp_path / "still.toml")
    data = json.loads((VIEWER / "viewer_single.json").read_text())
    assert data["camera_path"] == []  # the viewer itself renders nothing of one keyframe
    poses = shot_poses(load_spec(tmp_path / "still.toml"))
    assert len(poses) == 1 and "a still camera" in header
    np.testing.assert_allclose(poses.camera_to_world[0], np.reshape(data["keyframes"][0]["matrix"], (4, 4)),
                               atol=1e-12)


def test_keyframe_transition_overrides_become_key_times():
    keyframes = read_keyframes(json.loads((VIEWER / "viewer_open.json").read_text()))
    # Keyframe 2 overrides its transition with 1.5 s; the others take the default 1 s.
    np.testing.assert_allclose(keyframes.times, [0.0, 1.0, 2.5, 3.5])
    np.testing.assert_allclose(keyframes.fov, [75.0, 60.0, 75.0, 75.0])
    loop = read_keyframes(json.loads((VIEWER / "viewer_loop_fov_roll.json").read_text()))
    np.testing.assert_allclose(loop.times, [0.0, 0.8, 1.6, 2.85, 3.65, 4.45])  # a cycle returns to keyframe 0


def test_keyframes_needs_keyframes(tmp_path: Path, capsys: pytest.CaptureFixture[str]):
    source = tmp_path / "camera_path.json"
    data = json.loads((VIEWER / "viewer_open.json").read_text())
    del data["keyframes"]
    source.write_text(json.dumps(data))
    assert main(["import", str(source), "-o", str(tmp_path / "k.toml"), "--builtin", "shapes", "--keyframes"]) == 2
    assert "--keyframes needs a nerfstudio viewer camera_path.json with keyframes" in capsys.readouterr().err
    assert not (tmp_path / "k.toml").exists()


def test_keyframes_warn_about_what_they_cannot_carry(tmp_path: Path, capsys: pytest.CaptureFixture[str]):
    data = json.loads((VIEWER / "viewer_open.json").read_text())
    data["crop"] = {"crop_center": [0, 0, 0], "crop_scale": [1, 1, 1], "crop_rot": [0, 0, 0]}
    data["keyframes"][1]["aspect"] = 1.0
    source = tmp_path / "camera_path.json"
    source.write_text(json.dumps(data))
    assert main(["import", str(source), "-o", str(tmp_path / "k.toml"), "--builtin", "shapes", "--keyframes"]) == 0
    err = capsys.readouterr().err
    assert err.count("warning: crop:") == 1 and "warning: keyframes[1].aspect: 1 differs" in err

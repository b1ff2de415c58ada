"""``poses --format nerfstudio --keyframes keys``: the spec's own keys as the viewer's keyframes. A spec that is the
viewer's spline (what ``import --keyframes`` writes of the real viewer's files in tests/data/nerfstudio) comes
back from Load Path + Generate Command frame for frame (tests/viewer_emulation.py, and the real panel where
NERFSTUDIO_RENDER_PANEL / NERFSTUDIO_PYTHON are given); any other spec gets its keys, editable, and a note of what
the viewer's spline changes.

Measured (emulation; worst frame over the path's size, or units for the pan on the spot): open 3.0e-16,
cycle 1.5e-16, loop with fov and roll 7.3e-16, hold at 29.97 fps 4.2e-16, pan 3.0e-16 units; fov within 3.6e-14 deg.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from factory import AROUND, spec_dict, write_spec
from viewer_emulation import load_and_generate, needs_real_viewer, real_load_and_generate

from flythrough.animation.camera import shot_poses
from flythrough.cli import main
from flythrough.export.nerfstudio import nerfstudio_world
from flythrough.export.viewer_keys import panel_fps, viewer_keys
from flythrough.spec import load_spec

VIEWER = Path(__file__).parent / "data" / "nerfstudio"
SAMPLED = ["viewer_open.json", "viewer_cycle.json", "viewer_loop_fov_roll.json", "viewer_hold.json",
           "viewer_pan.json"]


def _keys_file(spec: Path, out: Path, *extra: str) -> dict:
    assert main(["poses", str(spec), "-o", str(out), "--format", "nerfstudio", "--keyframes", "keys", *extra]) == 0
    return json.loads(out.read_text())


def _imported(tmp_path: Path, name: str) -> Path:
    spec = tmp_path / "keyed.toml"
    assert main(["import", str(VIEWER / name), "-o", str(spec), "--builtin", "shapes", "--keyframes"]) == 0
    return spec


def _matrices(cameras: list[dict], field: str = "camera_to_world") -> np.ndarray:
    return np.reshape([camera[field] for camera in cameras], (-1, 4, 4))


def _gap(matrices: np.ndarray, expected: np.ndarray) -> float:
    """Largest entry difference over the path's size (units when the camera stays put)."""
    size = float(np.ptp(expected[:, :3, 3], axis=0).max())
    return float(np.abs(matrices - expected).max() / (size if size > 1e-9 else 1.0))


@pytest.mark.parametrize("name", SAMPLED)
def test_a_viewer_spline_spec_comes_back_from_the_viewer_frame_for_frame(tmp_path: Path, name: str):
    viewer = json.loads((VIEWER / name).read_text())
    spec = _imported(tmp_path, name)
    shot = load_spec(spec)
    data = _keys_file(spec, tmp_path / "keys.json")
    # The viewer's own keyframes again: poses, fovs, transitions, loop and tension.
    assert len(data["keyframes"]) == len(viewer["keyframes"])
    assert _gap(_matrices(data["keyframes"], "matrix"), _matrices(viewer["keyframes"], "matrix")) <= 1e-12
    np.testing.assert_allclose([k["fov"] for k in data["keyframes"]], [k["fov"] for k in viewer["keyframes"]],
                               atol=1e-9)
    assert (data["is_cycle"], data["smoothness_value"]) == (viewer["is_cycle"], viewer["smoothness_value"])
    assert "gives back these" in data["flythrough"]["viewer"]
    keys = viewer_keys(shot)
    assert keys.differs == ()
    back = load_and_generate(data, fps=keys.fps, loop=data["is_cycle"], tension=data["smoothness_value"])
    poses = shot_poses(shot)
    assert len(back["camera_path"]) == len(poses) == len(viewer["camera_path"])
    expected = nerfstudio_world(shot.scene.up) @ poses.camera_to_world
    assert _gap(_matrices(back["camera_path"]), expected) <= 1e-9
    assert _gap(_matrices(back["camera_path"]), _matrices(viewer["camera_path"])) <= 1e-9
    np.testing.assert_allclose([c["fov"] for c in back["camera_path"]], poses.fov, atol=1e-9)


def test_other_specs_get_their_keys_and_what_the_viewer_changes(tmp_path: Path):
    spec = write_spec(tmp_path, spec_dict({"closed": True, **AROUND}))
    shot = load_spec(spec)
    data = _keys_file(spec, tmp_path / "keys.json")
    poses = shot_poses(shot)
    assert len(data["keyframes"]) == 4 and data["is_cycle"] is True
    # Keyframe 0 is the shot's first frame; the exact frames are still in camera_path for ns-render.
    world = nerfstudio_world(shot.scene.up)
    np.testing.assert_allclose(_matrices(data["keyframes"], "matrix")[0], world @ poses.camera_to_world[0],
                               atol=1e-12)
    assert _gap(_matrices(data["camera_path"]), world @ poses.camera_to_world) <= 1e-12
    steps = [k["override_transition_sec"] for k in data["keyframes"]]
    assert sum(steps) == pytest.approx(shot.output.duration) and all(k["override_transition_enabled"]
                                                                      for k in data["keyframes"])
    note = data["flythrough"]["viewer"]
    for differs in ("position is catmull-rom", "timing is 'constant'", "the view is given by"):
        assert differs in note
    chase = _keys_file(Path(__file__).parents[1] / "scenes" / "chase" / "chase.toml", tmp_path / "chase.json")
    assert "the position keys are in the moving frame of 'car'" in chase["flythrough"]["viewer"]


def test_paths_that_miss_their_keys_are_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]):
    path = {"target": AROUND["target"], "position": {**AROUND["position"], "kind": "bspline"}}
    spec = write_spec(tmp_path, spec_dict(path))
    out = tmp_path / "keys.json"
    assert main(["poses", str(spec), "-o", str(out), "--format", "nerfstudio", "--keyframes", "keys"]) == 2
    assert "the bspline path does not pass through keys" in capsys.readouterr().err and not out.exists()
    assert main(["poses", str(spec), "-o", str(out), "--format", "json", "--keyframes", "keys"]) == 2
    assert "--keyframes only applies to --format nerfstudio" in capsys.readouterr().err and not out.exists()
    still = write_spec(tmp_path, spec_dict({"position": {"keys": [[4, 1.6, 0]]},
                                            "look_at": {"keys": [[0, 0.5, 0], [0, 1, 1]]}}), name="still.toml")
    assert main(["poses", str(still), "-o", str(out), "--format", "nerfstudio", "--keyframes", "keys"]) == 2
    assert "one position key (a still camera) is one keyframe" in capsys.readouterr().err and not out.exists()


def test_the_panel_fps_gives_the_spec_its_frame_count():
    """The viewer renders int(fps * seconds) frames; the roundest FPS that gives the spec's count."""
    assert panel_fps(104, 3.5, 104 / 3.5) == 29.8 and int(29.8 * 3.5) == 104
    assert panel_fps(12, 2.0, 6.0) == 6.0
    assert panel_fps(120, 4.0, 30.0) == 30.0


@needs_real_viewer
@pytest.mark.parametrize("name", ["viewer_loop_fov_roll.json", "viewer_hold.json"])
def test_the_real_viewer_gives_back_a_viewer_spline_spec(tmp_path: Path, name: str):
    spec = _imported(tmp_path, name)
    shot = load_spec(spec)
    data = _keys_file(spec, tmp_path / "keys.json")
    back = real_load_and_generate(data, tmp_path, FPS=viewer_keys(shot).fps, Loop=data["is_cycle"],
                                  Spline_tension=data["smoothness_value"])
    poses = shot_poses(shot)
    assert len(back["camera_path"]) == len(poses)
    assert _gap(_matrices(back["camera_path"]), nerfstudio_world(shot.scene.up) @ poses.camera_to_world) <= 1e-9
    np.testing.assert_allclose([c["fov"] for c in back["camera_path"]], poses.fov, atol=1e-9)

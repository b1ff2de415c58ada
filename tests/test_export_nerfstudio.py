"""nerfstudio export against example files written the way nerfstudio's viewer writes them (tests/data/nerfstudio,
see make_viewer_examples.py there): the viewer's "Load Path" reads our keyframes, ns-render our camera_path."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from factory import AROUND, shot

from flythrough.animation.camera import shot_poses
from flythrough.export.nerfstudio import nerfstudio_path

EXAMPLES = Path(__file__).parent / "data" / "nerfstudio"
OUTPUT = {"width": 640, "height": 360, "fps": 10.0, "duration": 2.0}


def _schema(value: object) -> object:
    """The JSON types of a value, lists by their first element (None: any, the viewer writes null there)."""
    if isinstance(value, dict):
        return {key: _schema(item) for key, item in value.items()}
    if isinstance(value, list):
        return [_schema(value[0])] if value else []
    return "number" if isinstance(value, int | float) and not isinstance(value, bool) else type(value).__name__


def _load_path(data: dict) -> tuple[list[np.ndarray], list[float], float]:
    """What the viewer's Load Path takes from a file, and its duration (compute_duration: transitions summed)."""
    keyframes = data["keyframes"]
    poses = [np.array(frame["matrix"]).reshape(4, 4) for frame in keyframes]
    fovs = [frame["fov"] if abs(frame["fov"] - data.get("default_fov", 0.0)) > 1e-3 else data["default_fov"]
            for frame in keyframes]
    default = data.get("default_transition_sec", 0.5)
    steps = [f["override_transition_sec"] if f.get("override_transition_enabled") and f.get("override_transition_sec")
             is not None else default for f in keyframes]
    duration = sum(steps if data["is_cycle"] else steps[1:])
    return poses, fovs, duration


@pytest.mark.parametrize("example", ["viewer_open.json", "viewer_cycle.json"])
def test_export_has_every_field_the_viewer_writes_with_its_types(example):
    viewer = json.loads((EXAMPLES / example).read_text())
    poses = shot_poses(shot({"closed": False, **AROUND}, output=OUTPUT))
    ours = json.loads(json.dumps(nerfstudio_path(poses, width=640, height=360, fps=10.0, duration=2.0, closed=False)))
    theirs, mine = _schema(viewer), _schema(ours)
    assert set(theirs) <= set(mine)
    for key in theirs:
        if key == "keyframes":  # the viewer writes null or a number for an override it has not set
            assert set(theirs[key][0]) == set(mine[key][0])
            assert {k: v for k, v in theirs[key][0].items() if k != "override_transition_sec"} == {
                k: v for k, v in mine[key][0].items() if k != "override_transition_sec"}
        else:
            assert mine[key] == theirs[key], key


def test_viewer_example_round_trips_through_the_viewer_reader():
    """The reader emulation itself, on the viewer's own file: its duration is the file's seconds."""
    for example in ("viewer_open.json", "viewer_cycle.json"):
        data = json.loads((EXAMPLES / example).read_text())
        _, _, duration = _load_path(data)
        assert duration == pytest.approx(data["seconds"])
        assert len(data["camera_path"]) == int(data["fps"] * data["seconds"])


@pytest.mark.parametrize("closed", [False, True])
def test_viewer_loads_every_camera_as_a_keyframe_with_the_shot_duration(closed):
    poses = shot_poses(shot({"closed": closed, **AROUND}, output=OUTPUT))
    data = json.loads(json.dumps(nerfstudio_path(poses, width=640, height=360, fps=10.0, duration=2.0,
                                                 closed=closed)))
    matrices, fovs, duration = _load_path(data)
    assert len(matrices) == len(poses) == 20
    np.testing.assert_array_equal(np.stack(matrices), poses.camera_to_world)
    np.testing.assert_allclose(fovs, poses.fov, rtol=0, atol=1e-12)
    assert duration == pytest.approx(2.0, abs=1e-12) and data["seconds"] == 2.0
    # Frame k of the shot is keyframe k at k * default_transition_sec: the viewer's timing is the shot's.
    np.testing.assert_allclose(np.arange(20) * data["default_transition_sec"], poses.time, atol=1e-12)
    assert all(frame["aspect"] == pytest.approx(16 / 9) for frame in data["keyframes"])
    # ns-render still reads camera_path: the same cameras.
    np.testing.assert_array_equal([c["camera_to_world"] for c in data["camera_path"]],
                                  [f["matrix"] for f in data["keyframes"]])

"""Pose formats: JSON and CSV tables, nerfstudio camera paths, TOML text (their import: test_capture_*.py)."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import factory
import numpy as np
import pytest
import tomllib

from flythrough.animation.camera import shot_poses
from flythrough.errors import InputError
from flythrough.export.nerfstudio import nerfstudio_path
from flythrough.export.spec_text import shot_data, to_toml
from flythrough.export.tables import poses_csv, poses_table
from flythrough.spec import parse_spec


@pytest.fixture(scope="module")
def shot():
    return factory.shot(
        {
            "timing": "ease-in-out",
            "position": {"keys": [[0, 1.6, 8], [4, 1.6, 4], [6, 2.5, -2], [2, 3, -6]]},
            "look_at": {"keys": [[0, 1, 0], [2, 1, 0], [4, 1.5, -4], [0, 0.5, -8]]},
            "roll": {"keys": [0, 10, -5, 0]},
            "fov": {"kind": "linear", "keys": [50, 40, 45, 60]},
        },
        output={"width": 640, "height": 360, "fps": 10.0, "duration": 3.0},
    )


def test_json_table_holds_every_frame(shot):
    poses = shot_poses(shot)
    table = json.loads(json.dumps(poses_table(poses, width=640, height=360, fps=10.0)))
    assert (table["width"], table["height"], table["fps"], len(table["frames"])) == (640, 360, 10.0, 30)
    frame = table["frames"][7]
    assert set(frame) == {"index", "time", "camera_to_world", "position", "look_at", "fov"}
    assert frame["index"] == 7 and frame["time"] == pytest.approx(7 * 3.0 / 29)
    np.testing.assert_array_equal(frame["camera_to_world"], poses.camera_to_world[7])
    np.testing.assert_array_equal(frame["position"], poses.camera_to_world[7, :3, 3])
    assert frame["fov"] == poses.fov[7]


def test_csv_has_named_columns_and_row_major_matrix(shot):
    poses = shot_poses(shot)
    rows = list(csv.DictReader(io.StringIO(poses_csv(poses))))
    assert len(rows) == 30
    assert list(rows[0])[:4] == ["index", "time", "m00", "m01"] and list(rows[0])[-1] == "fov"
    row = rows[12]
    matrix = np.array([[float(row[f"m{r}{c}"]) for c in range(4)] for r in range(4)])
    np.testing.assert_array_equal(matrix, poses.camera_to_world[12])  # repr round-trips floats exactly
    np.testing.assert_array_equal([float(row[k]) for k in "xyz"], poses.position[12])
    assert float(row["look_at_z"]) == poses.look_at[12, 2] and float(row["fov"]) == poses.fov[12]


def test_nerfstudio_path_has_the_fields_ns_render_reads(shot):
    poses = shot_poses(shot)
    data = nerfstudio_path(poses, width=640, height=360, fps=10.0, duration=3.0, closed=False)
    assert data["camera_type"] == "perspective"
    assert (data["render_width"], data["render_height"], data["fps"], data["seconds"]) == (640, 360, 10.0, 3.0)
    camera = data["camera_path"][5]
    assert camera["aspect"] == pytest.approx(16 / 9) and camera["fov"] == poses.fov[5]
    # nerfstudio's world (+Z up): the spec's turned by applied_transform, which the file gives (y up -> z up).
    turn = np.vstack([data["applied_transform"], [0, 0, 0, 1]])
    np.testing.assert_array_equal(turn[:3, :3], [[1, 0, 0], [0, 0, -1], [0, 1, 0]])
    np.testing.assert_allclose(np.reshape(camera["camera_to_world"], (4, 4)), turn @ poses.camera_to_world[5],
                               atol=1e-15)


def test_to_toml_writes_comments_and_parses_back():
    data = {"scene": {"builtin": "shapes", "lights": False}, "path": {"closed": True, "timing": [[0, 0], [1, 1]],
            "position": {"keys": [[0.1, 2, 3], [4, 5, 6]], "times": list(np.linspace(0, 1, 11))}}}
    text = to_toml(data, comments={"scene.lights": "no rig"}, header="a shot")
    assert text.startswith("# a shot\n") and "# no rig\nlights = false" in text
    parsed = tomllib.loads(text)
    assert parsed["scene"] == {"builtin": "shapes", "lights": False}
    assert parsed["path"]["position"]["keys"] == [[0.1, 2, 3], [4, 5, 6]]
    assert parsed["path"]["position"]["times"] == list(np.linspace(0, 1, 11))
    assert parsed["path"]["timing"] == [[0, 0], [1, 1]]
    with pytest.raises(InputError, match="TOML cannot hold the number nan"):
        to_toml({"x": float("nan")})


def test_shot_data_writes_paths_relative_to_the_spec(tmp_path: Path):
    (tmp_path / "models").mkdir()
    (tmp_path / "models" / "m.ply").write_text("ply\n")
    data = {"scene": {"mesh": "models/m.ply"}, "output": {"duration": 2.0, "dir": "out"},
            "path": {"target": [0, 0, 0], "position": {"keys": [[1, 0, 0], [2, 0, 0]]}}}
    shot = parse_spec(data, source=tmp_path / "a.toml")
    written = shot_data(shot, folder=tmp_path / "sub")
    assert written["scene"]["mesh"] == "../models/m.ply" and written["output"]["dir"] == "../out"
    assert "frames" not in written["output"] and "look_ahead" not in written["path"]
    again = parse_spec(tomllib.loads(to_toml(written)), source=tmp_path / "sub" / "b.toml")
    assert again.scene.mesh == shot.scene.mesh and again.output.dir == shot.output.dir
    assert again.path == shot.path

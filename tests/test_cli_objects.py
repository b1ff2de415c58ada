"""The spec commands with [[objects]]: poses writes object transforms (JSON key, objects.csv), validate checks
node names against the scene (exit 2, one line, no traceback), and the chase demo validates."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
from cli_helpers import run_cli
from factory import write_spec

from flythrough.animation.objects import object_transforms
from flythrough.cli import main
from flythrough.scene.load import object_rests
from flythrough.spec import load_spec

ROOT = Path(__file__).resolve().parents[1]
SPEC = """
[scene]
builtin = "traffic"
[output]
fps = 5
duration = 2.0
[path]
target = "object:car"
[path.position]
keys = [[0, 3, 8], [4, 3, 6]]
[[objects]]
name = "{name}"
node = "car"
forward_axis = "+x"
look = "ahead"
[objects.position]
kind = "linear"
keys = [[-4, 0, 0], [0, 0, 0]]
"""


@pytest.fixture
def spec(tmp_path: Path) -> Path:
    return write_spec(tmp_path, SPEC.format(name="car"))


def test_poses_json_holds_each_objects_world_transform_per_frame(spec: Path, tmp_path: Path):
    assert main(["poses", str(spec), "-o", str(tmp_path / "poses.json")]) == 0
    data = json.loads((tmp_path / "poses.json").read_text())
    car = np.array(data["objects"]["car"])
    assert car.shape == (10, 4, 4)
    np.testing.assert_allclose(car[:, :3, 3], np.column_stack([np.linspace(-4, 0, 10), np.zeros(10), np.zeros(10)]),
                               atol=1e-12)
    np.testing.assert_allclose(car[:, :3, 0], np.tile([1.0, 0.0, 0.0], (10, 1)), atol=1e-12)  # +x drives ahead


def test_poses_csv_writes_objects_csv_beside_it(spec: Path, tmp_path: Path):
    assert main(["poses", str(spec), "-o", str(tmp_path / "poses.csv")]) == 0
    rows = list(csv.DictReader((tmp_path / "objects.csv").open()))
    assert len(rows) == 10 and {row["object"] for row in rows} == {"car"}
    shot = load_spec(spec)
    assert float(rows[4]["time"]) == pytest.approx(4 * 2.0 / 9)  # an open path's frames span 0 .. duration
    expected = object_transforms(shot, np.array([4 * 2.0 / 9]), rest=object_rests("traffic", shot.objects))["car"]
    matrix = np.array([float(rows[4][f"m{r}{c}"]) for r in range(4) for c in range(4)]).reshape(4, 4)
    np.testing.assert_allclose(matrix, expected[0], atol=1e-12)


def test_poses_csv_refuses_to_overwrite_an_objects_csv_before_writing_anything(spec: Path, tmp_path: Path):
    (tmp_path / "objects.csv").write_text("mine\n")
    result = run_cli("poses", spec, "-o", tmp_path / "p.csv")
    assert result.returncode == 2 and "objects.csv' exists; pass --overwrite" in result.stderr
    assert not (tmp_path / "p.csv").exists() and (tmp_path / "objects.csv").read_text() == "mine\n"


def test_validate_refuses_an_unknown_node_with_a_suggestion(tmp_path: Path):
    path = tmp_path / "shot.toml"
    path.write_text(SPEC.format(name="car").replace('node = "car"', 'node = "cra"'))
    result = run_cli("validate", path)
    assert result.returncode == 2
    assert "objects[0] ('car'): no node 'cra' in the scene (did you mean 'car'?)" in result.stderr
    assert "Traceback" not in result.stderr


def test_the_chase_demo_validates():
    assert main(["validate", str(ROOT / "scenes" / "chase" / "chase.toml")]) == 0


def test_path_preview_draws_object_paths_forward_axes_and_their_swept_bounds(spec: Path):
    from flythrough.animation.objects import object_motions
    from flythrough.preview import path_figure, scene_box

    shot = load_spec(spec)
    bounds = scene_box(shot)
    assert bounds[0, 0] == pytest.approx(-12.0) and bounds[1, 1] == pytest.approx(3.6)  # the street's, car inside
    top = path_figure(shot, size=(800, 600), bounds=bounds).axes[0]
    trail = next(a for a in top.get_children() if a.get_gid() == "object-car").get_xydata()
    np.testing.assert_allclose(trail[[0, -1]], [[-4.0, 0.0], [0.0, 0.0]], atol=1e-12)
    arrows = next(a for a in top.get_children() if a.get_gid() == "object-car-forward")
    assert np.all(arrows.U > 0) and np.allclose(arrows.V, 0.0)  # it drives along +x, facing +x
    motion = object_motions(shot, np.array([0.0]))["car"]
    np.testing.assert_allclose(motion.frame[0, :, 2], [1.0, 0.0, 0.0], atol=1e-12)


def test_swept_bounds_grow_with_an_object_that_leaves_the_scene(tmp_path: Path):
    from flythrough.preview import scene_box

    path = tmp_path / "shot.toml"
    path.write_text(SPEC.format(name="car").replace("[[-4, 0, 0], [0, 0, 0]]", "[[-4, 0, 0], [20, 0, 0]]"))
    bounds = scene_box(load_spec(path))
    assert bounds[1, 0] == pytest.approx(20.0 + 0.85)  # the car's bonnet, 0.85 ahead of its origin, at the end
    assert bounds[1, 1] == pytest.approx(3.6)  # the car (1.075 high) stays below the street's ring


def test_a_shot_with_objects_round_trips_through_its_toml_text(spec: Path, tmp_path: Path):
    import tomllib

    from flythrough.export.spec_text import shot_data, to_toml
    from flythrough.spec import parse_spec

    shot = load_spec(spec)
    text = to_toml(shot_data(shot, folder=tmp_path))
    assert "[[objects]]" in text and "[objects.position]" in text
    again = parse_spec(tomllib.loads(text), source=tmp_path / "again.toml")
    assert again.objects == shot.objects and again.path == shot.path


def test_scene_checks_use_the_followed_cameras_world_position_and_leave_moving_nodes_out(tmp_path: Path):
    from flythrough.animation.camera import shot_poses
    from flythrough.checks.collide import Collider
    from flythrough.checks.geometry import scene_geometry
    from flythrough.run.pipeline import produce
    from flythrough.scene.load import scene_meshes

    path = tmp_path / "shot.toml"
    path.write_text(SPEC.format(name="car").replace('target = "object:car"', 'follow = "car"\ntarget = "object:car"')
                    .replace("keys = [[0, 3, 8], [4, 3, 6]]", "keys = [[0, 2.5, -5]]"))
    shot = load_spec(path)
    static = scene_meshes("traffic", shot.objects)
    assert "car_body" not in static.geometry and len(static.geometry) == len(scene_meshes("traffic").geometry) - 6
    poses = shot_poses(shot)
    check = produce(shot).check
    expected, _ = Collider(scene_geometry(static)).clearance(poses.position)
    np.testing.assert_allclose(check.frame_clearance, expected, atol=1e-9)

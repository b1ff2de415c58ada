"""The editor without a browser: what it draws is the rig's own output, the display budget, the command's exits."""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
import trimesh
from cli_helpers import cli_command, run_cli

from flythrough.animation.camera import poses_at, shot_poses
from flythrough.edit import EditSession
from flythrough.edit.display import decimate, display_meshes
from flythrough.edit.drawing import SAMPLES, drawing, frame_pose, opencv_rotation, problem_segments, segments
from flythrough.edit.panels import interval_text
from flythrough.scene.load import scene_meshes

ROOT = Path(__file__).resolve().parents[1]


def test_the_drawing_is_the_pipelines_own_poses() -> None:
    session = EditSession.from_spec(ROOT / "scenes" / "demo" / "demo.toml")
    shot = session.shot()
    drawn = drawing(session.production(), rests={})
    dense = poses_at(shot, np.linspace(0.0, shot.output.duration, SAMPLES))
    np.testing.assert_array_equal(drawn.path, dense.position)
    np.testing.assert_array_equal(drawn.look_path, dense.look_at)
    np.testing.assert_array_equal(drawn.frames.camera_to_world, shot_poses(shot).camera_to_world)
    # the frusta at the keys stand exactly on the keys (an interpolating family) and look at the look-at keys
    np.testing.assert_allclose(drawn.key_poses.position, drawn.keys, atol=1e-9)
    forward = -drawn.key_poses.camera_to_world[:, :3, 2]
    towards = drawn.look_keys - drawn.keys
    np.testing.assert_allclose(forward, towards / np.linalg.norm(towards, axis=1, keepdims=True), atol=1e-9)
    assert drawn.aspect == 1280 / 720


def test_opencv_rotation_keeps_the_view_direction_and_flips_up() -> None:
    pose = np.eye(4)
    rotation = opencv_rotation(pose)
    np.testing.assert_array_equal(rotation @ [0, 0, 1], [0, 0, -1])  # OpenCV +Z forward = OpenGL -Z
    np.testing.assert_array_equal(rotation @ [0, 1, 0], [0, -1, 0])  # OpenCV +Y down
    assert np.linalg.det(rotation) == 1.0


def test_segments_of_a_polyline_and_a_loop() -> None:
    points = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0]], dtype=float)
    assert segments(points).shape == (2, 2, 3)
    np.testing.assert_array_equal(segments(points, closed=True)[-1], [[1, 1, 0], [0, 0, 0]])


def test_large_meshes_are_decimated_to_the_budget_small_ones_kept_whole(tmp_path: Path) -> None:
    sphere = trimesh.creation.icosphere(subdivisions=5)  # 20480 triangles
    box = trimesh.creation.box()
    box.apply_translation([3, 0, 0])
    path = tmp_path / "two.glb"
    trimesh.Scene([sphere, box]).export(path)
    whole = display_meshes(scene_meshes(path))
    assert sorted(m.triangles for m in whole) == [12, 20480] and all(m.mesh is not None for m in whole)
    small = display_meshes(scene_meshes(path), budget=2000)
    assert sum(m.triangles for m in small) <= 2000 * 1.05
    biggest = max(small, key=lambda m: m.triangles)
    assert biggest.triangles > 1000
    # the simplified sphere is still the unit sphere: its vertices stay near radius 1
    np.testing.assert_allclose(np.linalg.norm(biggest.vertices, axis=1), 1.0, atol=0.05)
    vertices, faces = decimate(box.vertices, box.faces, 100)
    assert len(faces) == 12 and vertices is not None  # already under the count: unchanged


def start_editor(*args: str) -> subprocess.Popen:
    return subprocess.Popen(cli_command("edit", *args, "--no-browser", "--port", "0"),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"})


def wait_for_line(process: subprocess.Popen, text: str, timeout: float = 60.0) -> list[str]:
    lines, deadline = [], time.monotonic() + timeout
    while time.monotonic() < deadline:
        line = process.stdout.readline()
        if not line:
            break
        lines.append(line)
        if text in line:
            return lines
    process.kill()
    pytest.fail(f"the editor never said {text!r}: {lines} {process.stderr.read()}")


@pytest.mark.slow
def test_ctrl_c_with_nothing_edited_says_nothing_was_saved_and_exits_0(tmp_path: Path) -> None:
    pytest.importorskip("viser")
    mesh = tmp_path / "box.ply"
    trimesh.creation.box().export(mesh)
    editor = start_editor(str(mesh))  # a new spec, never edited
    lines = wait_for_line(editor, "editing")
    assert "localhost" in lines[-1] and str(tmp_path / "box.toml") in lines[-1]
    editor.send_signal(signal.SIGINT)
    out, err = editor.communicate(timeout=30)
    assert editor.returncode == 0, err
    assert f"stopped; nothing was edited, nothing was saved ({tmp_path / 'box.toml'} was not written)" in out
    assert "Traceback" not in err and "unsaved" not in err
    assert not (tmp_path / "box.toml").exists()


def test_edit_of_a_bad_spec_names_the_field_and_exits_2(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("[scene]\nbuiltin = 'gallery'\n[path.position]\nkeys = [[0, 0, 0], [1, 1]]\n")
    result = run_cli("edit", bad, "--no-browser", cwd=ROOT, timeout=60)
    assert result.returncode == 2
    assert "path.position.keys[1]: expected 3 finite numbers [x, y, z], got [1, 1]" in result.stderr
    assert "Traceback" not in result.stderr
    assert result.stdout == ""


def test_the_checks_panel_reports_a_path_through_a_box(tmp_path: Path) -> None:
    from flythrough.edit.report import check_report

    mesh = tmp_path / "box.ply"
    trimesh.creation.box((2, 2, 2)).export(mesh)
    spec = tmp_path / "through.toml"
    spec.write_text(f"""
[scene]
mesh = "{mesh.name}"
[output]
duration = 2
fps = 10
[path]
look = "ahead"
[path.position]
kind = "linear"
keys = [[-5, 0.25, 0], [5, 0.25, 0]]
""")
    session = EditSession.from_spec(spec)
    production = session.production()
    text = check_report(production.shot, production.check)
    # constant speed from x = -5 to 5 in 2 s: the faces x = -1 and x = 1 are crossed at 0.8 s and 1.2 s
    errors = [line for line in text.splitlines() if line.startswith("- **error:** camera crosses a surface")]
    assert len(errors) == 2 and "at t = 0.80 s" in errors[0] and "at t = 1.20 s" in errors[1]
    assert [e for e in session.refusals() if "crosses a surface" in e] == [e[len("- **error:** "):] for e in errors]
    # the problem intervals (the crossings, and inside the box between them) are drawn red on the path: the
    # segments from x = -1 to 1, give or take one drawn step (10 / 1199) at each end
    red = problem_segments(drawing(production, rests={}))
    step = 10 / (SAMPLES - 1)
    assert red[..., 0].min() == pytest.approx(-1, abs=2 * step) and red[..., 0].max() == pytest.approx(1, abs=2 * step)
    session.move_key("position", 0, [-5, 3, 0])
    session.move_key("position", 1, [5, 3, 0])
    production = session.production()
    text = check_report(production.shot, production.check)
    assert text.startswith("Closest approach 2 ") and "No collisions" in text  # 3 above a box of half-size 1
    assert session.refusals() == [] and len(problem_segments(drawing(production, rests={}))) == 0


def test_frame_pose_gives_viser_the_transforms_rotation_translation_and_scale() -> None:
    import viser.transforms as tf

    angle = 0.7
    rotation = np.array([[np.cos(angle), 0, np.sin(angle)], [0, 1, 0], [-np.sin(angle), 0, np.cos(angle)]])
    transform = np.eye(4)
    transform[:3, :3] = rotation @ np.diag([2.0, 0.5, 3.0])
    transform[:3, 3] = [1, 2, 3]
    wxyz, position, scale = frame_pose(transform)
    np.testing.assert_allclose(tf.SO3(np.asarray(wxyz)).as_matrix(), rotation, atol=1e-12)
    np.testing.assert_allclose(position, [1, 2, 3])
    np.testing.assert_allclose(scale, [2.0, 0.5, 3.0], atol=1e-12)


def test_moving_objects_are_drawn_where_the_pipeline_puts_them() -> None:
    """The chase car: its drawn transform at every frame is the production's, its drawn path the pipeline's
    world_at, and its parts in its own frame put back where the static scene had them at rest."""
    from flythrough.edit.world import object_parts
    from flythrough.run.pipeline import world_at

    session = EditSession.from_spec(ROOT / "scenes" / "chase" / "chase.toml")
    production = session.production()
    drawn = drawing(production, rests=session.world.rests)
    np.testing.assert_array_equal(drawn.objects["car"], production.objects["car"])
    _, placed = world_at(production.shot, drawn.times, rests=session.world.rests)
    np.testing.assert_array_equal(drawn.object_paths["car"], placed["car"][:, :3, 3])
    # the path runs from the first key to the last (objects.position keys of chase.toml)
    np.testing.assert_allclose(drawn.object_paths["car"][[0, -1]], [[-9.0, 0.0, 1.2], [8.5, 0.0, 0.6]], atol=1e-9)
    np.testing.assert_allclose(drawn.object_keys["car"][1], [1.0, 0.0, -0.4])
    parts = object_parts(session.world)["car"]
    assert len(parts) >= 2  # the body and its wheels, each a mesh
    rest = session.world.rests["car"]
    whole = scene_meshes("traffic")
    at_rest = np.vstack([trimesh.transform_points(p.vertices, rest) for p in parts])
    static = np.vstack([g.vertices for g in whole.dump(concatenate=False)])
    # every vertex of the car in its frame, put at its rest pose, is a vertex of the scene as loaded
    from scipy.spatial import cKDTree

    assert cKDTree(static).query(at_rest)[0].max() < 1e-6


def test_the_key_panel_says_how_long_the_next_interval_is_and_how_it_is_eased() -> None:
    data = {"path": {"timing": "ease-in-out"}, "objects": [{"name": "car"}]}
    assert interval_text(data, None, 1, [0, 2.5, 5.5]) == "to key 2: 3 s, eased `ease-in-out` (the shot's timing)"
    assert interval_text(data, None, 2, [0, 2.5, 5.5]) == "after this key: the end of the shot"
    assert interval_text(data, "car", 0, [0, 4]) == "to key 1: 4 s, constant speed (the shot's timing)"
    assert interval_text({"path": {"timing": [[0, 0], [1, 1]]}}, None, 0, None) == (
        "over the shot: eased by distance-time keys")


def test_a_camera_through_the_moving_car_is_refused_named_and_drawn_red(tmp_path: Path) -> None:
    text = (ROOT / "scenes" / "chase" / "chase.toml").read_text(encoding="utf-8")
    path = tmp_path / "chase.toml"
    path.write_text(text.replace('dir = "../../renders/chase"', 'dir = "renders"'), encoding="utf-8")
    session = EditSession.from_spec(path)
    assert session.refusals() == []
    session.move_key("position", 1, [0.0, 0.7, 0.0])  # key 1 in the car's frame: inside its body
    inside = [r for r in session.refusals() if r.startswith("camera inside object 'car' from t = ")]
    assert inside
    shown = drawing(session.production(), rests=session.world.rests)
    spans = [(start, end) for start, end, kind in shown.problems if kind == "inside"]
    assert len(spans) == len(inside) and len(problem_segments(shown)) > 0
    assert session.save() == path  # written all the same: work is never lost
    checked = run_cli("validate", path, timeout=120)  # and validate, on its own, refuses it for the same reasons
    assert checked.returncode == 2
    assert all(reason in checked.stdout + checked.stderr for reason in inside)

"""Viewpoint samplers: Fibonacci sphere and hemisphere, uniform box; every view looks at the target, level;
deterministic per seed; a filter (the clearance hook) redraws until enough views are kept; spec errors."""

from __future__ import annotations

from pathlib import Path

import factory
import numpy as np
import pytest

from flythrough.animation.camera import sampled_poses, shot_poses
from flythrough.animation.views import sample_positions
from flythrough.errors import CameraError, SpecError
from flythrough.spec import parse_spec

SOURCE = Path("/tmp/flythrough-test/sampler.toml")


def _shot(path: dict, *, up=(0.0, 1.0, 0.0), output: dict | None = None):
    """Views of the shapes round one target at 10 fps: the sampler fields in ``path``."""
    return factory.shot({"target": [0.5, 0.4, -0.2], **path}, up=up, output={"fps": 10.0, **(output or {})},
                        source=SOURCE)


@pytest.mark.parametrize("up", [(0.0, 1.0, 0.0), (0.0, 0.0, 1.0)])
def test_sphere_views_sit_at_the_radius_on_an_equal_area_lattice(up):
    shot = _shot({"sampler": "sphere", "count": 200, "radius": 3.0}, up=up)
    poses = shot_poses(shot)
    target = np.array([0.5, 0.4, -0.2])
    offset = poses.position - target
    np.testing.assert_allclose(np.linalg.norm(offset, axis=1), 3.0, rtol=1e-12)
    heights = np.sort(offset @ np.asarray(up) / 3.0)
    np.testing.assert_allclose(heights, np.sort(1 - (2 * np.arange(200) + 1) / 200), atol=1e-12)  # equal bands
    assert np.linalg.norm(offset.mean(axis=0)) < 0.05  # balanced all round
    directions = offset / 3.0
    closest = np.sort(directions @ directions.T, axis=1)[:, -2]  # nearest other view
    assert np.degrees(np.arccos(closest.max())) > 8.0  # no two views bunch together (spacing ~ 14.4° for 200)
    assert (len(poses), poses.time[-1]) == (200, pytest.approx(19.9))
    assert shot.output.frames == 200


def test_hemisphere_radius_range_and_seed():
    path = {"sampler": "sphere", "count": 50, "radius": [2.0, 4.0], "hemisphere": True, "seed": 7}
    a = shot_poses(_shot(path))
    b = shot_poses(_shot(path))
    c = shot_poses(_shot({**path, "seed": 8}))
    np.testing.assert_array_equal(a.camera_to_world, b.camera_to_world)  # the same seed, the same views
    assert not np.allclose(a.position, c.position)
    offset = a.position - [0.5, 0.4, -0.2]
    distance = np.linalg.norm(offset, axis=1)
    assert (distance >= 2.0).all() and (distance <= 4.0).all() and np.ptp(distance) > 1.0
    assert (offset[:, 1] > 0).all()  # above the target only


def test_every_view_looks_at_the_target_and_stays_level():
    poses = shot_poses(_shot({"sampler": "random", "count": 64, "box": [[-4, 0.5, -4], [4, 3, 4]], "seed": 1}))
    target = np.array([0.5, 0.4, -0.2])
    rotation = poses.camera_to_world[:, :3, :3]
    np.testing.assert_allclose(rotation.transpose(0, 2, 1) @ rotation, np.tile(np.eye(3), (64, 1, 1)), atol=1e-12)
    view = target - poses.position
    np.testing.assert_allclose(-rotation[:, :, 2], view / np.linalg.norm(view, axis=1, keepdims=True), atol=1e-12)
    np.testing.assert_allclose(rotation[:, 1, 0], 0.0, atol=1e-12)  # right is level (no y component)
    assert (rotation[:, 1, 1] > 0).all()  # and the camera's up points up
    assert (poses.position >= [-4, 0.5, -4]).all() and (poses.position <= [4, 3, 4]).all()
    np.testing.assert_array_equal(poses.look_at, np.tile(target, (64, 1)))


def test_random_box_is_uniform():
    points = sample_positions("random", 20000, target=np.zeros(3), up=np.array([0, 1, 0.0]), seed=2,
                              box=np.array([[0.0, 0.0, 0.0], [1.0, 2.0, 4.0]]))
    np.testing.assert_allclose(points.mean(axis=0), [0.5, 1.0, 2.0], rtol=0.02)
    np.testing.assert_allclose(points.std(axis=0), np.array([1, 2, 4]) / np.sqrt(12), rtol=0.02)


def test_the_filter_redraws_until_enough_views_are_kept():
    def keep(points: np.ndarray) -> np.ndarray:  # stand-in for the clearance check: stay out of a ball
        return np.linalg.norm(points - [2.0, 0.0, 0.0], axis=1) > 1.5

    box = np.array([[-3.0, -3.0, -3.0], [3.0, 3.0, 3.0]])
    points = sample_positions("random", 300, target=np.zeros(3), up=np.array([0, 1, 0.0]), box=box, keep=keep)
    assert len(points) == 300 and keep(points).all()
    sphere = sample_positions("sphere", 40, target=np.zeros(3), up=np.array([0, 1, 0.0]), radius=(2.0, 2.0),
                              keep=keep)
    assert len(sphere) == 40 and keep(sphere).all()
    with pytest.raises(CameraError, match="only 0 of 5 views keep their clearance"):
        sample_positions("random", 5, target=np.zeros(3), up=np.array([0, 1, 0.0]), box=box,
                         keep=lambda p: np.zeros(len(p), dtype=bool))
    shot = _shot({"sampler": "sphere", "count": 30, "radius": 3.0})
    assert keep(sampled_poses(shot, keep=keep).position).all()


@pytest.mark.parametrize("path, message", [
    ({"sampler": "sphere", "count": 5}, "path.radius: missing"),
    ({"sampler": "random", "count": 5}, "path.box: missing"),
    ({"sampler": "sphere", "radius": 2.0}, "path.count: missing"),
    ({"sampler": "sphere", "count": 5, "radius": [3.0, 2.0]}, "path.radius: expected a radius > 0 or a range"),
    ({"sampler": "random", "count": 5, "box": [[0, 0, 0], [1, 0, 1]]}, "path.box: expected min < max"),
    ({"sampler": "random", "count": 5, "box": [[0, 0, 0], [1, 1, 1]], "radius": 2.0}, "path.radius: only applies"),
    ({"sampler": "sphere", "count": 5, "radius": 2.0, "position": {"keys": [[0, 0, 0], [1, 0, 0]]}},
     "path.position: a sampler shot has no position keys"),
    ({"count": 5, "position": {"keys": [[0, 0, 0], [1, 0, 0]]}}, "path.count: only applies with sampler"),
    ({"sampler": "cube", "count": 5}, "path.sampler"),
])
def test_sampler_spec_errors_name_the_field(path, message):
    with pytest.raises(SpecError, match=message.replace("[", r"\[")):
        _shot(path, output={"duration": 1.0} if "sampler" not in path else None)


def test_sampler_needs_a_target_and_owns_the_frame_count():
    with pytest.raises(SpecError, match=r"path.target: sampler = 'sphere' needs the target"):
        parse_spec({"scene": {"builtin": "shapes"}, "path": {"sampler": "sphere", "count": 3, "radius": 1.0}},
                   source=SOURCE)
    with pytest.raises(SpecError, match=r"output.frames: a sampler shot has path.count = 3 frames"):
        _shot({"sampler": "sphere", "count": 3, "radius": 1.0}, output={"frames": 10})
    with pytest.raises(SpecError, match=r"path.position: missing \(a required field; or give a sampler\)"):
        parse_spec({"scene": {"builtin": "shapes"}, "output": {"duration": 1.0}, "path": {}}, source=SOURCE)


def _ball_spec(tmp_path: Path, clearance: float) -> Path:
    import trimesh

    trimesh.creation.icosphere(subdivisions=4, radius=1.0).export(tmp_path / "ball.ply")
    return factory.write_spec(tmp_path, f'[scene]\nmesh = "ball.ply"\n[camera]\nclearance = {clearance}\n'
                              '[output]\nfps = 10\n[path]\nsampler = "random"\ncount = 40\nseed = 4\n'
                              'box = [[-2, -2, -2], [2, 2, 2]]\ntarget = [0, 0, 0]\n', name="views.toml")


def test_random_views_keep_the_clearance_from_the_scene(tmp_path: Path):
    from flythrough.run.pipeline import produce
    from flythrough.spec import load_spec

    shot = load_spec(_ball_spec(tmp_path, 0.5))
    poses = produce(shot).poses
    distance = np.linalg.norm(poses.position, axis=1)  # from the ball's centre: the surface is at ~1
    assert len(poses) == 40 and distance.min() >= 1.5 - 1e-3
    # Without a clearance the same draws include views inside the ball: validate refuses them (collisions error).
    unfiltered = load_spec(_ball_spec(tmp_path, 0.0))
    assert (np.linalg.norm(shot_poses(unfiltered).position, axis=1) < 1.0).any()


def test_validate_reports_views_inside_the_scene(tmp_path: Path, capsys):
    from flythrough.cli import main

    assert main(["validate", str(_ball_spec(tmp_path, 0.5))]) == 0
    out = capsys.readouterr().out
    assert "40 from sampler 'random' (seed 4)" in out and "clearance  min" in out
    assert main(["validate", str(_ball_spec(tmp_path, 0.0))]) == 2
    assert "is inside mesh" in capsys.readouterr().err


def test_the_editor_refuses_a_sampler_shot(tmp_path: Path):
    from flythrough.edit.session import EditSession
    from flythrough.errors import InputError

    spec = tmp_path / "views.toml"
    spec.write_text('[scene]\nbuiltin = "shapes"\n[path]\nsampler = "sphere"\ncount = 4\nradius = 3.0\n'
                    'target = [0, 0, 0]\n')
    with pytest.raises(InputError, match=r"a sampler shot .* has views, not keys to edit"):
        EditSession.from_spec(spec)

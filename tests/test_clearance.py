"""The sampler's clearance filter (flythrough.checks.clearance): it keeps the views the collider it is handed (the
pipeline's, of the scene and the objects standing in it) finds far enough from every surface, and reads no file."""

from __future__ import annotations

from pathlib import Path

import factory
import numpy as np
import pytest
import trimesh

from flythrough.checks.clearance import clearance_filter
from flythrough.checks.collide import Collider
from flythrough.checks.geometry import geometry_of
from flythrough.checks.moving import MovingObject
from flythrough.run.pipeline import produce
from flythrough.spec import load_spec

EYE = np.eye(4)
VIEWS = {"sampler": "random", "count": 30, "seed": 2, "box": [[-3, -3, -3], [3, 3, 3]], "target": [0, 0, 0]}


def _ball(radius: float = 1.0, at=(0.0, 0.0, 0.0)) -> trimesh.Trimesh:
    ball = trimesh.creation.icosphere(subdivisions=4, radius=radius)
    ball.apply_translation(at)
    return ball


def test_the_filter_asks_the_collider_it_is_given():
    shot = factory.shot(VIEWS, camera={"clearance": 0.5}, output={"fps": 10.0})
    collider = Collider(geometry_of([("ball", _ball(), EYE)]))  # not the shot's scene ('shapes'): this one
    keep = clearance_filter(shot, collider)
    points = np.random.default_rng(0).uniform(-3, 3, (2000, 3))
    radius = np.linalg.norm(points, axis=1)
    kept = keep(points)
    away = np.abs(radius - 1.5) > 0.01  # clear of the icosphere's polygon error around the threshold
    np.testing.assert_array_equal(kept[away], radius[away] >= 1.5)
    assert clearance_filter(factory.shot(VIEWS, output={"fps": 10.0}), collider) is None  # no clearance asked
    assert clearance_filter(factory.shot(camera={"clearance": 0.5}), collider) is None  # a path, not views


def test_an_object_standing_in_a_sampler_shot_is_kept_clear_of():
    shot = factory.shot(VIEWS, camera={"clearance": 0.5}, output={"fps": 10.0})
    empty = Collider(geometry_of([]))
    moved = np.repeat(np.eye(4)[None], 30, axis=0)
    moved[:, :3, 3] = [2.0, 0.0, 0.0]
    item = MovingObject("ball", geometry_of([("ball", _ball(), EYE)]), moved)
    keep = clearance_filter(shot, empty, [item])
    points = np.random.default_rng(1).uniform(-3, 3, (2000, 3))
    gap = np.linalg.norm(points - [2.0, 0.0, 0.0], axis=1)
    away = np.abs(gap - 1.5) > 0.01
    np.testing.assert_array_equal(keep(points)[away], gap[away] >= 1.5)


def test_the_pipeline_hands_the_filter_its_collider_and_the_objects(tmp_path: Path):
    _ball(at=(0.0, 0.0, 0.0)).export(tmp_path / "ball.ply")
    _ball(radius=0.5).export(tmp_path / "prop.ply")
    spec = factory.write_spec(tmp_path, factory.spec_dict(
        VIEWS, scene={"mesh": "ball.ply"}, camera={"clearance": 0.4}, output={"fps": 10.0, "width": 32, "height": 24},
        objects=[{"name": "prop", "mesh": "prop.ply", "position": {"keys": [[2.0, 0.0, 0.0]]}}]))
    production = produce(load_spec(spec))
    position = production.poses.position
    assert len(position) == 30
    assert np.linalg.norm(position, axis=1).min() >= 1.4 - 1e-3  # the ball of the scene file
    assert np.linalg.norm(position - [2.0, 0.0, 0.0], axis=1).min() >= 0.9 - 1e-3  # the prop standing in it
    check = production.check
    assert not check.errors and check.min_clearance >= 0.4 - 1e-3
    assert check.min_object in (None, "prop")


def test_a_view_inside_an_object_standing_in_the_scene_is_a_collision(tmp_path: Path):
    _ball(radius=0.5).export(tmp_path / "prop.ply")
    spec = factory.write_spec(tmp_path, factory.spec_dict(
        {"sampler": "sphere", "count": 6, "radius": 0.2, "target": [0.0, 3.0, 0.0]}, scene={"builtin": "shapes"},
        output={"fps": 10.0, "width": 32, "height": 24},
        objects=[{"name": "prop", "mesh": "prop.ply", "position": {"keys": [[0.0, 3.0, 0.0]]}}]))
    check = produce(load_spec(spec)).check
    assert len(check.errors) == 6 and check.errors[0].endswith("is inside object 'prop'")
    assert {(c.kind, c.object) for c in check.collisions} == {("inside", "prop")}
    assert check.min_clearance == pytest.approx(0.3, abs=0.01) and check.min_object == "prop"

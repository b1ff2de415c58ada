"""Moving objects in the scene checks (flythrough.checks.moving, flythrough.checks.sampling, the pipeline's hand-over)
on analytic scenes: a box that drives at a known speed across the camera's path, whose collision times are known
in closed form; a camera that passes the same point at another time; a car through a pillar."""

from __future__ import annotations

import json
from pathlib import Path

import factory
import numpy as np
import pytest
import trimesh
from render_helpers import with_gl

from flythrough.checks.geometry import geometry_of
from flythrough.checks.moving import MovingObject, scene_contacts, to_local
from flythrough.checks.sampling import MAX_SUBSTEPS, fine_times
from flythrough.checks.scene_checks import check_shot
from flythrough.cli import main
from flythrough.run.pipeline import produce
from flythrough.spec import load_spec

EYE = np.eye(4)
#: The box that drives: 4 long (x), 1 high, 1 deep (z), centred on its origin.
SIZE = (4.0, 1.0, 1.0)
SPEED = 2.0  # units per second along +x
DURATION, FPS = 8.0, 10.125  # 81 frames 0.1 s apart (an open path's last frame shows its end)
STEP = 0.1


def _far_away() -> object:
    """A static scene of one small box far from everything (the static checks find nothing)."""
    return geometry_of([("far box", trimesh.creation.box((0.5, 0.5, 0.5)), _translation((50.0, 0.0, 0.0)))])


def _translation(offset) -> np.ndarray:
    matrix = np.eye(4)
    matrix[:3, 3] = offset
    return matrix


def _driving(shot, start_x: float, name: str = "box") -> MovingObject:
    """The box driving along +x at SPEED from x = start_x, at every time the checks may sample."""
    times = fine_times(shot)
    transform = np.repeat(np.eye(4)[None], len(times), axis=0)
    transform[:, 0, 3] = start_x + SPEED * times
    return MovingObject(name=name, geometry=geometry_of([("body", trimesh.creation.box(SIZE), EYE)]),
                        transform=transform)


def _camera_along_z(start_z: float, **sections) -> object:
    """The camera at x = 0, y = 0 moving along +z at 1 unit/s from z = start_z, for DURATION seconds."""
    keys = [[0.0, 0.0, start_z], [0.0, 0.0, start_z + DURATION]]
    return factory.shot({"position": {"kind": "linear", "keys": keys}, "look": "ahead", **sections},
                        output={"duration": DURATION, "fps": FPS})


def test_a_camera_crossing_a_moving_box_collides_at_the_closed_form_times():
    # camera z = -4.03 + t: inside the box's depth |z| < 0.5 for t in (3.53, 4.53);
    # box x = -8 + 2t: over the camera (|x| < 2) for t in (3, 5), so the camera enters and leaves by the z faces
    shot = _camera_along_z(-4.03)
    box = _driving(shot, -8.0)
    check = check_shot(shot, _far_away(), objects=[box])
    step = STEP / check.substeps
    assert [(c.kind, c.object, c.mesh) for c in check.collisions] == [
        ("crossing", "box", "body"), ("inside", "box", "body"), ("crossing", "box", "body")]
    entry, inside, leave = check.collisions
    error = max(abs(entry.start_time - 3.53), abs(leave.start_time - 4.53))
    assert error < 1e-6  # the chords of the relative path (a line here) meet the faces, to Embree's float32
    assert inside.start_time == pytest.approx(3.53, abs=step) and inside.end_time == pytest.approx(4.53, abs=step)
    assert (inside.start_frame, inside.end_frame) == (round(inside.start_time / STEP), round(inside.end_time / STEP))
    assert check.errors[1].startswith("camera inside object 'box' from t = 3.60 s to 4.50 s (frames 36-45, from "
                                      "position keys 0 and 1)")
    z = -4.03 + STEP * np.arange(36, 46)  # inside, the nearest faces are the box's z faces
    np.testing.assert_allclose(check.frame_clearance[36:46], 0.5 - np.abs(z), atol=1e-9)
    assert check.min_object == "box"


def test_the_same_point_at_another_time_is_no_collision():
    # the camera passes (0, 0, 0) at t = 4; the box covers that point for t in [0, 2] (x = -2 + 2t, |x| < 2)
    shot = _camera_along_z(-4.03)
    early = _driving(shot, -2.0)
    at_origin = to_local(early.transform, np.zeros((len(early.transform), 3)))
    assert (np.abs(at_origin) <= np.array(SIZE) / 2).all(axis=1).any()  # the box did cover the point
    check = check_shot(shot, _far_away(), objects=[early])
    assert not check.collisions and not check.errors
    # at t = 4, when the camera is at the origin, the box spans x in [4, 8]: 4 away
    assert check.frame_clearance[40] == pytest.approx(4.0, abs=1e-9)
    assert check.min_object is None or check.min_clearance > 1.0


def test_clearance_to_a_moving_object_counts_per_frame_and_sets_the_near_plane():
    # a still camera 3 above the box's path: the box's top face (y = 0.5) passes 2.5 under it at t = 4
    shot = factory.shot({"position": {"kind": "linear", "keys": [[0.0, 3.0, 0.0], [0.0, 3.0, 0.0 + 1e-9]]},
                         "target": [0.0, 0.0, 0.0]}, output={"duration": DURATION, "fps": FPS})
    box = _driving(shot, -8.0)
    check = check_shot(shot, _far_away(), objects=[box])
    x = -8.0 + SPEED * np.arange(81) * STEP  # the box's centre at each frame; its top's nearest point to (0, 3, 0)
    gap = np.hypot(np.maximum(np.abs(x) - 2.0, 0.0), 2.5)
    np.testing.assert_allclose(check.frame_clearance, np.minimum(gap, check.frame_clearance), atol=1e-9)
    np.testing.assert_allclose(check.frame_clearance[20:61], gap[20:61], atol=1e-9)  # nearer than the far box
    assert check.min_clearance == pytest.approx(2.5) and check.min_object == "box" and check.min_mesh == "body"
    assert (check.near < check.frame_clearance).all()
    without = check_shot(shot, _far_away())
    assert (without.near[30:51] > check.near[30:51]).all()  # the box lets the near plane come no closer


def test_the_sub_steps_follow_the_camera_in_the_objects_frame():
    # a still camera and a box that turns about it: in the box's frame the camera runs round a circle
    shot = factory.shot({"position": {"kind": "linear", "keys": [[3.0, 0.0, 0.0], [3.0, 0.0, 1e-9]]},
                         "target": [0.0, 0.0, 0.0]}, output={"duration": 2.0, "fps": 4.0})
    times = fine_times(shot)
    angle = times * np.pi / 2  # a quarter turn a second: 22.5 degrees a frame
    spin = np.repeat(np.eye(4)[None], len(times), axis=0)
    spin[:, 0, 0], spin[:, 0, 2], spin[:, 2, 0], spin[:, 2, 2] = np.cos(angle), np.sin(angle), -np.sin(angle), \
        np.cos(angle)
    turning = MovingObject("wheel", geometry_of([("rim", trimesh.creation.box((1.0, 1.0, 1.0)), EYE)]), spin)
    alone = check_shot(shot, _far_away())
    check = check_shot(shot, _far_away(), objects=[turning])
    assert alone.substeps == 1 and check.substeps > 1
    # the chord of 22.5 / m degrees of a circle of radius 3 stays within 1 % of the frame's chord
    m, half = check.substeps, np.radians(22.5) / 2
    sagitta = 3.0 * (1 - np.cos(half / m))
    assert sagitta <= 0.01 * 2 * 3.0 * np.sin(half) and 3.0 * (1 - np.cos(half / (m / 2))) > 0.01 * 6 * np.sin(half)


def _street(folder: Path) -> Path:
    """A street file: a ground quad at y = 0 and a pillar 1 x 3 x 1 at the origin; a car box file, 2 long, 1 high
    and 1.4 wide, its origin at the middle of its underside (it stands on the ground)."""
    ground = trimesh.Trimesh([[-20, 0, -20], [20, 0, -20], [20, 0, 20], [-20, 0, 20]], [[0, 2, 1], [0, 3, 2]])
    pillar = trimesh.creation.box((1.0, 3.0, 1.0))
    pillar.apply_translation((0.0, 1.5, 0.0))
    scene = trimesh.Scene()
    scene.add_geometry(ground, node_name="ground", geom_name="ground")
    scene.add_geometry(pillar, node_name="pillar", geom_name="pillar")
    scene.export(folder / "street.glb")
    car = trimesh.creation.box((2.0, 1.0, 1.4))
    car.apply_translation((0.0, 0.5, 0.0))
    car.export(folder / "car.ply")
    return folder / "street.glb"


def _street_spec(folder: Path, camera_keys, *, car_z: float = 0.0, **path) -> Path:
    _street(folder)
    return factory.write_spec(folder, factory.spec_dict(
        {"position": {"kind": "linear", "keys": camera_keys}, "target": "object:car", **path},
        scene={"mesh": "street.glb"}, output={"duration": 6.0, "fps": 61 / 6, "width": 32, "height": 24},
        objects=[{"name": "car", "mesh": "car.ply",
                  "position": {"kind": "linear", "keys": [[-6.0, 0.0, car_z], [6.0, 0.0, car_z]]}}]))


@with_gl
def test_a_car_through_a_pillar_is_a_warning_naming_both(tmp_path: Path, capsys):
    # the car x = -6 + 2t overlaps the pillar (|x| < 1.5) for t in (2.25, 3.75); its underside stands on the ground
    spec = _street_spec(tmp_path, [[0.0, 6.0, 12.0], [2.0, 6.0, 12.0]])
    check = produce(load_spec(spec)).check
    assert [(hit.object, hit.mesh) for hit in check.intersections] == [("car", "pillar")]  # not the ground
    hit = check.intersections[0]
    step = 0.1 / check.substeps
    assert hit.start_time == pytest.approx(2.25, abs=step) and hit.end_time == pytest.approx(3.75, abs=step)
    assert not check.errors and not check.collisions
    assert check.warnings == ("object 'car' passes through mesh 'pillar' from t = 2.30 s to 3.70 s (frames 23-37)",)
    assert main(["validate", str(spec), "--json"]) == 0  # a warning: the camera's path is fine
    summary = json.loads(capsys.readouterr().out)
    assert summary["intersections"][0]["object"] == "car" and summary["intersections"][0]["mesh"] == "pillar"
    assert summary["warnings"] == list(check.warnings)
    assert main(["render", str(spec), "-o", str(tmp_path / "out"), "--frames", "0:1"]) == 0  # rendered, warned
    assert f"warning: {check.warnings[0]}" in capsys.readouterr().err
    # beside the pillar (z = 1.4: its side at z = 0.5, the car's at 1.4 - 0.7 = 0.7) it passes nothing
    clear = _street_spec(tmp_path, [[0.0, 6.0, 12.0], [2.0, 6.0, 12.0]], car_z=1.4)
    assert not produce(load_spec(clear)).check.intersections


def test_validate_and_render_refuse_a_camera_through_the_moving_car(tmp_path: Path, capsys):
    # the camera walks into the car's lane at x = 4.05, 0.5 up, while the car (x = -6 + 2t) drives past
    spec = _street_spec(tmp_path, [[4.05, 0.5, 3.03], [4.05, 0.5, 0.03]])
    assert main(["validate", str(spec), "--json"]) == 2
    summary = json.loads(capsys.readouterr().out)
    moving = [c for c in summary["collisions"] if c["object"] == "car"]
    assert {c["kind"] for c in moving} == {"crossing", "inside"} and all(c["mesh"] for c in moving)
    inside = next(c for c in moving if c["kind"] == "inside")
    # z = 3.03 - t/2 enters the car's width |z| < 0.7 at t = 4.66, when it spans x in [2.32, 4.32]; its back
    # (x = -7 + 2t) passes the camera at t = 5.525
    assert inside["start_time"] == pytest.approx(4.66, abs=0.1) and inside["end_time"] == pytest.approx(5.525, abs=0.1)
    entry = next(c for c in moving if c["kind"] == "crossing")
    assert entry["start_time"] == pytest.approx(4.66, abs=1e-6)
    assert any(e.startswith("camera inside object 'car' from t = ") for e in summary["errors"])
    assert main(["render", str(spec), "-o", str(tmp_path / "out")]) == 2  # refused before any frame
    assert "not rendered" in capsys.readouterr().err and not (tmp_path / "out").exists()
    allowed = _street_spec(tmp_path, [[4.05, 0.5, 3.03], [4.05, 0.5, 0.03]], collisions="allow")
    assert main(["validate", str(allowed)]) == 0


def test_contact_is_not_a_pass_through_and_the_broad_phase_keeps_only_near_samples():
    ground = trimesh.Trimesh([[-9, 0, -9], [9, 0, -9], [9, 0, 9], [-9, 0, 9]], [[0, 2, 1], [0, 3, 2]])
    wheel = trimesh.creation.cylinder(radius=0.3, height=0.2, sections=16)  # its axis along z: a rim on y = 0
    wheel.apply_translation((0.0, 0.3, 0.0))
    static = geometry_of([("ground", ground, EYE), ("kerb", trimesh.creation.box((0.4, 0.2, 9.0)),
                                                                    _translation((3.0, 0.05, 0.0)))])
    from flythrough.checks.collide import Collider

    rolling = np.repeat(np.eye(4)[None], 61, axis=0)
    rolling[:, 0, 3] = np.linspace(-3.0, 6.0, 61)  # over the kerb between x = 2.5 and 3.5 (its half width + radius)
    item = MovingObject("wheel", geometry_of([("tyre", wheel, EYE)]), rolling)
    found = scene_contacts(Collider(static), item, rolling)
    assert set(found) == {"kerb"}
    x = rolling[:, 0, 3]
    np.testing.assert_array_equal(np.flatnonzero(found["kerb"]), np.flatnonzero(np.abs(x - 3.0) < 0.5))
    # the wheel 1 mm into the ground passes through it
    sunk = rolling.copy()
    sunk[:, 1, 3] = -1e-3
    assert scene_contacts(Collider(static), item, sunk)["ground"].all()


def test_the_pipeline_hands_the_checks_the_objects_transforms_at_every_fine_time(tmp_path: Path):
    spec = _street_spec(tmp_path, [[0.0, 6.0, 12.0], [2.0, 6.0, 12.0]], car_z=1.4)
    production = produce(load_spec(spec))
    shot, check = production.shot, production.check
    times = fine_times(shot)
    assert len(times) == (shot.output.frames - 1) * MAX_SUBSTEPS + 1
    # the production's frames and the checks' samples agree: the car's frame transforms are every 64th
    np.testing.assert_allclose(production.objects["car"][:, 0, 3], -6.0 + 2.0 * times[::MAX_SUBSTEPS], atol=1e-9)
    np.testing.assert_array_equal(production.clearance, check.frame_clearance)

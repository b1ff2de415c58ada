"""Animated objects on the shared rig, and the camera that looks at or follows them (no OpenGL)."""

from __future__ import annotations

import factory
import numpy as np
import pytest

from flythrough.animation.camera import shot_poses, shot_times
from flythrough.animation.objects import axis_turn, object_motions, object_transforms
from flythrough.animation.rig import Rig
from flythrough.curves import make_curve
from flythrough.errors import CameraError, SpecError

CAMERA = {"target": [0.0, 0.0, 0.0], "position": {"keys": [[0.0, 6.0, 12.0], [3.0, 6.0, 12.0]]}}


def shot(objects: list[dict], *, path: dict | None = None, duration: float = 2.0, fps: float = 10.0):
    """These objects in the shapes scene, filmed from CAMERA unless ``path`` says otherwise."""
    return factory.shot(path or CAMERA, output={"duration": duration, "fps": fps}, objects=objects)


def test_object_on_linear_keys_at_constant_timing_is_at_the_interpolated_point():
    keys = [[0.0, 0.0, 0.0], [4.0, 0.0, 0.0], [4.0, 0.0, 3.0]]  # length 7: the corner is passed at 4/7
    s = shot([{"name": "box", "timing": "constant", "position": {"kind": "linear", "keys": keys}}])
    time = shot_times(s)
    distance = 7.0 * time / s.output.duration
    expected = np.where(distance[:, None] <= 4.0, np.outer(distance, [1, 0, 0]),
                        np.array([4.0, 0.0, 0.0]) + np.outer(distance - 4.0, [0, 0, 1]))
    transform = object_transforms(s, time)["box"]
    np.testing.assert_allclose(transform[:, :3, 3], expected, atol=1e-12)
    np.testing.assert_allclose(transform[:, :3, :3], np.broadcast_to(np.eye(3), (len(time), 3, 3)), atol=0)


@pytest.mark.parametrize("axis", ["+z", "+x", "-z"])
def test_look_ahead_points_the_forward_axis_along_the_tangent(axis):
    keys = [[0.0, 0.0, 0.0], [3.0, 0.5, 1.0], [5.0, 0.0, 4.0], [4.0, 1.0, 8.0]]
    s = shot([{"name": "car", "look": "ahead", "forward_axis": axis, "timing": "ease-in-out",
               "position": {"keys": keys}}])
    time = shot_times(s)
    u = Rig(s.objects[0], duration=s.output.duration).parameters("position", time)
    tangent = make_curve(keys, "catmull-rom").derivative(u)
    tangent /= np.linalg.norm(tangent, axis=1)[:, None]
    local = {"+z": [0, 0, 1], "+x": [1, 0, 0], "-z": [0, 0, -1]}[axis]
    linear = object_transforms(s, time)["car"][:, :3, :3]
    np.testing.assert_allclose(linear @ np.asarray(local, dtype=float), tangent, atol=1e-9)
    np.testing.assert_allclose(np.einsum("nji,njk->nik", linear, linear), np.broadcast_to(np.eye(3), linear.shape),
                               atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(linear), 1.0, atol=1e-12)
    level = linear @ np.cross([0, 1, 0], local)  # the model's right stays horizontal
    np.testing.assert_allclose(level[:, 1], 0.0, atol=1e-12)


def test_axis_turn_takes_each_axis_to_z_and_keeps_a_right_handed_frame():
    for axis, vector in {"+x": [1, 0, 0], "-x": [-1, 0, 0], "+y": [0, 1, 0], "-y": [0, -1, 0],
                         "+z": [0, 0, 1], "-z": [0, 0, -1]}.items():
        turn = axis_turn(axis)
        np.testing.assert_allclose(turn @ vector, [0, 0, 1], atol=1e-15)
        assert np.linalg.det(turn) == pytest.approx(1.0)


def test_closed_circle_returns_to_its_start_pose():
    angles = np.linspace(0, 2 * np.pi, 8, endpoint=False)
    keys = np.column_stack([3 * np.cos(angles), np.zeros(8), 3 * np.sin(angles)]).tolist()
    s = shot([{"name": "puck", "closed": True, "look": "ahead", "position": {"keys": keys}}], duration=4.0)
    ends = object_transforms(s, np.array([0.0, 4.0]))["puck"]
    np.testing.assert_allclose(ends[1], ends[0], atol=1e-9)
    np.testing.assert_allclose(ends[0][:3, 3], keys[0], atol=1e-12)


def test_forward_keys_aim_the_forward_axis_and_scale_keys_scale_it():
    s = shot([{"name": "arrow", "timing": "constant",
               "position": {"kind": "linear", "keys": [[0, 0, 0], [2, 0, 0]], "times": [0.0, 2.0]},
               "forward": {"keys": [[0, 0, 5], [2, 5, 0]]}, "scale": {"kind": "linear", "keys": [1.0, [2, 3, 4]]}}])
    transform = object_transforms(s, np.array([0.0, 1.0, 2.0]))["arrow"]
    np.testing.assert_allclose(transform[0, :3, 2], [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(transform[2, :3, 2] / 4.0, [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(transform[:, :3, :3], axis=1), [[1, 1, 1], [1.5, 2, 2.5], [2, 3, 4]],
                               atol=1e-12)


def test_rest_orientation_is_composed_after_the_animation():
    s = shot([{"name": "car", "look": "ahead", "forward_axis": "+x",
               "position": {"kind": "linear", "keys": [[0, 0, 0], [0, 0, -4]]}}])
    rest = np.eye(4)
    rest[:3, :3] = [[0, 0, 1], [0, 1, 0], [-1, 0, 0]]  # the file turns the model: its +z now faces +x
    rest[:3, 3] = [9, 9, 9]  # the rest translation is replaced by the keys
    transform = object_transforms(s, np.array([1.0]), rest={"car": rest})["car"][0]
    np.testing.assert_allclose(transform[:3, 3], [0, 0, -2], atol=1e-12)
    np.testing.assert_allclose(transform[:3, :3] @ rest[:3, :3].T @ [1, 0, 0], [0, 0, -1], atol=1e-12)


def test_hold_keeps_the_object_still_while_it_turns_to_its_forward_keys():
    keys = [[0, 0, 0], [2, 0, 0], [2, 0, 0], [2, 0, 3]]
    s = shot([{"name": "dog", "position": {"keys": keys, "times": [0.0, 0.5, 1.5, 2.0]},
               "forward": {"kind": "linear", "keys": [[5, 0, 0], [5, 0, 0], [2, 0, 5], [2, 0, 6]]}}])
    motion = object_motions(s, np.linspace(0.5, 1.5, 21))["dog"]
    assert np.abs(motion.position - [2, 0, 0]).max() <= 1e-12
    heading = np.degrees(np.arctan2(motion.frame[:, 0, 2], motion.frame[:, 2, 2]))
    assert heading[0] == pytest.approx(90.0) and heading[-1] == pytest.approx(0.0, abs=1e-9)
    assert np.all(np.diff(heading) < 0)


def test_camera_target_object_keeps_its_origin_at_the_image_centre():
    s = shot([{"name": "ball", "position": {"keys": [[-3, 0.5, 0], [0, 1.5, -2], [3, 0.5, 1]]}}],
             path={"target": "object:ball", "position": {"keys": [[0, 4, 8], [4, 3, 6]]}})
    poses = shot_poses(s)
    origin = object_transforms(s, poses.time)["ball"][:, :, 3]
    camera = np.linalg.inv(poses.camera_to_world)
    seen = np.einsum("nij,nj->ni", camera, origin)[:, :3]
    np.testing.assert_allclose(seen[:, :2] / -seen[:, 2:], 0.0, atol=1e-12)
    np.testing.assert_allclose(poses.look_at, origin[:, :3], atol=1e-12)


@pytest.mark.parametrize("rotation", [True, False])
def test_follow_camera_rides_in_the_objects_frame(rotation):
    s = shot([{"name": "car", "look": "ahead", "position": {"keys": [[0, 0, 0], [4, 0, -2], [6, 0, -6]]}}],
             path={"follow": "car", "follow_rotation": rotation, "target": "object:car",
                   "position": {"keys": [[0.0, 2.0, -5.0]]}})
    poses = shot_poses(s)
    motion = object_motions(s, poses.time)["car"]
    offset = motion.frame @ [0.0, 2.0, -5.0] if rotation else np.tile([0.0, 2.0, -5.0], (len(poses), 1))
    np.testing.assert_allclose(poses.position, motion.position + offset, atol=1e-12)


def test_look_at_relative_to_an_object_moves_with_it():
    s = shot([{"name": "car", "look": "ahead", "position": {"kind": "linear", "keys": [[0, 0, 0], [0, 0, -4]]}}],
             path={"position": {"keys": [[5, 3, 0], [5, 3, -4]]},
                   "look_at": {"keys": [[0, 1, 2]], "relative_to": "car"}})
    poses = shot_poses(s)
    # The car drives along -z: its frame's z (forward) is world -z, so [0, 1, 2] is 1 up and 2 ahead of it.
    car = object_motions(s, poses.time)["car"].position
    np.testing.assert_allclose(poses.look_at, car + np.array([0, 1, -2]), atol=1e-12)


def test_two_objects_on_one_node_are_refused():
    with pytest.raises(SpecError, match=r"objects\[1\]\.node: node 'truck' is already animated by objects\[0\]"):
        shot([{"name": "truck", "position": {"keys": [[0, 0, 0], [1, 0, 0]]}},
              {"name": "other", "node": "truck", "position": {"keys": [[0, 0, 1], [1, 0, 1]]}}])


def test_unknown_object_reference_suggests_a_name():
    with pytest.raises(SpecError, match=r"path.follow: no object named 'cra' \(did you mean 'car'\?\)"):
        shot([{"name": "car", "position": {"keys": [[0, 0, 0], [1, 0, 0]]}}],
             path={"follow": "cra", "position": {"keys": [[0, 1, -3], [0, 1, -4]]}})


def test_object_keys_on_the_camera_are_an_error():
    s = shot([{"name": "crate", "position": {"kind": "linear", "keys": [[0.0, 6.0, 12.0], [3.0, 6.0, 12.0]]}}])
    with pytest.raises(CameraError, match=r"at 0.000 s objects\[0\] \('crate'\) is on the camera"):
        shot_poses(s)


def test_object_key_times_must_end_at_the_duration():
    with pytest.raises(SpecError, match=r"objects\[0\]\.position\.times: expected the last key time to be the "
                                        r"shot's duration 2 s, got 3"):
        shot([{"name": "a", "position": {"keys": [[0, 0, 0], [1, 0, 0]], "times": [0.0, 3.0]}}])


def test_follow_camera_without_a_view_looks_along_the_objects_forward():
    s = shot([{"name": "car", "look": "ahead", "position": {"keys": [[0, 0, 0], [4, 0, -2], [6, 0, -6]]}}],
             path={"follow": "car", "position": {"keys": [[0.0, 1.2, 0.5]]}})  # a bonnet camera
    poses = shot_poses(s)
    forward = object_motions(s, poses.time)["car"].frame[:, :, 2]
    np.testing.assert_allclose(-poses.camera_to_world[:, :3, 2], forward, atol=1e-12)


def test_a_single_position_key_is_a_still_camera():
    """Without follow, one position key is a still camera (issue 26); a still cannot be a loop."""
    still = shot([], path={"target": [0, 0, 0], "position": {"keys": [[0, 1, 5]]}})
    assert still.path.position.keys == [(0.0, 1.0, 5.0)]
    with pytest.raises(SpecError, match=r"path.position.keys: one position key is a still camera, which cannot be a "
                                        r"loop"):
        shot([], path={"closed": True, "target": [0, 0, 0], "position": {"keys": [[0, 1, 5]]}})


def test_an_objects_target_on_its_own_path_names_the_object_and_its_keys():
    s = shot([{"name": "a", "target": [1.0, 0.0, 0.0], "position": {"kind": "linear", "keys": [[0, 0, 0], [2, 0, 0]]}}])
    with pytest.raises(CameraError, match=r"at 1.000 s the target point coincides with the objects\[0\] position "
                                          r"\(between objects\[0\].position.keys\[0\]..keys\[1\]\)"):
        object_motions(s, np.array([0.0, 1.0, 2.0]))


def test_exposure_objects_are_the_transforms_at_each_samples_own_time():
    """Motion blur moves objects per sample: the poses handed to the accumulator are those at the sample times,
    whatever order the sample pattern puts them in (and the frame's own pose for the centre)."""
    from flythrough.animation.exposure import shot_exposure
    from flythrough.animation.objects import exposure_objects

    keys = [[0.0, 0.0, 0.0], [4.0, 0.0, 0.0], [4.0, 0.0, 3.0]]
    s = shot([{"name": "box", "look": "ahead", "position": {"keys": keys}}],
             path={**CAMERA, "target": [2.0, 0.0, 1.0]})
    s = s.model_copy(update={"camera": s.camera.model_copy(update={"shutter": 0.5, "motion_samples": 8})})
    exposure = shot_exposure(s, ssaa=1, draft=False)
    assert exposure.samples == 8 and not np.all(np.diff(exposure.time[3]) > 0)  # not in time order
    samples, centre = exposure_objects(s, exposure.time, shot_times(s))["object:box"]
    assert samples.shape == (len(exposure), 8, 4, 4)
    for frame in (0, 3, len(exposure) - 1):
        for k in range(8):
            alone = object_transforms(s, np.array([exposure.time[frame, k]]))["box"][0]
            np.testing.assert_allclose(samples[frame, k, :3, 3], alone[:3, 3], atol=1e-12)
    np.testing.assert_allclose(centre, object_transforms(s, shot_times(s))["box"], atol=1e-12)

"""Orientation keys: the quaternion spline (hits its keys, unit, C1, shortest arc) and its place in the rig."""

from __future__ import annotations

import math
from pathlib import Path

import factory
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from flythrough.animation.camera import poses_at, shot_poses
from flythrough.animation.orientation import yaw_pitch_roll
from flythrough.animation.rig import Rig
from flythrough.curves.quaternion import QuaternionSpline, conjugate, from_matrix, log, multiply, to_matrix
from flythrough.errors import SpecError
from flythrough.spec import parse_spec

SOURCE = Path("/tmp/flythrough-test/orientation.toml")


def _keys(count: int, seed: int) -> np.ndarray:
    """Random unit quaternions [w, x, y, z] (scipy's), with every other one negated (q and -q: one rotation)."""
    q = Rotation.random(count, random_state=seed).as_quat()[:, [3, 0, 1, 2]]
    q[1::2] *= -1
    return q


def _body_rate(spline: QuaternionSpline, u: float, h: float) -> np.ndarray:
    """Body angular velocity (rad per unit u) at u from one side (h > 0 after, h < 0 before), second order:
    (4 L(h) - L(2h)) / h with L(x) = log(q(u)^-1 q(u + x)), the rotation vector being 2 log."""
    here = conjugate(spline(u % 1.0 if h > 0 else (u if u > 0 else 1.0)))
    start = u if h > 0 or u > 0 else 1.0

    def rotation(x: float) -> np.ndarray:
        return 2 * log(multiply(here, spline(start + x)))

    return (4 * rotation(h) - rotation(2 * h)) / (2 * h)


@pytest.mark.parametrize("closed", [False, True])
def test_the_spline_hits_its_keys_stays_unit_and_is_c1(closed: bool):
    keys = _keys(7, seed=3)
    spline = QuaternionSpline(keys, closed=closed, tension=0.2)
    at_keys = spline(spline.key_parameters)
    expected = np.concatenate([keys, keys[:1]]) if closed else keys
    np.testing.assert_allclose(np.abs(np.sum(at_keys * expected, axis=1)), 1.0, atol=1e-12)  # same rotation
    np.testing.assert_allclose(to_matrix(at_keys), to_matrix(expected), atol=1e-12)
    u = np.linspace(0.0, 1.0, 20001)
    q = spline(u)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-14)
    assert np.sum(q[1:] * q[:-1], axis=1).min() > 0.999  # no jump between q and -q anywhere
    h = 1e-5
    for k in spline.key_parameters[1:-1] if not closed else spline.key_parameters[:-1]:
        before, after = _body_rate(spline, k, -h), _body_rate(spline, k, h)
        np.testing.assert_allclose(after, before, rtol=0, atol=1e-6 * np.linalg.norm(after))


def test_flipped_neighbours_take_the_shorter_arc():
    """Keys 170 degrees apart about y: given as q and -q the spline still turns 170 degrees, never 190."""
    a = np.array([1.0, 0.0, 0.0, 0.0])
    b = np.array([math.cos(math.radians(85)), 0.0, math.sin(math.radians(85)), 0.0])
    for second in (b, -b):
        spline = QuaternionSpline([a, second])
        angle = 2 * np.degrees(np.linalg.norm(log(multiply(conjugate(a), spline(np.linspace(0, 1, 1001)))), axis=1))
        assert angle.max() == pytest.approx(170.0, abs=1e-9)
        np.testing.assert_allclose(np.abs(spline(np.linspace(0, 1, 11)) @ b), np.abs(QuaternionSpline([a, b])(
            np.linspace(0, 1, 11)) @ b), atol=1e-12)


def test_from_matrix_inverts_to_matrix():
    keys = _keys(50, seed=4)
    np.testing.assert_allclose(np.abs(np.sum(from_matrix(to_matrix(keys)) * keys, axis=1)), 1.0, atol=1e-12)
    scipy = Rotation.from_quat(keys[:, [1, 2, 3, 0]]).as_matrix()
    np.testing.assert_allclose(to_matrix(keys), scipy, atol=1e-12)


def _shot(orientation: dict, **path: object) -> object:
    """Four position keys with these orientation keys (and path fields), 6 s at 20 fps."""
    return factory.shot({"position": {"keys": [[0, 1, 6], [4, 1.5, 3], [5, 2, -2], [0, 1, -5]]},
                         "orientation": orientation, **path},
                        output={"fps": 20.0, "duration": 6.0, "width": 64, "height": 48}, source=SOURCE)


def test_the_rig_passes_each_orientation_key_with_its_position_key():
    keys = _keys(4, seed=5)
    shot = _shot({"keys": keys.tolist()})
    rig = Rig(shot.path, duration=shot.output.duration)
    lead = rig.lengths["position"]
    key_times = lead.key_lengths / lead.length * shot.output.duration  # constant speed: distance = time
    poses = poses_at(shot, key_times)
    np.testing.assert_allclose(poses.camera_to_world[:, :3, :3], to_matrix(keys), atol=1e-12)
    np.testing.assert_allclose(poses.position, shot.path.position.keys, atol=1e-9)
    # The world angular velocity is continuous at the inner keys (one-sided differences, step h).
    h = 1e-6
    for time in key_times[1:-1]:
        r = poses_at(shot, np.array([time - h, time, time + h])).camera_to_world[:, :3, :3]
        before = Rotation.from_matrix(r[1] @ r[0].T).as_rotvec() / h
        after = Rotation.from_matrix(r[2] @ r[1].T).as_rotvec() / h
        np.testing.assert_allclose(after, before, atol=1e-4 * np.linalg.norm(after))
    frames = shot_poses(shot).camera_to_world[:, :3, :3]
    np.testing.assert_allclose(frames.transpose(0, 2, 1) @ frames, np.broadcast_to(np.eye(3), frames.shape),
                               atol=1e-12)


def test_keys_taken_from_a_look_at_shot_reproduce_it_at_the_keys():
    data = {"scene": {"builtin": "shapes"}, "output": {"fps": 20.0, "duration": 6.0, "width": 64, "height": 48},
            "path": {"position": {"keys": [[0, 1, 6], [4, 1.5, 3], [5, 2, -2], [0, 1, -5]]},
                     "look_at": {"keys": [[0, 1, 0], [1, 1, 0], [2, 1, -1], [0, 0.5, -9]]},
                     "roll": {"keys": [0, 10, 0, -5]}}}
    looking = parse_spec(data, source=SOURCE)
    rig = Rig(looking.path, duration=6.0)
    key_times = rig.lengths["position"].key_lengths / rig.lengths["position"].length * 6.0
    at_keys = poses_at(looking, key_times).camera_to_world[:, :3, :3]
    keyed = _shot({"keys": from_matrix(at_keys).tolist()})
    np.testing.assert_allclose(poses_at(keyed, key_times).camera_to_world[:, :3, :3], at_keys, atol=1e-12)


def test_yaw_pitch_roll_follow_the_stated_convention():
    def camera(yaw: float, pitch: float, roll: float, up=(0, 1, 0)) -> np.ndarray:
        return yaw_pitch_roll(np.array([[yaw, pitch, roll]]), np.array(up, dtype=float))[0]

    np.testing.assert_allclose(-camera(0, 0, 0)[:, 2], [0, 0, -1], atol=1e-15)  # +Y up: looks along -Z
    np.testing.assert_allclose(-camera(90, 0, 0)[:, 2], [-1, 0, 0], atol=1e-15)  # yaw turns left
    np.testing.assert_allclose(-camera(0, 30, 0)[:, 2], [0, 0.5, -math.sqrt(3) / 2], atol=1e-15)  # looks up
    banked = camera(0, 0, 10)
    assert banked[0, 1] > 0 and banked[1, 1] < 1  # the camera's up leans right
    np.testing.assert_allclose(banked[:, 1], [math.sin(math.radians(10)), math.cos(math.radians(10)), 0], atol=1e-15)
    np.testing.assert_allclose(-camera(0, 0, 0, up=(0, 0, 1))[:, 2], [0, 1, 0], atol=1e-15)  # +Z up: along +Y
    # As keys: degrees in the spec give the same poses as the quaternions.
    degrees = [[0, 0, 0], [30, -10, 0], [60, 0, 5], [90, 10, 0]]
    as_angles = shot_poses(_shot({"keys": degrees}))
    as_quaternions = shot_poses(_shot({"keys": from_matrix(yaw_pitch_roll(np.array(degrees, float),
                                                                          np.array([0.0, 1, 0]))).tolist()}))
    np.testing.assert_allclose(as_angles.camera_to_world, as_quaternions.camera_to_world, atol=1e-12)


def test_bad_orientation_keys_name_the_field():
    with pytest.raises(SpecError, match=r"path\.orientation\.keys\[2\]: expected a unit quaternion"):
        _shot({"keys": [[1, 0, 0, 0], [1, 0, 0, 0], [2, 0, 0, 0], [1, 0, 0, 0]]})
    with pytest.raises(SpecError, match=r"path\.orientation\.keys: expected every key as \[w, x, y, z\]"):
        _shot({"keys": [[1, 0, 0, 0], [0, 0, 0], [1, 0, 0, 0], [1, 0, 0, 0]]})
    with pytest.raises(SpecError, match=r"path\.orientation: give one view"):
        _shot({"keys": [[0, 0, 0]]}, target=[0, 0, 0])
    with pytest.raises(SpecError, match=r"path\.orientation\.keys: expected 1 key \(held\) or 4"):
        _shot({"keys": [[0, 0, 0], [10, 0, 0]]})
    with pytest.raises(SpecError, match=r"path\.up: the orientation keys give the camera's up too"):
        _shot({"keys": [[0, 0, 0]]}, up={"keys": [[0, 5, 0]]})


@given(count=st.integers(2, 7), seed=st.integers(0, 10_000), tension=st.floats(-1.0, 1.0), closed=st.booleans())
@settings(max_examples=40)
def test_any_keys_are_hit_unit_and_continuous(count: int, seed: int, tension: float, closed: bool):
    if closed and count < 3:
        count = 3
    keys = _keys(count, seed)
    spline = QuaternionSpline(keys, closed=closed, tension=tension)
    expected = np.concatenate([keys, keys[:1]]) if closed else keys
    np.testing.assert_allclose(to_matrix(spline(spline.key_parameters)), to_matrix(expected), atol=1e-12)
    q = spline(np.linspace(0.0, 1.0, 400 * spline.segments + 1))
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-14)
    assert np.sum(q[1:] * q[:-1], axis=1).min() > 0.99  # the sign never jumps, the rotation never leaps


def test_roll_on_orientation_keys_banks_as_roll_on_look_at_points():
    """A held identity orientation with roll keys equals look-at points straight ahead (-Z) with the same roll."""
    keys = [[0, 1, 6], [4, 1.5, 3], [5, 2, -2], [0, 1, -5]]
    roll = {"kind": "linear", "keys": [0.0, 25.0, -10.0, 5.0]}
    keyed = _shot({"keys": [[1.0, 0.0, 0.0, 0.0]]}, roll=roll)
    ahead = parse_spec({"scene": {"builtin": "shapes"},
                        "output": {"fps": 20.0, "duration": 6.0, "width": 64, "height": 48},
                        "path": {"position": {"keys": keys}, "roll": roll,
                                 "look_at": {"keys": [[x, y, z - 1] for x, y, z in keys]}}}, source=SOURCE)
    np.testing.assert_allclose(shot_poses(keyed).camera_to_world, shot_poses(ahead).camera_to_world, atol=1e-9)
    assert shot_poses(keyed).camera_to_world[40, 0, 1] != 0  # and it does roll

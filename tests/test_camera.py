"""The camera rig: poses hit their keys, stay orthonormal, stay smooth through a straight-down view."""

from __future__ import annotations

import math

import numpy as np
import pytest
from factory import SOURCE, shot
from hypothesis import given, settings
from hypothesis import strategies as st

from flythrough.animation.camera import motion_summary, orbit_shot, poses_at, shot_poses, shot_times
from flythrough.animation.rig import level_frames
from flythrough.curves import make_curve
from flythrough.errors import CameraError
from flythrough.timing import ArcLength, timing_curve


def rotation_error(matrices: np.ndarray) -> float:
    r = matrices[:, :3, :3]
    return float(np.abs(np.einsum("nji,njk->nik", r, r) - np.eye(3)).max())


def angles_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Degrees between unit row vectors."""
    return np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", a, b), -1.0, 1.0)))


POSITIONS = [[0.0, 1.6, 8.0], [4.0, 1.6, 4.0], [6.0, 2.5, -2.0], [2.0, 3.0, -6.0]]
LOOK_AT = [[0.0, 1.0, 0.0], [2.0, 1.0, 0.0], [4.0, 1.5, -4.0], [0.0, 0.5, -8.0]]


def test_key_times_reproduce_position_and_look_at_keys():
    times = [0.0, 1.0, 2.5, 4.0]
    s = shot({"position": {"keys": POSITIONS, "times": times}, "look_at": {"keys": LOOK_AT}})
    poses = poses_at(s, np.array(times))
    np.testing.assert_allclose(poses.position, POSITIONS, atol=1e-9)
    np.testing.assert_allclose(poses.look_at, LOOK_AT, atol=1e-9)
    np.testing.assert_allclose(poses.camera_to_world[:, :3, 3], POSITIONS, atol=1e-9)
    view = -poses.camera_to_world[:, :3, 2]
    expected = np.subtract(LOOK_AT, POSITIONS)
    expected /= np.linalg.norm(expected, axis=1)[:, None]
    np.testing.assert_allclose(view, expected, atol=1e-9)


def test_keys_sync_points_at_matching_look_at_key_when_passing_each_position_key():
    # No key times: the position passes key i when the eased distance reaches its arc length.
    s = shot({"timing": "ease-in-out", "position": {"keys": POSITIONS}, "look_at": {"keys": LOOK_AT}})
    table = ArcLength(make_curve(POSITIONS, "catmull-rom"))
    key_t = timing_curve("ease-in-out").inverse(table.key_lengths / table.length)
    poses = poses_at(s, key_t * s.output.duration)
    np.testing.assert_allclose(poses.position, POSITIONS, atol=1e-8)
    view = -poses.camera_to_world[:, :3, 2]
    to_key = np.subtract(LOOK_AT, poses.position)
    np.testing.assert_allclose(view, to_key / np.linalg.norm(to_key, axis=1)[:, None], atol=1e-8)


def test_independent_sync_runs_each_channel_on_its_own_clock():
    s = shot({"sync": "independent", "position": {"keys": POSITIONS, "timing": "ease-in"},
              "look_at": {"kind": "linear", "keys": [[0, 0, 0], [10, 0, 0]]}})
    poses = poses_at(s, np.array([0.0, 1.0, 2.0, 4.0]))
    # The look-at runs its straight line at constant speed over the whole shot, whatever the position does.
    np.testing.assert_allclose(poses.look_at[:, 0], [0.0, 2.5, 5.0, 10.0], atol=1e-9)


@st.composite
def random_shots(draw):
    n = draw(st.integers(3, 6))
    coords = st.floats(-5.0, 5.0, allow_nan=False)
    points = draw(st.lists(st.tuples(coords, coords, coords), min_size=n, max_size=n))
    points = np.asarray(points)
    steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
    if (steps < 0.5).any():  # keep keys apart: equal consecutive keys are a spec error of their own
        points = points + np.arange(n)[:, None] * np.array([1.0, 0.0, 0.0])
    kind = draw(st.sampled_from(["catmull-rom", "linear", "natural", "kochanek-bartels"]))
    view = draw(st.sampled_from(["look_at", "target", "ahead"]))
    path = {"position": {"kind": kind, "keys": points.tolist()},
            "timing": draw(st.sampled_from(["constant", "ease-in-out", "smoothstep", [[0, 0], [0.5, 0.7], [1, 1]]]))}
    if view == "look_at":
        path["look_at"] = {"keys": (points + np.array([0.0, -20.0, -40.0])).tolist()}
    elif view == "target":
        path["target"] = [0.0, 30.0, -40.0]
    if draw(st.booleans()):
        path["roll"] = {"kind": "linear", "keys": draw(st.lists(st.floats(-90, 90), min_size=n, max_size=n))}
    up = draw(st.sampled_from([(0, 1, 0), (0, 0, 1), (1, 1, 0)]))
    return shot(path, output={"duration": 2.0, "fps": 15.0}, up=up)


@settings(max_examples=40, deadline=None)
@given(random_shots())
def test_poses_are_orthonormal_right_handed(s):
    poses = shot_poses(s)
    assert poses.camera_to_world.shape == (30, 4, 4)
    assert rotation_error(poses.camera_to_world) < 1e-12
    np.testing.assert_allclose(np.linalg.det(poses.camera_to_world[:, :3, :3]), 1.0, atol=1e-12)
    np.testing.assert_array_equal(poses.camera_to_world[:, 3], np.tile([0.0, 0.0, 0.0, 1.0], (30, 1)))


def overhead_pass(target=(0.0, 0.0, 0.0)):
    """A camera flying straight over the point it looks at: the view passes through straight down."""
    return shot({"target": list(target), "position": {"kind": "linear", "keys": [[-5, 5, 0], [5, 5, 0]]}})


@pytest.mark.parametrize("target", [(0.0, 0.0, 0.0), (0.3, 0.0, 0.2), (0.0, 0.0, -0.05)])
def test_straight_down_has_no_jump_in_right_vector_and_ends_level(target):
    poses = shot_poses(overhead_pass(target))
    right, up = poses.camera_to_world[:, :3, 0], poses.camera_to_world[:, :3, 1]
    view = -poses.camera_to_world[:, :3, 2]
    # The naive level frame whips round (flips by 180 degrees straight overhead): the scenario has teeth.
    naive = np.cross(view, [0.0, 1.0, 0.0])
    naive /= np.linalg.norm(naive, axis=1)[:, None]
    assert angles_between(naive[1:], naive[:-1]).max() > 20.0
    # The rig turns at most a few degrees per frame (the roll back to level spreads 180 degrees over 1.5 s).
    assert angles_between(right[1:], right[:-1]).max() < 7.0
    # And it ends level and upright: right horizontal, up pointing up.
    assert abs(right[-1] @ [0.0, 1.0, 0.0]) < 1e-12
    assert up[-1] @ [0.0, 1.0, 0.0] > 0.0
    assert up[0] @ [0.0, 1.0, 0.0] > 0.0


def test_level_frames_transport_keeps_frame_through_pole_window():
    # Straight down for a while: the frame must not spin while the view is (almost) fixed.
    n = 60
    tilt = np.radians(np.linspace(-3.0, 3.0, n))
    forward = np.stack([np.sin(tilt), -np.cos(tilt), np.zeros(n)], axis=1)
    frames = level_frames(forward, np.tile([0.0, 1.0, 0.0], (n, 1)), np.linspace(0, 2, n))
    right = frames[:, :, 0]
    assert angles_between(right[1:], right[:-1]).max() < 0.5


def test_look_at_on_the_camera_names_time_and_keys():
    # Camera and look-at point cross mid-shot, between keys (equal keys are refused by the spec already);
    # 31 frames over 2 s put frame 15 exactly at the crossing.
    s = shot({"position": {"kind": "linear", "keys": [[0, 0, 0], [2, 0, 0]]},
              "look_at": {"kind": "linear", "keys": [[2, 0, 0], [0, 0, 0]]}}, output={"duration": 2.0, "fps": 15.5})
    with pytest.raises(CameraError, match=r"at 1\.000 s the look-at point coincides with the camera position "
                                          r"\(between path\.position\.keys\[0\]\.\.keys\[1\] and "
                                          r"path\.look_at\.keys\[0\]\.\.keys\[1\]\)"):
        shot_poses(s)


def test_look_ahead_follows_the_tangent_and_a_distance_ahead():
    s = shot({"look": "ahead", "position": {"kind": "linear", "keys": [[0, 0, 0], [10, 0, 0], [10, 0, -10]]}})
    poses = shot_poses(s)
    np.testing.assert_allclose(-poses.camera_to_world[10, :3, 2], [1.0, 0.0, 0.0], atol=1e-12)
    ahead = shot({"look": "ahead", "look_ahead": 2.0,
                  "position": {"kind": "linear", "keys": [[0, 0, 0], [10, 0, 0], [10, 0, -10]]}})
    p = poses_at(ahead, np.array([1.8, 4.0]))  # s = 9 -> looks at s = 11 round the corner; s = 20 past the end
    np.testing.assert_allclose(p.look_at, [[10.0, 0.0, -1.0], [10.0, 0.0, -12.0]], atol=1e-9)


def test_roll_banks_right_and_up_points_set_the_up():
    base = {"target": [0, 0, -10], "position": {"kind": "linear", "keys": [[0, 0, 0], [1, 0, 0]]}}
    level = shot_poses(shot(base)).camera_to_world[0, :3, :3]
    rolled = shot_poses(shot({**base, "roll": {"keys": [30.0]}})).camera_to_world[0, :3, :3]
    c, s_ = math.cos(math.radians(30)), math.sin(math.radians(30))
    np.testing.assert_allclose(rolled[:, 1], c * level[:, 1] + s_ * level[:, 0], atol=1e-12)
    sideways = shot({**base, "up": {"kind": "linear", "keys": [[1, 0, 0], [2, 0, 0]]}})
    np.testing.assert_allclose(shot_poses(sideways).camera_to_world[0, :3, 1], [1.0, 0.0, 0.0], atol=1e-12)


def test_fov_keys_follow_the_position_keys():
    s = shot({"target": [0, 0, -10], "position": {"kind": "linear", "keys": [[0, 0, 0], [1, 0, 0], [3, 0, 0]],
                                                  "times": [0, 1, 4]}, "fov": {"kind": "linear", "keys": [40, 60, 30]}})
    np.testing.assert_allclose(poses_at(s, np.array([0.0, 0.5, 1.0, 4.0])).fov, [40, 50, 60, 30], atol=1e-9)


def test_synced_look_at_speed_has_no_jump_at_the_keys():
    """Regression: a look-at channel mapped linearly per key interval changed speed abruptly at every key (the
    demo's jumped from 3.3 to 5.4 units/s); the PCHIP map through the key pairs keeps it continuous."""
    positions = [[-13, 3.2, 5.5], [-8, 1.8, 0.8], [-3, 1.4, -0.9], [2, 1.6, 0.9], [6.5, 1.9, -0.2]]
    targets = [[-7, 0.8, 0], [-3.4, 1, 2.3], [-1.5, 1.4, -2.5], [3.8, 0.9, 2.4], [10.5, 1.8, 0]]
    s = shot({"timing": "ease-in-out", "position": {"keys": positions}, "look_at": {"keys": targets}})
    # The look-at point passes look-at key i exactly when the camera passes position key i; measure its speed
    # just before and just after each of those moments.
    h = 1e-4
    for moment in _key_passing_times(s, positions)[1:-1]:
        before = poses_at(s, np.array([moment - 2 * h, moment - h])).look_at
        after = poses_at(s, np.array([moment + h, moment + 2 * h])).look_at
        speed_before = np.linalg.norm(before[1] - before[0]) / h
        speed_after = np.linalg.norm(after[1] - after[0]) / h
        assert speed_after == pytest.approx(speed_before, rel=2e-2), (moment, speed_before, speed_after)


def _key_passing_times(s, positions) -> list[float]:
    """Seconds at which the camera is at each position key, found on a fine time grid."""
    grid = np.linspace(0.0, s.output.duration, 40001)
    camera = poses_at(s, grid).position
    return [float(grid[np.argmin(np.linalg.norm(camera - np.asarray(key), axis=1))]) for key in positions]


def test_frames_span_an_open_shot_and_stop_short_of_a_loop_seam():
    np.testing.assert_allclose(shot_times(overhead_pass())[[0, -1]], [0.0, 4.0])
    loop = orbit_shot(np.array([[-1.0, -1, -1], [1, 1, 1]]), source=SOURCE, scene={"builtin": "shapes"})
    times = shot_times(loop)
    assert len(times) == 180 and times[-1] == pytest.approx(6.0 - 6.0 / 180)


def test_orbit_shot_is_the_documented_automatic_orbit():
    bounds = np.array([[1.0, 0.0, -2.0], [3.0, 4.0, 0.0]])
    s = orbit_shot(bounds, source=SOURCE, scene={"builtin": "shapes"})
    assert (s.output.width, s.output.height, s.output.fps, s.output.duration, s.output.frames) == (
        1280, 720, 30.0, 6.0, 180)
    assert s.path.closed and s.path.timing == "constant" and len(s.path.position.keys) == 8
    centre, radius = bounds.mean(axis=0), np.linalg.norm(bounds[1] - bounds[0]) / 2
    offsets = np.asarray(s.path.position.keys) - centre
    distance = np.linalg.norm(offsets, axis=1)
    np.testing.assert_allclose(distance, distance[0])
    np.testing.assert_allclose(np.degrees(np.arcsin(offsets[:, 1] / distance)), 20.0)
    # The bounding sphere fits in the vertical field of view, with a margin.
    half = math.degrees(math.asin(radius / distance[0]))
    assert 0.8 * 25.0 < half < 25.0
    np.testing.assert_allclose(s.path.target, centre)
    summary = motion_summary(s)
    assert summary.max_speed == pytest.approx(summary.min_speed)  # constant speed
    assert summary.length == pytest.approx(2 * math.pi * distance[0] * math.cos(math.radians(20)), rel=0.01)


def test_orbit_shot_around_z_up_keeps_elevation_about_z():
    s = orbit_shot(np.array([[-1.0, -1, 0], [1, 1, 2]]), source=SOURCE, scene={"builtin": "shapes", "up": [0, 0, 1]})
    offsets = np.asarray(s.path.position.keys) - [0.0, 0.0, 1.0]
    np.testing.assert_allclose(np.degrees(np.arcsin(offsets[:, 2] / np.linalg.norm(offsets, axis=1))), 20.0)
    poses = shot_poses(s)
    assert np.abs(poses.camera_to_world[:, 2, 0]).max() < 1e-12  # level with Z up: right is horizontal


def test_orbit_shot_rejects_bad_bounds():
    with pytest.raises(CameraError, match=r"bounds must be a finite \(2, 3\) array"):
        orbit_shot(np.zeros((3, 3)), source=SOURCE, scene={"builtin": "shapes"})

"""Holds: equal consecutive position keys with times stand still for their own duration while the rest moves."""

from __future__ import annotations

import numpy as np
import pytest
from factory import shot

from flythrough.animation.camera import poses_at
from flythrough.curves.holds import held_curve
from flythrough.errors import CurveError, SpecError
from flythrough.timing import ArcLength

KEYS = [[0.0, 1.0, 6.0], [2.0, 1.0, 3.0], [2.0, 1.0, 3.0], [5.0, 1.5, 0.0]]
TIMES = [0.0, 1.0, 3.0, 4.0]
OUTPUT = {"duration": 4.0, "fps": 25.0}


@pytest.mark.parametrize("kind", ["catmull-rom", "natural", "kochanek-bartels", "linear"])
def test_held_curve_stands_still_on_the_repeat_and_passes_every_key(kind):
    curve = held_curve(KEYS, kind)
    np.testing.assert_allclose(curve(curve.key_parameters), KEYS, atol=1e-12)
    u = np.linspace(curve.key_parameters[1], curve.key_parameters[2], 11)
    np.testing.assert_array_equal(curve(u), np.tile(KEYS[1], (11, 1)))
    lengths = ArcLength(curve).key_lengths
    assert lengths[2] == lengths[1] and lengths[1] > 0 and lengths[3] > lengths[2]


def test_held_curve_without_repeats_is_the_family_curve():
    from flythrough.curves import make_curve

    keys = [KEYS[0], KEYS[1], KEYS[3]]
    np.testing.assert_array_equal(held_curve(keys).coefficients, make_curve(keys).coefficients)


def test_held_curve_refuses_families_it_cannot_split():
    with pytest.raises(CurveError, match="keys 1 and 2 are equal \\(a hold\\), which needs a family"):
        held_curve(KEYS, "polynomial")


def test_hold_keeps_the_position_while_the_look_at_pans():
    look_at = [[0.0, 1.0, 0.0], [0.0, 1.0, 0.0], [6.0, 1.0, 3.0], [8.0, 1.0, 0.0]]
    s = shot({"position": {"keys": KEYS, "times": TIMES}, "look_at": {"kind": "linear", "keys": look_at}},
             output=OUTPUT)
    time = np.linspace(1.0, 3.0, 41)
    poses = poses_at(s, time)
    assert np.abs(poses.position - KEYS[1]).max() <= 1e-12
    np.testing.assert_allclose(poses.look_at[[0, -1]], [look_at[1], look_at[2]], atol=1e-9)
    view = -poses.camera_to_world[:, :3, 2]
    heading = np.degrees(np.arctan2(view[:, 0], -view[:, 2]))
    assert np.all(np.diff(heading) > 0), "the pan turns one way all through the hold"
    assert heading[-1] - heading[0] > 80


def test_hold_paces_the_moving_intervals_by_their_times():
    s = shot({"timing": "constant", "position": {"kind": "linear", "keys": KEYS, "times": TIMES}}, output=OUTPUT)
    poses = poses_at(s, np.array([0.5, 3.5]))
    np.testing.assert_allclose(poses.position, [np.mean(KEYS[:2], axis=0), np.mean(KEYS[2:], axis=0)], atol=1e-9)


def test_look_ahead_keeps_facing_the_way_it_came_during_a_hold():
    s = shot({"look": "ahead", "position": {"kind": "linear", "keys": KEYS, "times": TIMES}}, output=OUTPUT)
    poses = poses_at(s, np.linspace(1.0, 3.0, 9, endpoint=False))  # at 3 s it sets off again
    arrival = np.subtract(KEYS[1], KEYS[0]) / np.linalg.norm(np.subtract(KEYS[1], KEYS[0]))
    np.testing.assert_allclose(-poses.camera_to_world[:, :3, 2], np.tile(arrival, (9, 1)), atol=1e-12)


def test_equal_keys_without_times_say_to_add_times():
    with pytest.raises(SpecError, match=r"path.position.keys\[2\]: keys\[1\] and keys\[2\] are equal .*give times"):
        shot({"position": {"keys": KEYS}}, output=OUTPUT)


def test_a_loop_ends_on_its_first_key_in_every_channel_but_position():
    """The viewer's loops end where they start: equal first and last fov keys are a loop's ordinary keys; a
    repeated position key 0 is refused with the closed form explained (a loop returns to key 0 by itself)."""
    ring = [[4.0, 1.6, 0.0], [0.0, 2.0, 4.0], [-4.0, 1.6, 0.0], [0.0, 3.0, -4.0]]
    s = shot({"closed": True, "target": [0, 0.5, 0], "position": {"keys": ring}, "fov": {"keys": [50, 40, 45, 50]}},
             output=OUTPUT)
    np.testing.assert_allclose(poses_at(s, np.array([0.0, 4.0])).fov, [50.0, 50.0], atol=1e-9)
    with pytest.raises(SpecError, match=r"path.position.keys\[0\]: keys\[4\] and keys\[0\] are equal .*returns to "
                                        r"keys\[0\] by itself .*drop the last key"):
        shot({"closed": True, "target": [0, 0.5, 0], "position": {"keys": [*ring, ring[0]]}}, output=OUTPUT)


def test_a_hold_turns_through_orientation_keys():
    """A pan during a hold: the position stands still from 1 s to 3 s while the camera passes its rotation keys
    (camera-to-world quaternions about the vertical, checked with scipy)."""
    from scipy.spatial.transform import Rotation

    turns = Rotation.from_euler("y", [[0.0], [20.0], [60.0], [90.0]], degrees=True)
    wxyz = np.roll(turns.as_quat(), 1, axis=1).tolist()
    s = shot({"position": {"kind": "catmull-rom", "keys": KEYS, "times": TIMES}, "orientation": {"keys": wxyz}},
             output=OUTPUT)
    poses = poses_at(s, np.array(TIMES))
    np.testing.assert_allclose(poses.camera_to_world[:, :3, :3], turns.as_matrix(), atol=1e-9)
    held = poses_at(s, np.linspace(1.0, 3.0, 9))
    np.testing.assert_array_equal(held.position, np.tile(KEYS[1], (9, 1)))

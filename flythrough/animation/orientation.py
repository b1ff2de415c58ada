"""Orientation keys (``[path.orientation]``): the camera's rotation keyed directly, synced with the position.

An alternative to look-at points, as nerfstudio's viewer keys its cameras: each key is a unit quaternion
[w, x, y, z] (camera-to-world, OpenGL camera axes) or [yaw, pitch, roll] degrees, interpolated by the C1
quaternion spline of :mod:`flythrough.curves.quaternion` (Kochanek-Bartels tangents in the cumulative form,
shortest arc between neighbours). With ``sync = "keys"`` key i is reached when the position passes its key i,
and in between the spline's parameter is a monotone C1 (PCHIP) function of the position's distance through the
key pairs, as every synced channel follows the position; so the angular velocity is continuous at the keys.
With ``sync = "independent"`` the spline runs over the whole shot on the path's motion curve.

Yaw, pitch, roll: start from the camera looking along ``up × +X`` (-Z when the scene's up is +Y, +Y when it
is +Z) with its up the scene's up; yaw about that up (positive turns left, counter-clockwise seen from above),
then pitch about the camera's right (positive looks up), then roll about the view (positive banks right, as
``[path.roll]``): R = B · R_y(yaw) · R_x(pitch) · R_z(-roll) in the base camera's axes B.
"""

from __future__ import annotations

import numpy as np

from flythrough.animation.rig import Rig, least_aligned_axis
from flythrough.curves.quaternion import QuaternionSpline, SlerpSpline, from_matrix, to_matrix, unit_keys
from flythrough.timing import motion_curve


def base_camera(up: np.ndarray) -> np.ndarray:
    """The yaw = pitch = roll = 0 camera (3, 3): columns right, up, back; right is the world axis least along up."""
    up = np.asarray(up, dtype=np.float64) / np.linalg.norm(up)
    axis = least_aligned_axis(up)
    right = axis - np.dot(axis, up) * up
    right /= np.linalg.norm(right)
    return np.column_stack([right, up, np.cross(right, up)])


def yaw_pitch_roll(angles: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Camera-to-world rotations (N, 3, 3) of [yaw, pitch, roll] degrees (N, 3) under the scene's up."""
    yaw, pitch, roll = np.radians(np.asarray(angles, dtype=np.float64)).T

    def turn(angle: np.ndarray, axis: int) -> np.ndarray:
        c, s = np.cos(angle), np.sin(angle)
        i, j = [(1, 2), (2, 0), (0, 1)][axis]
        matrix = np.zeros((len(angle), 3, 3))
        matrix[:, axis, axis] = 1.0
        matrix[:, i, i], matrix[:, i, j], matrix[:, j, i], matrix[:, j, j] = c, -s, s, c
        return matrix

    return base_camera(up) @ turn(yaw, 1) @ turn(pitch, 0) @ turn(-roll, 2)


def orientation_keys(keys: list[list[float]], up: np.ndarray) -> np.ndarray:
    """Unit quaternions (n, 4) of the spec's keys, quaternions as given or converted from yaw, pitch, roll."""
    array = np.asarray(keys, dtype=np.float64)
    if array.shape[1] == 3:
        return from_matrix(yaw_pitch_roll(array, up))
    return unit_keys(array)


def orientation_frames(rig: Rig, time: np.ndarray) -> np.ndarray:
    """Camera rotations (N, 3, 3), columns right, up, back, of the path's orientation keys at the seconds given."""
    channel = rig.path.orientation
    keys = orientation_keys(channel.keys, np.asarray(rig.world_up))
    if len(keys) == 1:
        return np.broadcast_to(to_matrix(keys[0]), (len(time), 3, 3)).copy()
    if getattr(channel, "form", "cumulative") == "slerp":
        spline = SlerpSpline(keys, closed=rig.path.closed, tension=channel.tension)
    else:
        spline = QuaternionSpline(keys, closed=rig.path.closed, tension=channel.tension)
    if rig.independent:
        u = rig.motion("position")(np.clip(time / rig.duration, 0.0, 1.0))
    elif rig.parametric:
        u = rig.key_parameter("position", rig.parameters("position", time), keys=spline.key_parameters)
    else:
        follow = motion_curve("keys", points=np.column_stack([rig.key_progress(), spline.key_parameters]))
        u = follow(rig.progress(time))
    return spline.matrices(u)

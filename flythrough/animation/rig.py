"""The animated-node rig: a path's keyed channels -> values, directions and orthonormal frames over time.

Shared by the camera and every animated scene object. As the lecture reduces orientation to position paths,
every channel is a curve of its own, reparameterised by its own arc length: the position p, points looked at
(p + z), up points (p + y) and scalar channels (roll, fov, scale). With ``sync = "keys"`` all channels pass
their key i when the position passes key i and in between move in step with it; with
``sync = "independent"`` each runs over the whole shot on its own motion curve.

A path is anything with ``channels`` (name -> channel with keys, kind, options, times, timing), ``closed``,
``timing`` and ``sync``: the spec's ``CameraPath`` and ``SceneObject`` both are.

Orientation keeps a frame level (right ⟂ world up). Where the view runs through the up axis (looking
straight down) "level" is undefined and flips; there the previous frame's up is parallel-transported instead,
and once past, the frame rolls back to level over :data:`RECOVER_SECONDS`, so no shot ends upside down.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from functools import cached_property
from typing import Any, Protocol

import numpy as np

from flythrough.animation.runs import true_runs
from flythrough.curves import Curve, make_curve
from flythrough.curves.holds import held_curve
from flythrough.errors import CameraError, TimingError
from flythrough.timing import ArcLength, MotionCurve, motion_curve, parameters_at, timing_curve
from flythrough.timing.frames import HOLD_LENGTH
from flythrough.timing.parametric import is_parametric, parametric_rate

#: Closer than this to the up axis (degrees) the view is singular: the up is transported, not levelled.
POLE_DEGREES = 10.0
#: Seconds over which a frame rolls back to level after passing the up axis.
RECOVER_SECONDS = 1.5
#: Relative distance (to the path's size) below which a point looked at counts as on the path.
COINCIDENT = 1e-9


class Animated(Protocol):
    """What the rig animates: a path of keyed channels (the spec's camera path or a scene object)."""

    closed: bool
    timing: Any
    sync: str

    @property
    def channels(self) -> Mapping[str, Any]: ...


def level_frames(
    forward: np.ndarray,
    up: np.ndarray,
    time: np.ndarray,
    *,
    roll: np.ndarray | None = None,
    pole_degrees: float = POLE_DEGREES,
    recover: float = RECOVER_SECONDS,
) -> np.ndarray:
    """Rotations (N, 3, 3), columns right, up, back, looking along ``forward`` and kept level with ``up``.

    forward, up : (N, 3) float, unit view directions and world (or per-frame) up vectors
    time : (N,) float, seconds, increasing (it times the roll back to level after a pole)
    roll : (N,) float, radians about the view, positive banks right

    Within ``pole_degrees`` of the up axis the frame is parallel-transported from the frame before (the
    rotation-minimising frame, as an angle ``phi`` accumulated against a per-frame reference), and afterwards
    eased back to level over ``recover`` seconds by the shorter way round.
    """
    n = len(forward)
    reference = _reference(forward, up)
    # Transport: the angle of the rotation-minimising frame relative to the reference, summed frame by frame.
    carried = _rotate_minimal(forward[:-1], forward[1:], reference[:-1])
    phi = np.concatenate([[0.0], np.cumsum(_angle_about(forward[1:], reference[1:], carried))])
    level = np.cross(forward, up)
    sine = np.linalg.norm(level, axis=1)
    good = sine >= math.sin(math.radians(pole_degrees))
    level /= np.where(sine > 0, sine, 1.0)[:, None]
    theta = _angle_about(forward, reference, level) - phi  # the level frame, relative to the transported one
    psi = np.where(good, theta, 0.0)
    for start, stop in true_runs(~good):
        hold = psi[start - 1] if start > 0 else (theta[stop] if stop < n else 0.0)
        psi[start:stop] = hold
        if start > 0 and stop < n:
            offset = (hold - theta[stop] + np.pi) % (2 * np.pi) - np.pi
            span = min(recover, time[-1] - time[stop])
            after = np.arange(stop, n)
            fraction = np.clip((time[after] - time[stop]) / span, 0.0, 1.0) if span > 0 else np.ones(len(after))
            psi[after] = theta[after] + offset * (1.0 - fraction**2 * (3.0 - 2.0 * fraction))
    angle = phi + psi + (0.0 if roll is None else roll)
    right = np.cos(angle)[:, None] * reference + np.sin(angle)[:, None] * np.cross(forward, reference)
    camera_up = np.cross(right, forward)
    return np.stack([right, camera_up, -forward], axis=2)


def least_aligned_axis(vectors: np.ndarray) -> np.ndarray:
    """The world axis (..., 3) least along each vector (..., 3): x, y or z, where its smallest component is."""
    return np.eye(3)[np.argmin(np.abs(vectors), axis=-1)]


def perpendicular(vectors: np.ndarray) -> np.ndarray:
    """A vector (..., 3) ⟂ each nonzero vector (..., 3), not unit: its cross product with its least-aligned axis."""
    return np.cross(vectors, least_aligned_axis(vectors))


def unit_perpendicular(vector: np.ndarray) -> np.ndarray:
    """A unit vector (3,) ⟂ the nonzero vector (3,): :func:`perpendicular`, normalised."""
    across = perpendicular(vector)
    return across / np.linalg.norm(across)


def _reference(forward: np.ndarray, up: np.ndarray) -> np.ndarray:
    """A unit vector ⟂ each forward (N, 3), level where possible, else made from the least-aligned axis."""
    across = np.cross(forward, up)
    usable = np.linalg.norm(across, axis=1) > 0.1
    across = np.where(usable[:, None], across, perpendicular(forward))
    return across / np.linalg.norm(across, axis=1)[:, None]


def _rotate_minimal(a: np.ndarray, b: np.ndarray, v: np.ndarray) -> np.ndarray:
    """v (N, 3) rotated by the smallest rotation taking unit a to unit b (Rodrigues; a = -b leaves v)."""
    k = np.cross(a, b)
    c = np.einsum("ij,ij->i", a, b)
    scale = np.where(c > -1.0 + 1e-12, 1.0 / np.maximum(1.0 + c, 1e-12), 0.0)
    rotated = v * c[:, None] + np.cross(k, v) + k * (np.einsum("ij,ij->i", k, v) * scale)[:, None]
    return np.where((c > -1.0 + 1e-12)[:, None], rotated, v)


def _angle_about(axis: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Signed angle (N,) about the unit axis from a to b, both ⟂ axis."""
    return np.arctan2(np.einsum("ij,ij->i", axis, np.cross(a, b)), np.einsum("ij,ij->i", a, b))


def coincidence_scale(scale: float, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(N,) what the gap between rows of ``a`` and ``b`` (N, 3) is measured against: the path's ``scale``, but
    never more than the points' own magnitude (at least 1), so one far key does not make near points coincide."""
    own = np.maximum(np.linalg.norm(a, axis=1), np.linalg.norm(b, axis=1))
    return np.minimum(scale, np.maximum(own, 1.0))


def unit_rows(vectors: np.ndarray, scale: float | np.ndarray, blame) -> np.ndarray:
    """Rows normalised; a row within ``COINCIDENT * scale`` (per row when an array) of zero is a CameraError
    with the message ``blame(index)`` gives."""
    norm = np.linalg.norm(vectors, axis=1)
    bad = norm <= COINCIDENT * scale
    if bad.any():
        raise CameraError(blame(int(np.flatnonzero(bad)[0])))
    return vectors / norm[:, None]


class Rig:
    """The channels of a path as curves with their arc lengths and their time -> parameter maps.

    label : the path's field name in messages (``path``, ``objects[0]``)
    """

    def __init__(
        self,
        path: Animated,
        *,
        duration: float,
        world_up: tuple[float, float, float] = (0, 1, 0),
        label: str = "path",
    ):
        self.path = path
        self.label = label
        self.duration = duration
        self.world_up = world_up
        self.curves: dict[str, Curve] = {}
        self.lengths: dict[str, ArcLength] = {}
        #: One position key: a still; the other channels then run over the shot on their own clocks.
        self.still = len(path.channels["position"].keys) == 1
        self.independent = path.sync == "independent" or self.still
        for name, channel in path.channels.items():
            if len(channel.keys) > 1 or name == "position":
                keys = np.asarray(channel.keys, dtype=np.float64)
                if name == "position" and self.parametric and not self.still:
                    # Uniform in the spline's parameter: equal keys are passed like any key (nerfstudio's viewer).
                    curve = make_curve(keys, channel.kind, closed=path.closed, seam_repeats=True, **channel.options)
                elif name == "position":
                    curve = held_curve(keys, channel.kind, closed=path.closed, **channel.options)
                else:
                    curve = make_curve(keys, channel.kind, closed=path.closed, seam_repeats=True, **channel.options)
                self.curves[name] = curve
                try:
                    self.lengths[name] = ArcLength(curve)
                except TimingError as error:
                    raise TimingError(f"{label}.{name}: {error}") from None
        lead = self.lengths["position"]
        self._lead = _lead_keys(lead, self.key_times("position"))
        self._followers = {
            name: _follower(self._lead / self._lead[-1], table.key_lengths / table.length,
                            corners=path.channels[name].kind == "linear")
            for name, table in self.lengths.items()
            if name != "position" and not self.independent and table.length > 0.0
        }

    def motion(self, name: str) -> MotionCurve:
        """The motion curve of a channel running on its own clock (position, or any with sync = "independent")."""
        channel = self.path.channels[name]
        own = channel.timing if name != "position" and channel.timing is not None else self.path.timing
        return timing_curve(own or "constant")

    def key_times(self, name: str) -> np.ndarray | None:
        """Seconds at which a channel on its own clock passes its keys, or None (the motion spans the shot)."""
        times = self.path.channels[name].times
        return None if times is None else np.asarray(times, dtype=np.float64)

    def speed(self, time: np.ndarray) -> np.ndarray:
        """The camera's speed (N,) in scene units per second at the given seconds, exact from the motion slope."""
        table, motion = self.lengths["position"], self.motion("position")
        times = self.key_times("position")
        t = np.clip(time / self.duration, 0.0, 1.0)
        if is_parametric(motion):
            curve = self.curves["position"]
            tau = None if times is None else (times - times[0]) / (times[-1] - times[0])
            rate = parametric_rate(np.asarray(curve.key_parameters), tau, t, closed=self.path.closed)
            return np.linalg.norm(curve.derivative(self.parameters("position", time), 1), axis=1) * rate / (
                self.duration)
        if times is None:
            return motion.derivative(t) * (table.length / self.duration)
        k = np.clip(np.searchsorted(times, time, side="right") - 1, 0, len(times) - 2)
        span = times[k + 1] - times[k]
        gaps = np.diff(table.key_lengths)
        return motion.derivative(np.clip((time - times[k]) / span, 0.0, 1.0)) * gaps[k] / span

    def parameters(self, name: str, time: np.ndarray) -> np.ndarray:
        """Curve parameters u (N,) of a channel at the given seconds."""
        t = np.clip(time / self.duration, 0.0, 1.0)
        table = self.lengths[name]
        if name == "position" or self.independent:
            if table.length == 0.0 and not (name == "position" and self.parametric and not self.still):
                return t
            return parameters_at(table, self.motion(name), t, key_times=self.key_times(name))
        if self.parametric:  # every channel at the position's parameter, key for key
            return self.key_parameter(name, self.parameters("position", time))
        # In step with the position: the channel's own distance is a function of the position's (see _follower).
        if table.length == 0.0:
            return t
        progress = self._progress(self.parameters("position", time))
        return table.u(table.length * self._followers[name](progress / self._lead[-1]))

    @property
    def parametric(self) -> bool:
        """Whether the position runs on ``timing = "parametric"`` (then synced channels share its parameter)."""
        return is_parametric(self.motion("position"))

    def key_parameter(self, name: str, u: np.ndarray, keys: np.ndarray | None = None) -> np.ndarray:
        """The position's parameter u (N,) as the parameter of another channel (or ``keys``, a spline's key
        parameters) that passes key i with it: piecewise linear through the key pairs (the identity when both
        have as many segments)."""
        lead = np.asarray(self.curves["position"].key_parameters)
        own = np.asarray(self.curves[name].key_parameters) if keys is None else np.asarray(keys)
        return np.interp(u, lead, own) if len(own) == len(lead) else u

    def _progress(self, u: np.ndarray) -> np.ndarray:
        """How far the position has come, (N,): its distance along the path, where each hold counts as the
        distance its duration would cover at the path's mean moving speed (so synced channels turn there)."""
        lead = self.lengths["position"]
        s = lead.s(u)
        if lead.key_lengths is None or np.array_equal(self._lead, lead.key_lengths):
            return s
        keys = np.asarray(self.curves["position"].key_parameters)
        k = np.clip(np.searchsorted(keys, u, side="right") - 1, 0, len(keys) - 2)
        held = np.diff(lead.key_lengths)[k] <= HOLD_LENGTH * lead.length
        fraction = (u - keys[k]) / (keys[k + 1] - keys[k])
        return self._lead[k] + np.where(held, fraction * (self._lead[k + 1] - self._lead[k]),
                                        s - lead.key_lengths[k])

    def progress(self, time: np.ndarray) -> np.ndarray:
        """How far the position has come at the given seconds, (N,), normalised to [0, 1]: what channels
        synced to the keys follow (its distance along the path, each hold counted as in :meth:`_progress`)."""
        return self._progress(self.parameters("position", time)) / self._lead[-1]

    def key_progress(self) -> np.ndarray:
        """:meth:`progress` at the position's keys, (m,) (a loop: m = n + 1)."""
        return self._lead / self._lead[-1]

    def evaluate(self, name: str, time: np.ndarray) -> np.ndarray:
        """Channel values (N, dim) at the given seconds; a one-key channel holds its key."""
        if name not in self.curves:
            return np.broadcast_to(np.asarray(self.path.channels[name].keys[0], dtype=np.float64).reshape(1, -1),
                                   (len(time), np.size(self.path.channels[name].keys[0]))).copy()
        return self.curves[name](self.parameters(name, time))

    def ahead(self, time: np.ndarray, distance: float, scale: float) -> np.ndarray:
        """The point looked at with look = "ahead": ``distance`` further along the path, or along the tangent."""
        curve, table = self.curves["position"], self.lengths["position"]
        u = self.parameters("position", time)
        if distance == 0.0:
            tangent = self.tangent(u)
            return curve(u) + tangent / np.maximum(np.linalg.norm(tangent, axis=1), 1e-300)[:, None] * scale
        s = table.s(u) + distance
        if self.path.closed:
            return curve(table.u(s % table.length))
        past = np.maximum(s - table.length, 0.0)
        end_tangent = curve.derivative(1.0, 1)
        end_tangent = end_tangent / np.linalg.norm(end_tangent)
        return curve(table.u(np.minimum(s, table.length))) + past[:, None] * end_tangent

    def tangent(self, u: np.ndarray) -> np.ndarray:
        """The position's derivative (N, 3) at u; on a hold (a constant segment) the direction it arrived in
        (leaving, for a hold at the start), so a car that stops keeps facing the way it drove."""
        curve = self.curves["position"]
        tangent = curve.derivative(u, 1)
        k, _ = curve.locate(u)
        held = self._held_tangents[k]
        still = np.isfinite(held[:, 0]) & ~np.any(tangent, axis=1)
        return np.where(still[:, None], held, tangent)

    @cached_property
    def _held_tangents(self) -> np.ndarray:
        """(S, 3) per segment: for a constant one the tangent at the end of the moving segment before it (or
        the start of the one after), NaN for moving segments."""
        slope = self.curves["position"].derivative_coefficients[0]  # (S, d, dim), in u
        moving = np.any(slope, axis=(1, 2))
        result = np.full((len(slope), slope.shape[2]), np.nan)
        if not moving.any():
            return result
        index = np.arange(len(slope))
        before = np.maximum.accumulate(np.where(moving, index, -1))
        after = np.minimum.accumulate(np.where(moving, index, len(slope))[::-1])[::-1]
        for k in np.flatnonzero(~moving):
            result[k] = slope[before[k]].sum(axis=0) if before[k] >= 0 else slope[after[k], 0]
        return result

    def keys_at(self, name: str, time: float) -> str:
        """Which keys of a channel the given second lies between, for error messages."""
        if name not in self.curves or self.curves[name].key_parameters is None:
            return f"{self.label}.{name}"
        u = float(self.parameters(name, np.array([time]))[0])
        keys = self.curves[name].key_parameters
        k = int(np.clip(np.searchsorted(keys, u, side="right") - 1, 0, len(keys) - 2))
        n = len(self.path.channels[name].keys)
        return f"{self.label}.{name}.keys[{k}]..keys[{(k + 1) % n}]"

    def blame(self, time: float, names: tuple[str, ...], what: str) -> str:
        """The message for a view or up point that falls on the camera (or the object) it is seen from."""
        where = " and ".join(self.keys_at(name, time) for name in names)
        who = "camera" if self.label == "path" else self.label
        return f"at {time:.3f} s the {what} point coincides with the {who} position (between {where})"


def _lead_keys(lead: ArcLength, times: np.ndarray | None) -> np.ndarray | None:
    """The position's progress at its keys, (m,): its key distances, each hold given the length its duration
    covers at the mean speed of the moving intervals (holds need key times; without holds: the distances)."""
    if lead.key_lengths is None:
        return None
    gaps = np.diff(lead.key_lengths)
    held = gaps <= HOLD_LENGTH * lead.length
    if not held.any() or times is None:
        return lead.key_lengths
    durations = np.diff(times)
    moving = durations[~held].sum()
    speed = lead.length / moving if moving > 0 else 1.0
    return np.concatenate([[0.0], np.cumsum(np.where(held, durations * speed, gaps))])


def _follower(lead: np.ndarray, own: np.ndarray, *, corners: bool) -> Callable[[np.ndarray], np.ndarray]:
    """A synced channel's normalised distance as a function of the position's, through the key pairs.

    lead, own : (m,) normalised distances of the keys along the position path and along the channel's own path.
    A monotone C1 (PCHIP) map makes the channel pass key i exactly when the position passes its key i while its
    speed stays continuous (a per-segment linear map makes it jump at every key); ``linear`` channels, corners
    by choice, keep the linear map.
    """
    if corners:
        return lambda d: np.interp(d, lead, own)
    return motion_curve("keys", points=np.column_stack([lead, own]))


def aim(
    rig: Rig,
    time: np.ndarray,
    position: np.ndarray,
    *,
    view: str,
    points: str = "look_at",
    target: np.ndarray | None = None,
    look_ahead: float = 0.0,
    scale: float,
    what: str | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """The points looked at (N, 3) and the unit view directions (N, 3) from ``position`` (N, 3).

    view : "look_at" (the channel ``points`` holds p + z keys), "target" (``target``, (3,) or (N, 3)) or
    "ahead" (along the path, ``look_ahead`` further; 0: along the tangent, one ``scale`` out).
    what : names the point in the message when it falls on the position (default from the view)
    """
    if view == "look_at":
        look_at = rig.evaluate(points, time)
        blame = ("position", points)
    elif view == "target":
        look_at = np.broadcast_to(np.asarray(target, dtype=np.float64), position.shape).copy()
        blame = ("position",)
    else:
        look_at = rig.ahead(time, look_ahead, scale)
        blame = ("position",)
    what = what or {"look_at": "look-at", "target": "target"}.get(view, "look-ahead")
    forward = unit_rows(look_at - position, coincidence_scale(scale, look_at, position),
                        lambda i: rig.blame(time[i], blame, what))
    if view == "ahead" and not look_ahead:
        look_at = position + forward
    return look_at, forward


def up_directions(rig: Rig, time: np.ndarray, position: np.ndarray, *, scale: float) -> np.ndarray:
    """Unit up vectors (N, 3): towards the ``up`` channel's points (p + y) if the path has one, else world up."""
    if "up" in rig.path.channels:
        points = rig.evaluate("up", time)
        return unit_rows(points - position, coincidence_scale(scale, points, position),
                         lambda i: rig.blame(time[i], ("position", "up"), "up"))
    return np.broadcast_to(np.asarray(rig.world_up, dtype=np.float64), position.shape)


def path_scale(keys: object) -> float:
    """A path's size for coincidence tests and tangent look-at points: its keys' largest extent, at least 1."""
    return max(float(np.ptp(np.asarray(keys, dtype=np.float64).reshape(-1, 3), axis=0).max()), 1.0)


def rigid(rotation: np.ndarray, position: np.ndarray) -> np.ndarray:
    """(N, 4, 4) transforms from rotations (N, 3, 3) and origins (N, 3)."""
    matrices = np.zeros((len(position), 4, 4))
    matrices[:, :3, :3] = rotation
    matrices[:, :3, 3] = position
    matrices[:, 3, 3] = 1.0
    return matrices

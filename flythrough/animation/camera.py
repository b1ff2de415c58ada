"""The camera: a shot's path on the animated-node rig (:mod:`flythrough.animation.rig`) -> one camera pose per frame.

The rig gives the position, the view and up directions and the level frame; the camera adds what only a camera
has: roll about the view, the field of view, and the automatic orbit. Poses are OpenGL camera-to-world:
columns right, up, back (the camera looks along -Z), origin the position.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from flythrough.animation.objects import ObjectMotion, object_motion, object_motions
from flythrough.animation.orientation import orientation_frames
from flythrough.animation.rig import (
    COINCIDENT,
    Rig,
    aim,
    coincidence_scale,
    level_frames,
    path_scale,
    rigid,
    unit_perpendicular,
    up_directions,
)
from flythrough.animation.views import sample_positions
from flythrough.errors import CameraError
from flythrough.limits import MIN_NEAR
from flythrough.spec import CameraPath, Scene, Shot, parse_spec
from flythrough.timing import frame_times


@dataclass(frozen=True)
class Poses:
    """Every frame's pose. camera_to_world (N, 4, 4), fov (N,) vertical degrees (a panorama's: 90, its cube
    faces'), time (N,) seconds, position (N, 3), look_at (N, 3) (the point looked at; along the tangent: one unit
    along the view)."""

    camera_to_world: np.ndarray
    fov: np.ndarray
    time: np.ndarray
    position: np.ndarray
    look_at: np.ndarray

    def __len__(self) -> int:
        return len(self.time)


def shot_times(shot: Shot) -> np.ndarray:
    """Seconds of every frame, (N,), evenly spaced from 0: an open path's last frame shows its end (at the
    duration), a loop's last frame stops one step short of the start it returns to; ``output.last_frame``
    chooses either for any path."""
    last = shot.output.last_frame
    short = shot.path.closed if last is None else last == "before-end"
    return frame_times(shot.output.frames, closed=short) * shot.output.duration


@dataclass(frozen=True)
class MotionSummary:
    """The position channel's path length (scene units) and the camera's slowest and fastest speed (units/s)."""

    length: float
    min_speed: float
    max_speed: float


def motion_summary(shot: Shot, *, samples: int = 2001) -> MotionSummary:
    """Length and speed range of the camera path, the speed exact from the motion curve's slope."""
    rig = Rig(shot.path, duration=shot.output.duration, world_up=shot.scene.up)
    length = rig.lengths["position"].length
    speed = rig.speed(np.linspace(0.0, shot.output.duration, samples))
    return MotionSummary(length=float(length), min_speed=float(speed.min()), max_speed=float(speed.max()))


def key_pass_times(shot: Shot) -> np.ndarray | None:
    """Seconds (k,) at which the camera passes its position keys (a closed path's last is its return to key 0),
    or None for families that do not pass through their keys (B-spline, Bézier, least-squares)."""
    rig = Rig(shot.path, duration=shot.output.duration, world_up=shot.scene.up)
    arc = rig.lengths["position"]
    if rig.curves["position"].key_parameters is None:
        return None
    if shot.path.position.times is not None:
        return np.asarray(shot.path.position.times, dtype=np.float64)
    fraction = arc.key_lengths / arc.length if arc.length else np.linspace(0.0, 1.0, len(arc.key_lengths))
    return np.asarray(rig.motion("position").inverse(np.clip(fraction, 0.0, 1.0)), dtype=np.float64) * (
        shot.output.duration)


def poses_in_shot(shot: Shot, time: np.ndarray) -> Poses:
    """Poses at any seconds (k,) in [0, duration], oriented as the render's frames are: the up is transported
    along the shot's frame times with these merged in, not along ``time`` alone (which may skip a pole)."""
    time = np.atleast_1d(np.asarray(time, dtype=np.float64))
    merged, where = np.unique(np.concatenate([shot_times(shot), time]), return_inverse=True)
    poses = poses_at(shot, merged)
    pick = where[-len(time):]
    return Poses(camera_to_world=poses.camera_to_world[pick], fov=poses.fov[pick], time=time,
                 position=poses.position[pick], look_at=poses.look_at[pick])


def shot_poses(shot: Shot, *, keep: Callable[[np.ndarray], np.ndarray] | None = None) -> Poses:
    """The pose of every frame of the shot (of a sampler shot: every sampled view that ``keep`` keeps, see
    :func:`flythrough.checks.clearance.clearance_filter`; the pipeline passes it)."""
    if shot.path.sampler is not None:
        return sampled_poses(shot, keep=keep)
    return poses_at(shot, shot_times(shot))


def sampled_poses(shot: Shot, *, keep: Callable[[np.ndarray], np.ndarray] | None = None) -> Poses:
    """The :class:`Poses` of a sampler shot: view k at k / fps seconds, looking at the target.

    keep : a filter of positions (the scene's clearance, see :func:`flythrough.checks.clearance.clearance_filter`);
    None keeps every view.
    """
    path = shot.path
    target = np.asarray(path.target, dtype=np.float64)
    up = np.asarray(shot.scene.up, dtype=np.float64)
    position = sample_positions(path.sampler, path.count, target=target, up=up, seed=path.seed, radius=path.radius,
                                hemisphere=path.hemisphere, box=None if path.box is None else np.asarray(path.box),
                                keep=keep)
    forward = target - position
    forward /= np.linalg.norm(forward, axis=1, keepdims=True)
    time = np.arange(path.count) / shot.output.fps
    # Each view is levelled on its own: no transport between views (pole_degrees 0), a pole view gets any level.
    rotation = level_frames(forward, np.broadcast_to(up, forward.shape), time, pole_degrees=0.0)
    fov = np.full(path.count, path.fov.keys[0] if path.fov is not None else _fixed_fov(shot))
    return Poses(camera_to_world=rigid(rotation, position), fov=fov, time=time, position=position,
                 look_at=np.broadcast_to(target, position.shape).copy())


def poses_at(shot: Shot, time: np.ndarray) -> Poses:
    """Poses at the given seconds, (N,) increasing in [0, duration]; the up is transported along this sequence."""
    time = np.atleast_1d(np.asarray(time, dtype=np.float64))
    rig = Rig(shot.path, duration=shot.output.duration, world_up=shot.scene.up)
    position = rig.evaluate("position", time)
    scale = path_scale(shot.path.position.keys)
    path = shot.path
    moving = object_motions(shot, time) if shot.objects else {}
    if path.follow is not None:
        position = following(position, moving[path.follow], rotation=path.follow_rotation)
    _clear_of_objects(shot, time, position, moving, scale)
    roll = rig.evaluate("roll", time)[:, 0] if "roll" in path.channels else np.zeros(len(time))
    fov = rig.evaluate("fov", time)[:, 0] if "fov" in path.channels else np.full(len(time), _fixed_fov(shot))
    if not ((fov > 0) & (fov < 180)).all():
        i = int(np.flatnonzero((fov <= 0) | (fov >= 180))[0])
        raise CameraError(f"at {time[i]:.3f} s the fov curve gives {fov[i]:.3f} degrees; expected (0, 180): "
                          f"{rig.keys_at('fov', time[i])} (an overshooting family? try kind = 'linear')")
    if path.view == "orientation":
        rotation = orientation_frames(rig, time) @ _bank(roll)
        look_at = position - rotation[:, :, 2]  # one unit along the view
    else:
        seen = _object_view(path, rig, time, position, moving, scale)
        if seen is not None:
            look_at, forward = aim(rig, time, position, view="target", target=seen[0], what=seen[1], scale=scale)
        else:
            look_at, forward = aim(rig, time, position, view=path.view, target=path.target,
                                   look_ahead=path.look_ahead, scale=scale)
        up = up_directions(rig, time, position, scale=scale)
        rotation = level_frames(forward, up, time, roll=np.radians(roll))
    matrices = rigid(rotation, position)
    return Poses(camera_to_world=matrices, fov=fov, time=time, position=position, look_at=look_at)


def _fixed_fov(shot: Shot) -> float:
    """The vertical fov (degrees) of the pinhole views a frame is rendered from when no keys give it: the
    spec's, or for a panorama (equirectangular, fisheye) a cube face's 90, which the clip planes are set for."""
    return 90.0 if shot.camera.projection in ("equirectangular", "fisheye") else shot.camera.fov


def ortho_heights(shot: Shot, time: np.ndarray) -> np.ndarray | None:
    """(N,) the height in scene units an orthographic camera's frame spans at the given seconds ([path.ortho_height]
    keys or camera.ortho_height); None for the other projections."""
    if shot.camera.projection != "orthographic":
        return None
    time = np.atleast_1d(np.asarray(time, dtype=np.float64))
    if shot.path.ortho_height is None:
        return np.full(len(time), float(shot.camera.ortho_height))
    rig = Rig(shot.path, duration=shot.output.duration, world_up=shot.scene.up)
    return positive_channel(rig, "ortho_height", time, "height", least=MIN_NEAR)


def positive_channel(rig: Rig, name: str, time: np.ndarray, what: str, *, least: float = 0.0) -> np.ndarray:
    """(N,) a keyed channel that must stay positive (focus, ortho_height: at least ``least``, the bound its keys
    have) at the given seconds; CameraError naming the keys around the first second where its curve (an
    overshooting family) falls below."""
    values = rig.evaluate(name, time)[:, 0]
    bad = ~((values > 0) & (values >= least))
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        at_least = f" of at least {least:g}" if least else ""
        raise CameraError(f"at {time[i]:.3f} s the {name} curve gives {values[i]:.4g}; expected a positive {what}"
                          f"{at_least}: {rig.keys_at(name, time[i])} (an overshooting family? try kind = 'linear')")
    return values


def camera_positions(shot: Shot, time: np.ndarray, *, rig: Rig | None = None) -> np.ndarray:
    """The camera's world positions (N, 3) at the given seconds: its position channel, carried by the object
    it follows (if any). Cheaper than :func:`poses_at` for scene queries; ``rig``: the path's, if built."""
    time = np.atleast_1d(np.asarray(time, dtype=np.float64))
    rig = rig or Rig(shot.path, duration=shot.output.duration, world_up=shot.scene.up)
    position = rig.evaluate("position", time)
    if shot.path.follow is None:
        return position
    index = next(i for i, item in enumerate(shot.objects) if item.name == shot.path.follow)
    motion = object_motion(shot.objects[index], time, shot=shot, index=index)
    return following(position, motion, rotation=shot.path.follow_rotation)


def following(local: np.ndarray, motion: ObjectMotion, *, rotation: bool = True) -> np.ndarray:
    """World points (N, 3) of points given in a moving object's frame (``rotation``) or offset from its origin."""
    if not rotation:
        return motion.position + local
    return motion.position + np.einsum("nij,nj->ni", motion.frame, local)


def _object_view(
    path: CameraPath, rig: Rig, time: np.ndarray, position: np.ndarray, moving: Mapping[str, ObjectMotion],
    scale: float,
) -> tuple[np.ndarray, str] | None:
    """The points (N, 3) looked at when they move with an object, and what to call them; None otherwise."""
    if path.target_object is not None:
        return moving[path.target_object].position, f"target (object {path.target_object!r}'s origin)"
    if path.view == "look_at" and path.look_at.relative_to is not None:
        local = rig.evaluate("look_at", time)
        return following(local, moving[path.look_at.relative_to]), f"look-at (relative to {path.look_at.relative_to!r})"
    if path.view == "ahead" and path.follow is not None:
        return position + moving[path.follow].frame[:, :, 2] * scale, f"look-ahead (along {path.follow!r}'s forward)"
    return None


def _clear_of_objects(
    shot: Shot, time: np.ndarray, position: np.ndarray, moving: Mapping[str, ObjectMotion], scale: float
) -> None:
    """A CameraError when an object's origin falls on the camera at some time (its keys put it there)."""
    for index, item in enumerate(shot.objects):
        gap = np.linalg.norm(moving[item.name].position - position, axis=1)
        bad = np.flatnonzero(gap <= COINCIDENT * coincidence_scale(scale, moving[item.name].position, position))
        if bad.size:
            at = float(time[bad[0]])
            raise CameraError(f"at {at:.3f} s objects[{index}] ({item.name!r}) is on the camera: its origin "
                              f"{moving[item.name].position[bad[0]].tolist()} is the camera position (check "
                              f"objects[{index}].position and path.position keys near that time)")
def _bank(roll: np.ndarray) -> np.ndarray:
    """Rotations (N, 3, 3) about the camera's view by roll degrees, positive banking right (R_z(-roll))."""
    c, s = np.cos(np.radians(roll)), np.sin(np.radians(roll))
    bank = np.zeros((len(roll), 3, 3))
    bank[:, 0, 0], bank[:, 0, 1], bank[:, 1, 0], bank[:, 1, 1], bank[:, 2, 2] = c, s, -s, c, 1.0
    return bank


def orbit_shot(
    bounds: np.ndarray,
    *,
    source: Path,
    scene: Scene | Mapping[str, object],
    keys: int = 8,
    elevation: float = 20.0,
    margin: float = 1.15,
    fov: float = 50.0,
    duration: float = 6.0,
    fps: float = 30.0,
    size: tuple[int, int] = (1280, 720),
    distance: float | None = None,
) -> Shot:
    """The automatic orbit: a closed constant-speed loop of ``keys`` keys around the centre of ``bounds``.

    bounds : (2, 3) float, the scene's axis-aligned box (min, max)
    source : the (would-be) spec file; the output folder defaults to ``renders/<stem>`` beside it
    scene : the scene to film (a :class:`Scene` or its fields)
    elevation : degrees above the horizon; margin : distance factor beyond the bounding sphere filling the view
    distance : the keys' distance from the centre instead (:func:`flythrough.animation.orbit.framed_orbit` measures it)
    """
    bounds = np.asarray(bounds, dtype=np.float64)
    if bounds.shape != (2, 3) or not np.isfinite(bounds).all() or (bounds[1] < bounds[0]).any():
        raise CameraError(f"bounds must be a finite (2, 3) array [min, max], got {bounds.tolist()}")
    fields = scene.model_dump(exclude_none=True) if isinstance(scene, Scene) else dict(scene)
    up = np.asarray(fields.get("up", (0.0, 1.0, 0.0)), dtype=np.float64)
    up /= np.linalg.norm(up)
    centre = bounds.mean(axis=0)
    radius = max(0.5 * float(np.linalg.norm(bounds[1] - bounds[0])), 1e-6)
    width, height = size
    half = math.radians(fov) / 2 if width >= height else math.atan(math.tan(math.radians(fov) / 2) * width / height)
    distance = margin * radius / math.sin(half) if distance is None else float(distance)
    e1 = unit_perpendicular(up)
    e2 = np.cross(e1, up)
    angles = 2 * np.pi * np.arange(keys) / keys
    lift = math.radians(elevation)
    ring = -np.cos(angles)[:, None] * e1 + np.sin(angles)[:, None] * e2
    points = centre + distance * (math.cos(lift) * ring + math.sin(lift) * up)
    data = {
        "scene": fields,
        "output": {"width": width, "height": height, "fps": fps, "duration": duration},
        "camera": {"fov": fov},
        "path": {
            "closed": True,
            "timing": "constant",
            "target": centre.tolist(),
            "position": {"kind": "catmull-rom", "keys": points.tolist()},
        },
    }
    return parse_spec(data, source=Path(source))

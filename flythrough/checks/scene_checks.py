"""A shot against its scene: clearance along the path, crossings, inside intervals, occlusion, near-plane cuts.

Sampling rule: the path is sampled at every frame and at ``m`` equal sub-steps in time between frames, ``m``
the smallest power of two (at most :data:`MAX_SUBSTEPS`) for which every chord between consecutive samples
stays within :data:`CHORD_FRACTION` of its frame-to-frame step of the curve (measured at the chord's middle).
Each chord is tested as a segment against every triangle (both ways, so entry and exit in one step are both
found), so the polyline misses no surface at all; the curve can differ from it only by that 1 % of a step,
so only a feature thinner than 1 % of the frame-to-frame step can slip between them. Clearance and "inside" are
measured at every sample; clearance between samples is at least the sampled value minus half a sub-step.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from flythrough.animation.camera import Poses, camera_positions, shot_poses, shot_times
from flythrough.animation.rig import Rig
from flythrough.animation.runs import true_runs
from flythrough.checks.collide import Collider
from flythrough.checks.geometry import Geometry
from flythrough.scene.clip import clip_planes
from flythrough.spec import Shot

#: The chord of a sub-step may leave the curve by at most this fraction of the frame-to-frame step.
CHORD_FRACTION = 0.01
MAX_SUBSTEPS = 64


@dataclass(frozen=True)
class Interval:
    """A stretch of the shot with one problem. kind: "crossing", "inside", "clearance", "occlusion", "near";
    times in seconds, frames indices into the shot, mesh the mesh (node) name involved (None: none)."""

    kind: str
    start_time: float
    end_time: float
    start_frame: int
    end_frame: int
    mesh: str | None

    def as_dict(self) -> dict:
        return {"kind": self.kind, "start_time": self.start_time, "end_time": self.end_time,
                "start_frame": self.start_frame, "end_frame": self.end_frame, "mesh": self.mesh}


@dataclass(frozen=True)
class SceneCheck:
    """What :func:`check_shot` found. frame_clearance (N,) per frame (inf: no geometry); near (N,) the near
    planes the renderer uses; the minimum over every sample with its time, frame, nearest position key and
    mesh; problems as intervals; ``errors`` and ``warnings`` the messages under the spec's policy."""

    frame_clearance: np.ndarray
    near: np.ndarray
    far: np.ndarray
    min_clearance: float
    min_time: float
    min_frame: int
    min_key: int
    min_mesh: str | None
    substeps: int
    collisions: tuple[Interval, ...]
    occlusions: tuple[Interval, ...]
    near_cuts: tuple[Interval, ...]
    errors: tuple[str, ...]
    warnings: tuple[str, ...]


def sample_times(shot: Shot, rig: Rig) -> tuple[np.ndarray, int]:
    """Seconds of every sample (the frames and ``m`` sub-steps between them; a loop also its return to the
    start) and ``m``, by the module's sampling rule."""
    frames = shot_times(shot)
    if shot.path.closed:
        frames = np.append(frames, shot.output.duration)
    if len(frames) == 1:
        return frames, 1
    step = np.linalg.norm(np.diff(camera_positions(shot, frames, rig=rig), axis=0), axis=1)
    slack = 1e-12 * max(float(step.max()), 1.0)
    m = 1
    while True:
        fine = np.concatenate([frames[:-1, None] + np.diff(frames)[:, None] * np.arange(m) / m,
                               [[frames[-1]]]], axis=None) if m > 1 else frames
        if m >= MAX_SUBSTEPS:
            return fine, m
        points = camera_positions(shot, fine, rig=rig)
        middle = camera_positions(shot, 0.5 * (fine[:-1] + fine[1:]), rig=rig)
        deviation = np.linalg.norm(middle - 0.5 * (points[:-1] + points[1:]), axis=1)
        if (deviation <= CHORD_FRACTION * np.repeat(step, m) + slack).all():
            return fine, m
        m *= 2


def check_shot(
    shot: Shot, geometry: Geometry, *, collider: Collider | None = None, poses: Poses | None = None,
    aspect: float | None = None,
) -> SceneCheck:
    """Measure the shot's path against the scene's geometry (its ``collider`` when already built) and judge it
    by the spec's policies."""
    poses = shot_poses(shot) if poses is None else poses
    if shot.path.sampler is not None:
        return _views_check(shot, geometry, collider or Collider(geometry), poses, aspect=aspect)
    rig = Rig(shot.path, duration=shot.output.duration, world_up=shot.scene.up)
    collider = Collider(geometry) if collider is None else collider
    times, m = sample_times(shot, rig)
    position = camera_positions(shot, times, rig=rig)
    count = len(poses)
    frame_of = _frame_index(shot, count)
    clearance, nearest, inside = collider.measure(position)
    frame_clearance = clearance[: count * m : m][:count]

    def name(k: int) -> str | None:
        return geometry.names[k] if k >= 0 else None

    collisions = _crossings(collider, times, position, frame_of, name)
    collisions += _runs("inside", inside >= 0, inside, times, frame_of, name)
    wanted = shot.camera.clearance
    if wanted > 0:
        close = (clearance < wanted) & (inside < 0)
        collisions.extend(_runs("clearance", close, nearest, times, frame_of, name))
    collisions.sort(key=lambda interval: interval.start_time)

    occlusions: list[Interval] = []
    if shot.path.view not in ("ahead", "orientation") or shot.path.look_ahead > 0:  # a point is looked at
        blocked, blocker = collider.blocked(poses.position, poses.look_at)
        occlusions = _runs("occlusion", blocked, blocker, poses.time, frame_of, name)

    aspect = aspect or shot.output.width / shot.output.height
    bounds = _bounds(geometry, poses.position)
    near, far = clip_planes(bounds, poses.position, near=shot.camera.near, far=shot.camera.far,
                            clearance=frame_clearance, fov=poses.fov, aspect=aspect)
    cuts = _runs("near", frame_clearance < near, np.full(count, -1), poses.time, frame_of, name)

    lowest = int(np.argmin(clearance))
    keys = np.asarray(shot.path.position.keys)
    return SceneCheck(
        frame_clearance=frame_clearance, near=near, far=far,
        min_clearance=float(clearance[lowest]), min_time=float(times[lowest]), min_frame=frame_of(times[lowest]),
        min_key=int(np.argmin(np.linalg.norm(keys - position[lowest], axis=1))), min_mesh=name(int(nearest[lowest])),
        substeps=m, collisions=tuple(collisions), occlusions=tuple(occlusions), near_cuts=tuple(cuts),
        **_judge(shot, rig, collisions, occlusions, cuts, frame_clearance, near),
    )  # fmt: skip


def _views_check(shot: Shot, geometry: Geometry, collider: Collider, poses: Poses, *,
                 aspect: float | None) -> SceneCheck:
    """A sampler shot's views, each on its own (no path between them): clearance, inside a closed mesh (judged
    by ``path.collisions``; with ``camera.clearance`` the sampler has already left such views out), near cuts."""
    clearance, nearest = collider.clearance(poses.position)
    inside = collider.inside(poses.position)
    near, far = clip_planes(_bounds(geometry, poses.position), poses.position, near=shot.camera.near,
                            far=shot.camera.far, clearance=clearance, fov=poses.fov,
                            aspect=aspect or shot.output.width / shot.output.height)
    name = {k: geometry.names[k] for k in set(inside.tolist()) | set(nearest.tolist()) if k >= 0}
    found = [f"view {k} at {np.round(poses.position[k], 6).tolist()} is inside mesh {name[inside[k]]!r}"
             for k in np.flatnonzero(inside >= 0)]
    cuts = [f"view {k}: the near plane cuts geometry open (clearance {clearance[k]:.4g} < near {near[k]:.4g})"
            for k in np.flatnonzero(clearance < near)]
    lowest = int(np.argmin(clearance))
    collisions = tuple(Interval("inside", float(poses.time[k]), float(poses.time[k]), int(k), int(k),
                                name[inside[k]]) for k in np.flatnonzero(inside >= 0))
    return SceneCheck(
        frame_clearance=clearance, near=near, far=far, min_clearance=float(clearance[lowest]),
        min_time=float(poses.time[lowest]), min_frame=lowest, min_key=lowest, min_mesh=name.get(int(nearest[lowest])),
        substeps=1, collisions=collisions, occlusions=(), near_cuts=(),
        errors=tuple(found if shot.path.collisions == "error" else ()),
        warnings=tuple((found if shot.path.collisions == "warn" else []) + cuts),
    )  # fmt: skip


def _bounds(geometry: Geometry, positions: np.ndarray) -> np.ndarray:
    every = np.concatenate([geometry.vertices, geometry.points])
    if not len(every):
        every = positions
    return np.array([every.min(axis=0), every.max(axis=0)])


def _frame_index(shot: Shot, count: int):
    """seconds -> the index of the nearest frame (a loop's return to the start is frame 0)."""
    step = shot.output.duration / (count if shot.path.closed else max(count - 1, 1))

    def frame(time: float) -> int:
        index = round(time / step) if step > 0 else 0
        return index % count if shot.path.closed else min(max(index, 0), count - 1)

    return frame


def _crossings(collider: Collider, times: np.ndarray, position: np.ndarray, frame_of, name) -> list[Interval]:
    """Each surface met by a chord (either way round), as an instant; hits on the same component less than
    one sub-step apart are one interval."""
    events = []
    for start, end, forward in ((position[:-1], position[1:], True), (position[1:], position[:-1], False)):
        fraction, component = collider.first_hit(start, end)
        for j in np.flatnonzero(np.isfinite(fraction)):
            f = fraction[j] if forward else 1.0 - fraction[j]
            events.append((float(times[j] + f * (times[j + 1] - times[j])), int(component[j])))
    events.sort()
    step = float(np.diff(times).max()) if len(times) > 1 else 0.0
    merged: list[list] = []
    for time, component in events:
        if merged and merged[-1][2] == component and time - merged[-1][1] <= step * (1 + 1e-9):
            merged[-1][1] = time
        else:
            merged.append([time, time, component])
    return [Interval("crossing", a, b, frame_of(a), frame_of(b), name(k)) for a, b, k in merged]


def _runs(kind: str, mask: np.ndarray, component: np.ndarray, times: np.ndarray, frame_of, name) -> list[Interval]:
    """Intervals of consecutive samples where ``mask`` holds (split where the component changes)."""
    intervals = []
    for start, stop in true_runs(mask, by=component):
        a, b = float(times[start]), float(times[stop - 1])
        intervals.append(Interval(kind, a, b, frame_of(a), frame_of(b), name(int(component[start]))))
    return intervals


def describe(interval: Interval, rig: Rig) -> str:
    """One line: what happens, when (seconds, frames) and between which position keys."""
    keys = re.findall(r"\d+", rig.keys_at("position", interval.start_time))
    where = f"position keys {keys[0]} and {keys[1]}" if keys else "position keys"
    mesh = f" {interval.mesh!r}" if interval.mesh else ""
    frames = (f"frame {interval.start_frame}" if interval.start_frame == interval.end_frame
              else f"frames {interval.start_frame}-{interval.end_frame}")
    if f"{interval.start_time:.2f}" == f"{interval.end_time:.2f}":
        when = f"at t = {interval.start_time:.2f} s ({frames}, between {where})"
    else:
        when = f"from t = {interval.start_time:.2f} s to {interval.end_time:.2f} s ({frames}, from {where})"
    what = {
        "crossing": f"camera crosses a surface of mesh{mesh}",
        "inside": f"camera inside mesh{mesh}",
        "clearance": f"camera closer than the clearance to mesh{mesh}",
        "occlusion": f"the look-at point is hidden behind mesh{mesh}",
        "near": "the near plane cuts geometry open",
    }[interval.kind]
    return f"{what} {when}"


def _touching(intervals: list[Interval]) -> list[list[Interval]]:
    """Intervals in runs of consecutive frames (one behind the other: one stretch behind several meshes)."""
    groups: list[list[Interval]] = []
    for interval in sorted(intervals, key=lambda i: i.start_time):
        if groups and interval.start_frame <= groups[-1][-1].end_frame + 1:
            groups[-1].append(interval)
        else:
            groups.append([interval])
    return groups


def _hidden(group: list[Interval], rig: Rig) -> str:
    """One line for a stretch in which the look-at point is hidden, naming up to three meshes and the count."""
    first, last = group[0], max(group, key=lambda i: i.end_frame)
    whole = Interval("occlusion", first.start_time, max(i.end_time for i in group), first.start_frame,
                     last.end_frame, first.mesh)
    text = describe(whole, rig)
    names = list(dict.fromkeys(i.mesh for i in group if i.mesh))
    if len(names) > 1:
        shown = ", ".join(repr(n) for n in names[:3]) + (f" and {len(names) - 3} more" if len(names) > 3 else "")
        text = text.replace(f"mesh {first.mesh!r}", f"meshes {shown}", 1)
    count = whole.end_frame - whole.start_frame + 1
    return f"{text}: {count} frame{'s' if count > 1 else ''}"


def _judge(shot: Shot, rig: Rig, collisions: list[Interval], occlusions: list[Interval], cuts: list[Interval],
           clearance: np.ndarray, near: np.ndarray) -> dict[str, tuple[str, ...]]:
    """The messages: collisions and clearance violations by ``path.collisions``; occlusion and cuts warn."""
    policy = shot.path.collisions
    found = [describe(c, rig) for c in collisions]
    if shot.camera.clearance > 0:
        found = [f"{text} (camera.clearance = {shot.camera.clearance:g})" if "clearance" in text else text
                 for text in found]
    errors = found if policy == "error" else []
    warnings = found if policy == "warn" else []
    warnings += [_hidden(group, rig) for group in _touching(occlusions)]
    for cut in cuts:
        frames = slice(cut.start_frame, cut.end_frame + 1)
        detail = (f"clearance {np.min(clearance[frames]):.4g} < near {np.max(near[frames]):.4g}"
                  + ("; lower camera.near or leave it out" if shot.camera.near is not None else ""))
        warnings.append(f"{describe(cut, rig)}: {detail}")
    return {"errors": tuple(errors), "warnings": tuple(warnings)}


def finite(value: float) -> float | None:
    """A number for JSON: None for inf (no geometry)."""
    return value if math.isfinite(value) else None


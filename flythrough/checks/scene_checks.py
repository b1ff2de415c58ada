"""A shot against its scene: clearance along the path, crossings, inside intervals, occlusion, near-plane cuts;
the same against every moving object, and the objects against the static scene.

The path is sampled by :mod:`flythrough.checks.sampling`'s rule (every frame and ``m`` sub-steps between
frames); the moving objects are measured at the same samples, each in its own frame
(:mod:`flythrough.checks.moving`), so the camera collides with an object only where both are at once.
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from flythrough.animation.camera import Poses, camera_positions, shot_poses
from flythrough.animation.rig import Rig
from flythrough.animation.runs import true_runs
from flythrough.checks.collide import Collider
from flythrough.checks.geometry import Geometry
from flythrough.checks.moving import MovingObject, scene_contacts, stretch, to_local
from flythrough.checks.sampling import MAX_SUBSTEPS, fine_times, sample_times
from flythrough.errors import InputError
from flythrough.scene.clip import clip_planes
from flythrough.spec import Shot


@dataclass(frozen=True)
class Interval:
    """A stretch of the shot with one problem. kind: "crossing", "inside", "clearance", "occlusion", "near",
    "intersection" (a moving object through a static mesh); times in seconds, frames indices into the shot, mesh
    the mesh (node) name involved (None: none), object the moving object's name (None: the static scene; for a
    moving object ``mesh`` names its part)."""

    kind: str
    start_time: float
    end_time: float
    start_frame: int
    end_frame: int
    mesh: str | None
    object: str | None = None

    def as_dict(self) -> dict:
        return {"kind": self.kind, "start_time": self.start_time, "end_time": self.end_time,
                "start_frame": self.start_frame, "end_frame": self.end_frame, "mesh": self.mesh,
                "object": self.object}


@dataclass(frozen=True)
class SceneCheck:
    """What :func:`check_shot` found. frame_clearance (N,) per frame to the static scene and every moving object
    (inf: no geometry); near (N,) the near planes the renderer uses; the minimum over every sample with its time,
    frame, nearest position key, mesh and object (None: the static scene); problems as intervals (intersections:
    moving objects through static meshes); ``errors`` and ``warnings`` the messages under the spec's policy."""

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
    min_object: str | None = None
    intersections: tuple[Interval, ...] = ()


def check_shot(
    shot: Shot, geometry: Geometry, *, collider: Collider | None = None, poses: Poses | None = None,
    aspect: float | None = None, objects: Sequence[MovingObject] = (),
) -> SceneCheck:
    """Measure the shot's path against the scene's static geometry (its ``collider`` when already built) and
    every moving object (their transforms at :func:`~flythrough.checks.sampling.fine_times`), and judge it by
    the spec's policies."""
    poses = shot_poses(shot) if poses is None else poses
    objects = tuple(objects)
    expected = len(fine_times(shot)) if objects else 0
    for item in objects:
        if item.transform.shape != (expected, 4, 4):
            raise InputError(f"object {item.name!r}: {item.transform.shape} transforms for the checks; expected "
                             f"({expected}, 4, 4), one at every time of fine_times")
    collider = Collider(geometry) if collider is None else collider
    if shot.path.sampler is not None:
        return _views_check(shot, geometry, collider, poses, objects, aspect=aspect)
    rig = Rig(shot.path, duration=shot.output.duration, world_up=shot.scene.up)
    times, m = sample_times(shot, rig, objects)
    placed = [item.transform[:: MAX_SUBSTEPS // m] for item in objects]
    position = camera_positions(shot, times, rig=rig)
    count = len(poses)
    frame_of = _frame_index(shot, count)
    clearance, nearest, inside = collider.measure(position)

    def name(k: int) -> str | None:
        return geometry.names[k] if k >= 0 else None

    collisions = _crossings(collider, times, position, frame_of, name)
    collisions += _runs("inside", inside >= 0, inside, times, frame_of, name)
    wanted = shot.camera.clearance
    if wanted > 0:
        close = (clearance < wanted) & (inside < 0)
        collisions.extend(_runs("clearance", close, nearest, times, frame_of, name))
    nearest_name = np.array([name(int(k)) for k in nearest], dtype=object)
    owner = np.full(len(times), None, dtype=object)
    for item, transform in zip(objects, placed, strict=True):
        found, distance, part = _against_object(item, transform, times, position, frame_of, wanted)
        collisions.extend(found)
        closer = distance < clearance
        clearance = np.where(closer, distance, clearance)
        nearest_name[closer], owner[closer] = part[closer], item.name
    collisions.sort(key=lambda interval: interval.start_time)
    frame_clearance = clearance[: count * m : m][:count]
    intersections = _intersections(collider, objects, placed, times, frame_of)

    occlusions: list[Interval] = []
    if shot.path.view not in ("ahead", "orientation") or shot.path.look_ahead > 0:  # a point is looked at
        blocked, blocker = collider.blocked(poses.position, poses.look_at)
        occlusions = _runs("occlusion", blocked, blocker, poses.time, frame_of, name)

    aspect = aspect or shot.output.width / shot.output.height
    bounds = _bounds(geometry, poses.position, objects, [transform[: count * m : m] for transform in placed])
    near, far = clip_planes(bounds, poses.position, near=shot.camera.near, far=shot.camera.far,
                            clearance=frame_clearance, fov=poses.fov, aspect=aspect)
    cuts = _runs("near", frame_clearance < near, np.full(count, -1), poses.time, frame_of, name)

    lowest = int(np.argmin(clearance))
    keys = np.asarray(shot.path.position.keys)
    return SceneCheck(
        frame_clearance=frame_clearance, near=near, far=far,
        min_clearance=float(clearance[lowest]), min_time=float(times[lowest]), min_frame=frame_of(times[lowest]),
        min_key=int(np.argmin(np.linalg.norm(keys - position[lowest], axis=1))), min_mesh=nearest_name[lowest],
        min_object=owner[lowest], substeps=m, collisions=tuple(collisions), occlusions=tuple(occlusions),
        near_cuts=tuple(cuts), intersections=tuple(intersections),
        **_judge(shot, rig, collisions, occlusions, cuts, frame_clearance, near, intersections),
    )  # fmt: skip


def _against_object(
    item: MovingObject, transform: np.ndarray, times: np.ndarray, position: np.ndarray, frame_of, wanted: float
) -> tuple[list[Interval], np.ndarray, np.ndarray]:
    """The camera at ``position`` (S, 3) against one moving object at its transforms (S, 4, 4): the collisions
    naming it, the clearance to it (S,) (a lower bound in world units) and its nearest part's name (S,)."""
    local = to_local(transform, position)
    distance, nearest, inside = item.collider.measure(local)
    distance = distance * stretch(transform)
    parts = item.geometry.names

    def part(k: int) -> str | None:
        return parts[k] if k >= 0 else None

    found = _crossings(item.collider, times, local, frame_of, part)
    found += _runs("inside", inside >= 0, inside, times, frame_of, part)
    if wanted > 0:
        found += _runs("clearance", (distance < wanted) & (inside < 0), nearest, times, frame_of, part)
    names = np.array([part(int(k)) for k in nearest], dtype=object)
    return [dataclasses.replace(interval, object=item.name) for interval in found], distance, names


def _intersections(collider: Collider, objects: tuple[MovingObject, ...], placed: list[np.ndarray],
                   times: np.ndarray, frame_of) -> list[Interval]:
    """Each moving object through each static mesh, as intervals of the samples (naming both)."""
    found = []
    for item, transform in zip(objects, placed, strict=True):
        for mesh, hit in scene_contacts(collider, item, transform).items():
            for start, stop in true_runs(hit):
                a, b = float(times[start]), float(times[stop - 1])
                found.append(Interval("intersection", a, b, frame_of(a), frame_of(b), mesh, item.name))
    return sorted(found, key=lambda interval: interval.start_time)


def _views_check(shot: Shot, geometry: Geometry, collider: Collider, poses: Poses,
                 objects: tuple[MovingObject, ...], *, aspect: float | None) -> SceneCheck:
    """A sampler shot's views, each on its own (no path between them): clearance, inside a closed mesh or an
    object standing in the scene (judged by ``path.collisions``; with ``camera.clearance`` the sampler has
    already left such views out), near cuts."""
    clearance, nearest = collider.clearance(poses.position)
    inside = collider.inside(poses.position)
    name = np.array([geometry.names[k] if k >= 0 else None for k in nearest], dtype=object)
    owner = np.full(len(poses), None, dtype=object)
    held = [(k, "mesh", geometry.names[inside[k]], None) for k in np.flatnonzero(inside >= 0)]
    for item in objects:
        local = to_local(item.transform, poses.position)
        distance, part, within = item.collider.measure(local)
        distance = distance * stretch(item.transform)
        closer = distance < clearance
        clearance = np.where(closer, distance, clearance)
        name[closer] = [item.geometry.names[k] if k >= 0 else None for k in part[closer]]
        owner[closer] = item.name
        held += [(k, "object", item.name, item.geometry.names[within[k]]) for k in np.flatnonzero(within >= 0)]
    held.sort(key=lambda found: found[0])
    near, far = clip_planes(_bounds(geometry, poses.position, objects, [item.transform for item in objects]),
                            poses.position, near=shot.camera.near, far=shot.camera.far, clearance=clearance,
                            fov=poses.fov, aspect=aspect or shot.output.width / shot.output.height)
    found = [f"view {k} at {np.round(poses.position[k], 6).tolist()} is inside {what} {which!r}"
             for k, what, which, _ in held]
    cuts = [f"view {k}: the near plane cuts geometry open (clearance {clearance[k]:.4g} < near {near[k]:.4g})"
            for k in np.flatnonzero(clearance < near)]
    lowest = int(np.argmin(clearance))
    collisions = tuple(Interval("inside", float(poses.time[k]), float(poses.time[k]), int(k), int(k),
                                which if what == "mesh" else part, which if what == "object" else None)
                       for k, what, which, part in held)
    return SceneCheck(
        frame_clearance=clearance, near=near, far=far, min_clearance=float(clearance[lowest]),
        min_time=float(poses.time[lowest]), min_frame=lowest, min_key=lowest, min_mesh=name[lowest],
        min_object=owner[lowest], substeps=1, collisions=collisions, occlusions=(), near_cuts=(),
        errors=tuple(found if shot.path.collisions == "error" else ()),
        warnings=tuple((found if shot.path.collisions == "warn" else []) + cuts),
    )  # fmt: skip


def _bounds(geometry: Geometry, positions: np.ndarray, objects: tuple[MovingObject, ...] = (),
            placed: Sequence[np.ndarray] = ()) -> np.ndarray:
    """(2, 3) bounds of the static geometry and every object's box at its transforms (N, 4, 4) (the cameras'
    positions when there is no geometry at all)."""
    moved = [(np.einsum("nij,kj->nki", transform[:, :3, :3], item.box) + transform[:, None, :3, 3]).reshape(-1, 3)
             for item, transform in zip(objects, placed, strict=True) if len(item.geometry.vertices)]
    every = [geometry.bounds] if len(geometry.vertices) or len(geometry.points) else []
    every = np.concatenate([*every, *moved]) if every or moved else positions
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
    """One line: what happens, to which mesh or moving object, when (seconds, frames) and between which
    position keys of the camera (an object's pass through a mesh: when only)."""
    keys = re.findall(r"\d+", rig.keys_at("position", interval.start_time))
    where = f"position keys {keys[0]} and {keys[1]}" if keys else "position keys"
    frames = (f"frame {interval.start_frame}" if interval.start_frame == interval.end_frame
              else f"frames {interval.start_frame}-{interval.end_frame}")
    keyed = interval.kind != "intersection"
    if f"{interval.start_time:.2f}" == f"{interval.end_time:.2f}":
        when = f"at t = {interval.start_time:.2f} s ({frames}{f', between {where}' if keyed else ''})"
    else:
        when = (f"from t = {interval.start_time:.2f} s to {interval.end_time:.2f} s "
                f"({frames}{f', from {where}' if keyed else ''})")
    mesh = f" {interval.mesh!r}" if interval.mesh else ""
    thing = f"object {interval.object!r}" if interval.object else f"mesh{mesh}"
    what = {
        "crossing": f"camera crosses a surface of {thing}",
        "inside": f"camera inside {thing}",
        "clearance": f"camera closer than the clearance to {thing}",
        "occlusion": f"the look-at point is hidden behind {thing}",
        "near": "the near plane cuts geometry open",
        "intersection": f"object {interval.object!r} passes through mesh{mesh}",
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
           clearance: np.ndarray, near: np.ndarray, intersections: list[Interval]) -> dict[str, tuple[str, ...]]:
    """The messages: collisions and clearance violations by ``path.collisions``; occlusion, cuts and objects
    passing through the static scene warn."""
    policy = shot.path.collisions
    wanted = f" (camera.clearance = {shot.camera.clearance:g})"
    found = [describe(c, rig) + (wanted if c.kind == "clearance" else "") for c in collisions]
    errors = found if policy == "error" else []
    warnings = found if policy == "warn" else []
    warnings += [_hidden(group, rig) for group in _touching(occlusions)]
    for cut in cuts:
        frames = slice(cut.start_frame, cut.end_frame + 1)
        detail = (f"clearance {np.min(clearance[frames]):.4g} < near {np.max(near[frames]):.4g}"
                  + ("; lower camera.near or leave it out" if shot.camera.near is not None else ""))
        warnings.append(f"{describe(cut, rig)}: {detail}")
    warnings += [describe(hit, rig) for hit in intersections]
    return {"errors": tuple(errors), "warnings": tuple(warnings)}


def finite(value: float) -> float | None:
    """A number for JSON: None for inf (no geometry)."""
    return value if math.isfinite(value) else None


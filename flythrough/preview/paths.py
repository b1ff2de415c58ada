"""``preview SPEC``: the camera path and what it looks at, in top, side and front projections and in 3-D.

Everything drawn comes from the renderer's own functions: the paths are :func:`~flythrough.animation.camera.poses_at`
sampled densely over the shot, the frame dots and frusta are :func:`~flythrough.animation.camera.shot_poses`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from matplotlib import colormaps
from matplotlib.axes import Axes
from matplotlib.cm import ScalarMappable
from matplotlib.collections import LineCollection
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from flythrough.animation.camera import Poses, poses_at, shot_poses
from flythrough.curves import INTERPOLATING
from flythrough.errors import FlythroughError
from flythrough.preview.backdrop import SceneBackdrop
from flythrough.preview.figure import DEFAULT_SIZE, new_figure
from flythrough.preview.timing import timing_label
from flythrough.spec import Shot

#: Samples along the whole shot for the drawn paths.
SAMPLES = 1500
#: About this many camera frusta are drawn, evenly spread over the frames.
FRUSTA = 14
#: About this many forward axes are drawn along each object's path.
AXES = 10
#: Frustum depth as a fraction of the drawing's size.
FRUSTUM_DEPTH = 0.045

_POSITION = "#1f5fa8"
_LOOK = "#d1495b"
_OBJECT = "#2a9d4b"
_BOX = "0.45"
_TIME = colormaps["viridis"]

#: Axis (index, sign) pairs, horizontal and vertical, of each orthographic view in the frame of the world up.
View = tuple[tuple[int, int], tuple[int, int]]


@dataclass(frozen=True)
class PathData:
    """What :func:`path_figure` draws.

    path : (M, 3) float, camera position over the shot (M samples, time 0 -> duration)
    look_path : (M, 3) float or None, the look-at point over the shot when it moves on keys of its own
    keys, look_keys : (n, 3) / (k, 3) float, the position and look-at keys (look_keys None without keys)
    target : (3,) float or None, a fixed target
    control_polygon : bool, whether the keys are an approximating family's control points
    frames : the shot's poses, one per frame
    frusta : (f,) int, indices of the frames drawn with a frustum
    corners : (f, 4, 3) float, far corners of each frustum drawn (apex: the frame's position)
    bounds : (2, 3) float or None, the scene's bounding box
    objects : each animated object's origin over the shot (M, 3), and at ``AXES`` spread samples its origin
        and forward direction ((a, 3), (a, 3)), by name
    """

    path: np.ndarray
    look_path: np.ndarray | None
    keys: np.ndarray
    look_keys: np.ndarray | None
    target: np.ndarray | None
    control_polygon: bool
    frames: Poses
    frusta: np.ndarray
    corners: np.ndarray
    bounds: np.ndarray | None
    closed: bool
    duration: float
    objects: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] = field(default_factory=dict)


def path_data(shot: Shot, *, bounds: np.ndarray | None = None) -> PathData:
    """The data of the path preview. bounds : (2, 3) scene bounds, or None to draw without them."""
    frames = shot_poses(shot)
    dense = poses_at(shot, np.linspace(0.0, shot.output.duration, SAMPLES))
    path = shot.path
    # Keys in a moving object's frame have no place in the world drawing; the paths they make are drawn.
    keys = np.asarray(path.position.keys, dtype=np.float64) if path.follow is None else np.zeros((0, 3))
    relative = path.look_at is not None and path.look_at.relative_to is not None
    look_keys = np.asarray(path.look_at.keys, dtype=np.float64) if path.look_at and not relative else None
    target = np.asarray(path.target, dtype=np.float64) if isinstance(path.target, tuple) else None
    objects = _object_paths(shot, dense.time)
    keyed_look = path.view == "look_at" or path.target_object is not None
    moving = [part for trail, origin, _ in objects.values() for part in (trail, origin)]
    extent = np.concatenate([dense.position, keys, *moving] + ([bounds] if bounds is not None else []))
    size = float(np.ptp(extent, axis=0).max()) or 1.0
    frusta = spread_frames(frames.position, FRUSTA)
    aspect = shot.output.width / shot.output.height
    corners = frustum_corners(frames.camera_to_world[frusta], frames.fov[frusta], aspect, FRUSTUM_DEPTH * size)
    return PathData(
        path=dense.position,
        look_path=dense.look_at if keyed_look and np.ptp(dense.look_at, axis=0).max() > 0 else None,
        keys=keys,
        look_keys=look_keys,
        target=target,
        control_polygon=path.position.kind not in INTERPOLATING,
        frames=frames,
        frusta=frusta,
        corners=corners,
        bounds=bounds,
        closed=path.closed,
        duration=shot.output.duration,
        objects={name: (trail, origin, forward * FRUSTUM_DEPTH * size * 1.5)
                 for name, (trail, origin, forward) in objects.items()},
    )


def _object_paths(shot: Shot, time: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Each object's origin at the given times, and origin and unit forward direction at AXES spread samples."""
    if not shot.objects:
        return {}
    from flythrough.animation.objects import object_motions

    result = {}
    for name, motion in object_motions(shot, time).items():
        chosen = spread_frames(motion.position, AXES)
        result[name] = (motion.position, motion.position[chosen], motion.frame[chosen, :, 2])
    return result


def spread_frames(position: np.ndarray, count: int) -> np.ndarray:
    """Indices of about ``count`` frames evenly spread along the path travelled (in frames if it stands still).

    position : (N, 3) float, the frames' positions. Spreading by distance keeps frusta apart where an eased
    camera lingers.
    """
    travelled = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(position, axis=0), axis=1))])
    if travelled[-1] > 0.0:
        chosen = np.searchsorted(travelled, np.linspace(0.0, travelled[-1], count))
    else:
        chosen = np.linspace(0, len(position) - 1, count).round().astype(np.intp)
    return np.unique(np.clip(chosen, 0, len(position) - 1))


def frustum_corners(camera_to_world: np.ndarray, fov: np.ndarray, aspect: float, depth: float) -> np.ndarray:
    """The four corners, ``(N, 4, 3)``, of each camera's view rectangle ``depth`` in front of it.

    camera_to_world : (N, 4, 4) float, OpenGL (looks along -Z); fov : (N,) float, vertical degrees
    """
    half_height = depth * np.tan(np.radians(fov) / 2.0)
    signs = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])  # (right, up) of each corner
    right, up, back, origin = (camera_to_world[:, :3, k] for k in range(4))
    offsets = (signs[None, :, 0, None] * (half_height * aspect)[:, None, None] * right[:, None]
               + signs[None, :, 1, None] * half_height[:, None, None] * up[:, None])
    return origin[:, None] - depth * back[:, None] + offsets


def world_views(up: np.ndarray) -> dict[str, View]:
    """Top, front and side views for a world up (its dominant axis), as (axis, sign) horizontal and vertical.

    With +Y up: top is x right and z towards the viewer (down the page), front is x right and y up, side (from
    the right) is -z right and y up: a right-handed world seen as an architect draws it.
    """
    up = np.asarray(up, dtype=np.float64)
    a = int(np.argmax(np.abs(up)))
    up_sign = 1 if up[a] > 0 else -1
    r = 0 if a != 0 else 1
    b = 3 - a - r
    # back = right x up; the Levi-Civita sign of (r, a, b) says which way it points.
    back_sign = up_sign * int(np.sign(np.linalg.det(np.eye(3)[[r, a, b]])))
    return {
        "top": ((r, 1), (b, -back_sign)),
        "front": ((r, 1), (a, up_sign)),
        "side": ((b, -back_sign), (a, up_sign)),
    }


def path_figure(shot: Shot, *, size: tuple[int, int] = DEFAULT_SIZE, bounds: np.ndarray | None = None,
                backdrop: SceneBackdrop | None = None) -> Figure:
    """Top, front and side projections and a 3-D view of the camera path, its look-at and its frusta;
    with a backdrop (entered) the projections show the scene itself behind the path."""
    data = path_data(shot, bounds=bounds)
    views = world_views(shot.scene.up)
    figure = new_figure(size)
    # Third-angle layout: the top view above the front view, the side view right of it, each sized by its extent.
    everything = _extent_points(data)
    spread = np.maximum(np.ptp(everything, axis=0), 1e-9 * max(float(np.ptp(everything, axis=0).max()), 1.0))
    (right, _), (back, _) = views["top"]
    up = views["front"][1][0]
    widths = np.clip([spread[right], spread[back]] / max(spread[right], spread[back]), 0.45, 1.0)
    heights = np.clip([spread[back], spread[up]] / max(spread[back], spread[up]), 0.45, 1.0)
    grid = figure.add_gridspec(2, 2, width_ratios=widths, height_ratios=heights)
    norm = Normalize(0.0, data.duration or 1.0)
    for cell, name in zip(((0, 0), (1, 0), (1, 1)), ("top", "front", "side"), strict=True):
        ax = figure.add_subplot(grid[cell])
        _draw_view(ax, data, views[name], norm)
        if backdrop is not None:
            backdrop.draw(ax, views[name], name)
        ax.set_title(f"{name} view", fontsize=11, fontweight="bold")
    ax3 = figure.add_subplot(grid[0, 1], projection="3d")
    _draw_3d(ax3, data, views, norm)
    figure.colorbar(ScalarMappable(norm=norm, cmap=_TIME), ax=figure.axes, shrink=0.6, pad=0.01, label="time (s)")
    handles, labels = figure.axes[0].get_legend_handles_labels()
    figure.legend(handles, labels, loc="outside lower center", ncols=len(labels), fontsize=9, frameon=False)
    name = shot.source.name if shot.source else "shot"
    figure.suptitle(
        f"{name}: {shot.path.position.kind} path, {'closed' if data.closed else 'open'}, {len(data.keys)} keys, "
        f"{len(data.frames)} frames over {data.duration:g} s ({timing_label(shot)})"
        + ("" if bounds is not None else "   ·   scene bounds unavailable")
        + (f"   ·   scene not drawn ({backdrop.failure})" if backdrop is not None and backdrop.failure else ""),
        fontsize=13, fontweight="bold",
    )
    return figure


def _project(points: np.ndarray, view: View) -> np.ndarray:
    """(..., 3) world points -> (..., 2) view coordinates (the axes of the view, signs left to the axes)."""
    (h, _), (v, _) = view
    return points[..., [h, v]]


def _draw_view(ax: Axes, data: PathData, view: View, norm: Normalize) -> None:
    (h, h_sign), (v, v_sign) = view
    if data.bounds is not None:
        low, high = _project(data.bounds, view)
        ax.add_patch(Rectangle(low, *(high - low), facecolor="0.93", edgecolor=_BOX, lw=1.0, ls="--", zorder=0,
                               gid="bounds", label="scene bounds"))
    ax.plot(*_project(data.path, view).T, color=_POSITION, lw=2.0, zorder=3, gid="path", label="camera path")
    if data.control_polygon:
        polygon = np.concatenate([data.keys, data.keys[:1]]) if data.closed else data.keys
        ax.plot(*_project(polygon, view).T, color=_POSITION, lw=0.9, ls=(0, (4, 3)), alpha=0.6, zorder=2,
                gid="control-polygon", label="control polygon")
    if data.target is not None:
        ax.plot(*_project(data.target, view), marker="*", ms=14, color=_LOOK, ls="none", zorder=5, gid="target",
                label="target")
    elif data.look_path is not None:
        ax.plot(*_project(data.look_path, view).T, color=_LOOK, lw=1.6, zorder=3, gid="look-path",
                label="look-at path")
    for name, (trail, origin, forward) in data.objects.items():
        ax.plot(*_project(trail, view).T, color=_OBJECT, lw=1.6, ls=(0, (6, 2)), zorder=3, gid=f"object-{name}",
                label=f"object {name!r}")
        tips = _project(origin + forward, view) - _project(origin, view)
        ax.quiver(*_project(origin, view).T, *tips.T, color=_OBJECT, angles="xy", scale_units="xy", scale=1.0,
                  width=0.004, zorder=4, gid=f"object-{name}-forward")
    if len(data.keys):
        _keys(ax, _project(data.keys, view), _POSITION, "keys", "position keys")
    if data.look_keys is not None:
        _keys(ax, _project(data.look_keys, view), _LOOK, "look-keys", "look-at keys")
    frames = _project(data.frames.position, view)
    ax.scatter(*frames.T, c=data.frames.time, cmap=_TIME, norm=norm, s=6, zorder=4, gid="frames", linewidths=0,
               label="frames")
    apex = _project(data.frames.position[data.frusta], view)
    corners = _project(data.corners, view)
    edges = np.concatenate([np.stack([np.repeat(apex[:, None], 4, axis=1), corners], axis=2).reshape(-1, 2, 2),
                            np.stack([corners, np.roll(corners, -1, axis=1)], axis=2).reshape(-1, 2, 2)])
    colours = _TIME(norm(np.tile(np.repeat(data.frames.time[data.frusta], 4), 2)))
    ax.add_collection(LineCollection(edges, colors=colours, linewidths=1.1, zorder=4, gid="frusta",
                                   label="camera frusta"))
    ax.set_aspect("equal", adjustable="datalim")
    ax.autoscale_view()
    if h_sign < 0:
        ax.invert_xaxis()
    if v_sign < 0:
        ax.invert_yaxis()
    ax.set_xlabel("xyz"[h] + ("  (decreasing →)" if h_sign < 0 else ""), fontsize=9)
    ax.set_ylabel("xyz"[v] + ("  (decreasing ↑)" if v_sign < 0 else ""), fontsize=9)
    ax.tick_params(labelsize=8)
    ax.grid(True, color="0.9", lw=0.6)
    ax.set_axisbelow(True)


def _keys(ax: Axes, points: np.ndarray, colour: str, gid: str, label: str) -> None:
    ax.plot(*points.T, ls="none", marker="o", ms=6, mfc="white", mec=colour, mew=1.6, zorder=6, gid=gid,
            label=label)
    for number, (x, y) in enumerate(points):
        ax.annotate(str(number), (x, y), xytext=(5, 5), textcoords="offset points", fontsize=8, color=colour,
                    fontweight="bold", zorder=7)


def _draw_3d(ax: Axes, data: PathData, views: dict[str, View], norm: Normalize) -> None:
    """The 3-D view with the world up vertical: plot axes (right, front, up) of the top view's frame."""
    (r, _), (b, b_sign) = views["top"]
    (a, a_sign) = views["front"][1]
    order = [r, b, a]

    def xyz(points: np.ndarray) -> list[np.ndarray]:
        return [points[..., k] for k in order]

    if data.bounds is not None:
        low, high = data.bounds
        for corner in np.array(np.meshgrid([0, 1], [0, 1], [0, 1])).reshape(3, -1).T:
            for k in range(3):
                if corner[k] == 0:
                    other = corner.copy()
                    other[k] = 1
                    segment = np.where(np.stack([corner, other]) == 1, high, low)
                    ax.plot(*xyz(segment), color=_BOX, lw=0.8, ls="--")
    ax.plot(*xyz(data.path), color=_POSITION, lw=2.0, gid="path")
    if data.target is not None:
        ax.scatter(*xyz(data.target[None]), marker="*", s=120, color=_LOOK)
    elif data.look_path is not None:
        ax.plot(*xyz(data.look_path), color=_LOOK, lw=1.4, gid="look-path")
    for trail, origin, forward in data.objects.values():
        ax.plot(*xyz(trail), color=_OBJECT, lw=1.4, ls=(0, (6, 2)))
        for start, step in zip(origin, forward, strict=True):
            ax.plot(*xyz(np.stack([start, start + step])), color=_OBJECT, lw=1.6)
    ax.scatter(*xyz(data.keys), s=30, facecolors="white", edgecolors=_POSITION, linewidths=1.5, depthshade=False)
    for apex, corners, time in zip(data.frames.position[data.frusta], data.corners, data.frames.time[data.frusta],
                                   strict=True):
        colour = _TIME(norm(time))
        ax.plot(*xyz(np.concatenate([corners, corners[:1]])), color=colour, lw=0.9)
        for corner in corners:
            ax.plot(*xyz(np.stack([apex, corner])), color=colour, lw=0.9)
    everything = _extent_points(data)
    low, high = everything.min(axis=0)[order], everything.max(axis=0)[order]
    centre, half = (low + high) / 2, max(float((high - low).max()) / 2, 1e-9)
    limits = [(c - half, c + half) for c in centre]
    if b_sign > 0:
        limits[1] = limits[1][::-1]
    if a_sign < 0:
        limits[2] = limits[2][::-1]
    ax.set_xlim(*limits[0])
    ax.set_ylim(*limits[1])
    ax.set_zlim(*limits[2])
    ax.set_box_aspect((1, 1, 1))
    ax.set_xlabel("xyz"[r], fontsize=9)
    ax.set_ylabel("xyz"[b], fontsize=9)
    ax.set_zlabel("xyz"[a], fontsize=9)
    ax.tick_params(labelsize=7)
    ax.set_title("3-D view", fontsize=11, fontweight="bold")


def _extent_points(data: PathData) -> np.ndarray:
    """Points whose bounding box every view must show, ``(k, 3)``."""
    parts = [data.path, data.keys, data.corners.reshape(-1, 3), data.look_path, data.look_keys, data.bounds]
    parts += [part for trail, origin, forward in data.objects.values() for part in (trail, origin + forward)]
    return np.concatenate([part for part in parts if part is not None])


def scene_box(shot: Shot) -> np.ndarray | None:
    """The scene's (2, 3) bounding box, or None when it cannot be loaded (the preview draws without it)."""
    try:
        from flythrough.scene.load import scene_bounds, swept_scene_bounds

        source = shot.scene.mesh if shot.scene.mesh is not None else shot.scene.builtin
        if shot.objects:
            from flythrough.animation.objects import object_transforms

            time = np.linspace(0.0, shot.output.duration, SAMPLES)
            return swept_scene_bounds(source, shot.objects, lambda rests: object_transforms(shot, time, rest=rests))
        return scene_bounds(source)
    except (ImportError, FlythroughError, OSError, ValueError):
        return None

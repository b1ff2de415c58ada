"""``preview --keys``: what the camera sees at each position key (and at the start and end): small renders.

Each panel is a real render of the shot (its scene, lights, projection, fov and clip planes) at the second the camera
passes the key, posed as the render's own frames are (:func:`~flythrough.animation.camera.poses_in_shot`). Families that
do not pass their keys (B-spline, Bézier, least-squares) show the path point nearest each key.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from flythrough.animation.camera import Poses, key_pass_times, ortho_heights, poses_at, poses_in_shot
from flythrough.animation.exposure import still_exposure
from flythrough.animation.lens import lens_of
from flythrough.preview.backdrop import shot_scene
from flythrough.spec import Shot

#: Width in pixels of each panel's render (the height follows the shot's aspect).
THUMB_WIDTH = 320
#: Panels per row of the strip.
COLUMNS = 5
#: Pixels per inch of the strip: renders are shown at their own size, labels at 9 pt.
DPI = 100
#: Samples for finding the path point nearest a key of an approximating family.
SAMPLES = 2000


@dataclass(frozen=True)
class KeyPanel:
    """One panel: its label, the second it shows and the key it belongs to (None: the start or the end)."""

    label: str
    time: float
    key: int | None


def key_panels(shot: Shot) -> list[KeyPanel]:
    """One panel per position key in time order, plus the start and the end where no key is passed then."""
    duration = shot.output.duration
    n = len(shot.path.position.keys)
    times = key_pass_times(shot)
    near = times is None
    if near:
        dense = np.linspace(0.0, duration, SAMPLES)
        path = poses_at(shot, dense).position
        keys = np.asarray(shot.path.position.keys, dtype=np.float64)
        times = dense[np.argmin(np.linalg.norm(path[None] - keys[:, None], axis=2), axis=1)]
    panels = [KeyPanel(f"{'near ' if near else ''}key {i} · {t:.2f} s", float(t), i) for i, t in
              enumerate(times[:n])]
    panels.sort(key=lambda panel: panel.time)
    tolerance = 1e-9 * max(duration, 1.0)
    if not any(abs(p.time) <= tolerance for p in panels):
        panels.insert(0, KeyPanel("start · 0.00 s", 0.0, None))
    if not shot.path.closed and not any(abs(p.time - duration) <= tolerance for p in panels):
        panels.append(KeyPanel(f"end · {duration:.2f} s", float(duration), None))
    return panels


def key_renders(shot: Shot, panels: list[KeyPanel], *, width: int = THUMB_WIDTH,
                platform: str | None = None) -> tuple[np.ndarray, Poses]:
    """RGB renders (k, height, width, 3) uint8 of the panels, and their poses: each a frame as ``render`` draws it
    (:func:`~flythrough.render.frame.render_frame`), through the shot's projection, without blur or depth of field."""
    from flythrough.gl.offscreen import Offscreen
    from flythrough.render.frame import render_frame
    from flythrough.render.job import RenderJob
    from flythrough.scene.clip import clip_planes

    aspect = shot.output.width / shot.output.height
    height = max(1, round(width / aspect))
    times = np.array([p.time for p in panels])
    poses = poses_in_shot(shot, times)
    heights = ortho_heights(shot, times)
    exposure = still_exposure(poses.camera_to_world, poses.fov)
    if heights is not None:
        exposure = dataclasses.replace(exposure, ortho_height=heights[:, None])
    loaded = shot_scene(shot)
    near, far = clip_planes(loaded.bounds, poses.position, near=shot.camera.near, far=shot.camera.far, fov=poses.fov,
                            aspect=aspect)
    job = RenderJob(scene=loaded, poses=poses.camera_to_world, fov=poses.fov, near=near, far=far, width=width,
                    height=height, exposure=exposure, lens=lens_of(shot.camera), ortho_height=heights)
    images = np.empty((len(panels), height, width, 3), dtype=np.uint8)
    with Offscreen(width, height, platform=platform) as gl:
        for i in range(len(panels)):
            images[i] = render_frame(job, gl, i).color
    return images, poses


def key_strip_figure(shot: Shot, *, width: int = THUMB_WIDTH, platform: str | None = None) -> Figure:
    """The strip of key renders, each titled with its key index and time, rows of :data:`COLUMNS`."""
    panels = key_panels(shot)
    images, _ = key_renders(shot, panels, width=width, platform=platform)
    columns = min(COLUMNS, len(panels))
    rows = math.ceil(len(panels) / columns)
    height, thumb = images.shape[1], images.shape[2]
    figure = Figure(figsize=((columns * (thumb + 16) + 16) / DPI, (rows * (height + 34) + 44) / DPI), dpi=DPI,
                    layout="constrained", facecolor="white")
    FigureCanvasAgg(figure)
    grid = figure.add_gridspec(rows, columns)
    for number, (panel, image) in enumerate(zip(panels, images, strict=True)):
        ax = figure.add_subplot(grid[number // columns, number % columns])
        ax.imshow(image, interpolation="nearest")
        ax.set_title(panel.label, fontsize=9, fontweight="bold" if panel.key is not None else "normal")
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_gid(f"panel-{number}")
    name = shot.source.name if shot.source else "shot"
    figure.suptitle(f"{name}: the view at each position key ({len(shot.path.position.keys)} keys, "
                    f"{shot.output.duration:g} s)", fontsize=11, fontweight="bold")
    return figure

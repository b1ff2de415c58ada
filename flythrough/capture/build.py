"""A capture -> spec data (as TOML gives it): one key per camera, or a few keys fitted by least squares.

:func:`per_camera` reproduces the capture: camera i is key i (and frame i) of the position, of look-at points
one unit along each view and of up points one unit along each camera's up (the lecture's p + z and p + y).
:func:`fitted` smooths it (see :mod:`~flythrough.capture.fit`) and re-paces it at constant speed; what it was
fitted from and how far the fit lies from the captured positions go into the header the CLI writes on top.
"""

from __future__ import annotations

import textwrap
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from flythrough.capture import Capture
from flythrough.capture import fit as F
from flythrough.errors import InputError

if TYPE_CHECKING:
    from flythrough.capture.nerfstudio import Keyframes

#: How the header names the world up it chose.
MEAN_UP, DEFAULT_UP = "the up the cameras are level with", "the default (the cameras' ups cancel out)"
#: Width of the header comment's lines.
HEADER_WIDTH = 110
#: Frame rate of a capture that has none (training sets): one camera per frame at 30 fps.
DEFAULT_FPS = 30.0
#: Cameras banked by more than this (degrees) from level get fitted up points (--keys N keeps the roll).
ROLL_DEGREES = 0.5


@dataclass(frozen=True)
class Imported:
    """Spec data, the comment to write above it, and a one-line summary for the terminal."""

    data: dict[str, Any]
    header: str
    summary: str


def choose_closed(capture: Capture, override: bool | None) -> tuple[bool, str]:
    """Closed or open, and why: the flag, else the file's own word (is_cycle), else the automatic rule."""
    if override is not None:
        return override, "--closed" if override else "--open"
    if capture.closed is not None:
        return capture.closed, f"is_cycle = {str(capture.closed).lower()} in the file"
    closed = F.looks_closed(capture.position)
    rule = f"the last camera {'within' if closed else 'farther than'} {F.CLOSE_FRACTION:.0%} of the path length " \
           "from the first"
    return closed, rule


def per_camera(capture: Capture, *, scene: Mapping[str, Any], closed: bool | None = None) -> Imported:
    """Spec data whose keys are the cameras: rendered with as many frames as cameras, frame i is camera i.

    Open, camera i is passed at ``i * seconds / (n - 1)``; closed (a loop, as nerfstudio samples one), at
    ``i * seconds / n`` and the path returns to camera 0 at ``seconds``.
    """
    n = len(capture)
    if n == 1 or not np.ptp(capture.position, axis=0).any():
        return _still(capture, scene=scene, closed=closed)
    # Cameras sharing a position (a pan on the spot) are position keys that repeat with times: holds.
    loop, why = choose_closed(capture, closed)
    if loop and np.array_equal(capture.position[-1], capture.position[0]):
        raise InputError(f"the last camera repeats the first's position {capture.position[0].tolist()}: as a loop "
                         "(" + why + ") the path returns to camera 0 by itself; drop the last camera, or import "
                         "with --open")
    fps = capture.fps or DEFAULT_FPS
    seconds = capture.seconds or (n / fps if loop else (n - 1) / fps)
    position = capture.position
    matrices = capture.camera_to_world
    path: dict[str, Any] = {
        "closed": loop,
        "sync": "keys",
        "position": {"kind": "catmull-rom", "keys": position.tolist(),
                     "times": np.linspace(0.0, seconds, n + 1 if loop else n).tolist()},
        "look_at": {"kind": "catmull-rom", "keys": (position - matrices[:, :3, 2]).tolist()},
        "up": {"kind": "catmull-rom", "keys": (position + matrices[:, :3, 1]).tolist()},
    }
    camera: dict[str, Any] = dict(capture.lens)
    if capture.fov is not None:
        camera["fov"] = float(capture.fov[0])
        if np.ptp(capture.fov) > 0:
            path["fov"] = {"kind": "catmull-rom", "keys": capture.fov.tolist()}
    data = {"scene": {**scene, **stated_up(capture)}, "output": {**_size(capture), "fps": n / seconds, "frames": n},
            "camera": camera, "path": path}
    header = comment(f"flythrough shot imported from {capture.kind} ({n} cameras): camera i of it is key i (and "
                     f"frame i) here; {'closed' if loop else 'open'} ({why}).")
    return Imported(data=data, header=header, summary=f"{n} keys, {n} frames")


def _still(capture: Capture, *, scene: Mapping[str, Any], closed: bool | None) -> Imported:
    """One camera, or cameras that all share one position (a pan on the spot): a still camera (one position
    key) whose look-at and up points are keyed per camera on their own clock, camera i at its frame's time."""
    n = len(capture)
    matrices = capture.camera_to_world
    position = capture.position[0]
    fps = capture.fps or DEFAULT_FPS
    loop = bool(closed if closed is not None else capture.closed) and n > 1
    seconds = capture.seconds or n / fps
    path: dict[str, Any] = {"position": {"keys": [position.tolist()]}}
    if n == 1:
        path["look_at"] = {"keys": [(position - matrices[0, :3, 2]).tolist()]}
        path["up"] = {"keys": [(position + matrices[0, :3, 1]).tolist()]}
    else:
        times = (np.arange(n) * seconds / (n if loop else n - 1)).tolist() + ([seconds] if loop else [])
        ring = np.concatenate([matrices, matrices[:1]]) if loop else matrices
        path["look_at"] = {"keys": (position - ring[:, :3, 2]).tolist(), "times": times}
        path["up"] = {"keys": (position + ring[:, :3, 1]).tolist(), "times": times}
    camera: dict[str, Any] = dict(capture.lens)
    if capture.fov is not None:
        camera["fov"] = float(capture.fov[0])
        if n > 1 and np.ptp(capture.fov) > 0:
            fov = np.concatenate([capture.fov, capture.fov[:1]]) if loop else capture.fov
            path["fov"] = {"kind": "catmull-rom", "keys": fov.tolist(), "times": times}
    output = {**_size(capture), "fps": n / seconds, "frames": n}
    if loop:
        output["last_frame"] = "before-end"
    data = {"scene": {**scene, **stated_up(capture)}, "output": output, "camera": camera, "path": path}
    what = "one camera: a still" if n == 1 else (f"{n} cameras at one position (a pan on the spot): a still camera "
                                                  f"that turns, camera i at frame i{', a loop' if loop else ''}")
    header = comment(f"flythrough shot imported from {capture.kind}, {what}.")
    return Imported(data=data, header=header, summary=f"{'a still' if n == 1 else 'a pan on the spot'}, {n} frames")


def fitted(
    capture: Capture,
    *,
    scene: Mapping[str, Any],
    keys: int | None = None,
    smoothing: float | None = None,
    closed: bool | None = None,
    source: str = "",
) -> Imported:
    """Spec data of ``keys`` natural-spline keys (or as many as ``smoothing`` needs) fitted to the capture.

    The position and, unless the capture orbits a point, look-at points at a fixed distance along each view
    (the capture's size: the diagonal of its positions' bounding box) are fitted with the same basis; an
    orbiting capture (every camera faces the point nearest all optical axes, missing it by at most
    :data:`~flythrough.capture.fit.ORBIT_DEGREES` RMS) looks at that point as its ``target`` instead. The world
    up is the one the cameras are level with (:func:`mean_up`); timing is constant speed over the
    capture's duration.
    """
    _require_moving(capture)
    loop, why = choose_closed(capture, closed)
    points, forward = capture.position, capture.forward
    count = keys if keys is not None else F.keys_for_smoothing(points, smoothing, closed=loop)
    position, u = F.fit_path(points, count, closed=loop)
    deviation = F.residuals(points, u, position, closed=loop)
    fitted_points = F.basis(u, count, closed=loop) @ position
    path: dict[str, Any] = {"closed": loop, "timing": "constant", "sync": "keys",
                            "position": {"kind": "natural", "keys": position.tolist()}}
    aim = F.focus(points, forward)
    if aim.orbits:
        path["target"] = aim.point.tolist()
        view = aim.point - fitted_points
        how = (f"looks at the point nearest all optical axes (the capture orbits it: its axes miss it by "
               f"{aim.rms_degrees:.3g} deg RMS)")
    else:
        reach = float(np.linalg.norm(np.ptp(points, axis=0)))
        look_at = F.fit_keys(points + reach * forward, u, count, closed=loop)
        path["look_at"] = {"kind": "natural", "keys": look_at.tolist()}
        view = F.basis(u, count, closed=loop) @ look_at - fitted_points
        how = f"look-at points fitted {reach:.6g} units along each view"
    view /= np.linalg.norm(view, axis=1)[:, None]
    turn = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", view, forward), -1.0, 1.0)))
    up = world_up(capture)
    roll = rolls(capture.camera_to_world, np.asarray(up.get("up", (0.0, 1.0, 0.0))))
    if np.abs(roll).max() > ROLL_DEGREES:  # the cameras bank: keep it with up points fitted like the look-at's
        reach = float(np.linalg.norm(np.ptp(points, axis=0))) or 1.0
        path["up"] = {"kind": "natural", "keys": F.fit_keys(points + reach * capture.camera_to_world[:, :3, 1], u,
                                                            count, closed=loop).tolist()}
        how += f"; the cameras roll up to {np.abs(roll).max():.3g} deg, kept by up points fitted {reach:.6g} " \
               "units along each camera's up"
    camera: dict[str, Any] = dict(capture.lens)
    if capture.fov is not None:
        camera["fov"] = float(np.mean(capture.fov))
        if np.ptp(capture.fov) > 1e-9 * camera["fov"]:
            path["fov"] = {"kind": "natural", "keys": F.fit_keys(capture.fov[:, None], u, count,
                                                                 closed=loop)[:, 0].tolist()}
    fps = capture.fps or DEFAULT_FPS
    duration = capture.seconds or len(capture) / fps
    data = {"scene": {**scene, **up},
            "output": {**_size(capture), "fps": fps, "duration": duration}, "camera": camera, "path": path}
    rms, worst = float(np.sqrt(np.mean(deviation**2))), float(deviation.max())
    chosen = f"--keys {count}" if keys is not None else f"--smoothing {smoothing:g} chose {count} keys"
    if keys is None and rms > smoothing:
        chosen += f", the most it takes, and still lies {rms:.3g} RMS from the cameras (above S: their noise?)"
    header = comment(
        f"flythrough shot fitted from {_named(source, capture.kind)}, {len(capture)} cameras, by `flythrough "
        f"import {chosen}`: N = {count} keys of a natural (C2) spline, least squares over the capture's own arc "
        "length, re-paced at constant speed.",
        f"Deviation of the fit from the captured positions: RMS {rms:.6g}, max {worst:.6g} (scene units); view "
        f"directions: RMS {np.sqrt(np.mean(turn**2)):.4g} deg, max {turn.max():.4g} deg.",
        f"{'Closed' if loop else 'Open'} ({why}).",
        f"The camera {how}; world up = {MEAN_UP if up else DEFAULT_UP}.",
    )
    return Imported(data=data, header=header,
                    summary=f"{count} keys fitted to {len(capture)} cameras, RMS {rms:.3g}, max {worst:.3g}")


def rolls(camera_to_world: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Degrees (N,) each camera is banked about its view from level with the world ``up`` (0 looking along up)."""
    forward, camera_up = -camera_to_world[:, :3, 2], camera_to_world[:, :3, 1]
    level = np.cross(np.cross(forward, up), forward)
    norm = np.linalg.norm(level, axis=1)
    level = level / np.where(norm > 1e-9, norm, 1.0)[:, None]
    sine = np.einsum("ij,ij->i", np.cross(level, camera_up), forward)
    angle = np.degrees(np.arctan2(sine, np.einsum("ij,ij->i", level, camera_up)))
    return np.where(norm > 1e-9, angle, 0.0)


def comment(*paragraphs: str) -> str:
    """Header text: each paragraph wrapped to the width of the spec's lines."""
    return "\n".join(line for paragraph in paragraphs for line in textwrap.wrap(paragraph, HEADER_WIDTH))


def world_up(capture: Capture | Keyframes) -> dict[str, list[float]]:
    """``{"up": ...}``: the up the file's convention fixes, else the one its cameras are level with."""
    return stated_up(capture) or mean_up(capture.camera_to_world)


def stated_up(capture: Capture | Keyframes) -> dict[str, list[float]]:
    """``{"up": ...}`` when the file's convention fixes its world up (a nerfstudio path's +Z), else nothing: the
    spec's world is then the file's, and an export of it lands back in the file's world."""
    return {"up": list(capture.up)} if capture.up is not None else {}


def mean_up(camera_to_world: np.ndarray) -> dict[str, list[float]]:
    """``{"up": ...}``, the world up the cameras are level with, or nothing when their ups cancel out.

    Level cameras have their right axes at right angles to the world up, so the up is the direction least along
    any of them (their mean up tilts towards where they look, and would read as roll); it points the cameras'
    mean up's way. When the rights leave more than one direction free (they all point one way), the mean up is
    kept in that freedom.
    """
    mean = camera_to_world[:, :3, 1].mean(axis=0)
    if np.linalg.norm(mean) <= 0.1:
        return {}
    rights = camera_to_world[:, :3, 0]
    values, vectors = np.linalg.eigh(rights.T @ rights)
    free = vectors[:, values <= max(values[0], 1e-9 * len(rights))]
    up = free @ (free.T @ mean)
    norm = np.linalg.norm(up)
    return {"up": (up / norm).tolist()} if norm > 0.1 else {"up": (mean / np.linalg.norm(mean)).tolist()}


def _named(source: str, kind: str) -> str:
    return f"{source} ({kind})" if source and source != kind else kind


def _size(capture: Capture) -> dict[str, int]:
    return {} if capture.width is None else {"width": capture.width, "height": capture.height}


def _require_moving(capture: Capture) -> None:
    """A fit needs a path: a single camera or a pan on the spot imports one key per camera (a still)."""
    if len(capture) < 2 or not np.ptp(capture.position, axis=0).any():
        what = "one camera" if len(capture) < 2 else "every camera at one position (a pan on the spot)"
        raise InputError(f"{what}: there is no path to fit; import it without --keys/--smoothing (one key per "
                         "camera: a still camera)")

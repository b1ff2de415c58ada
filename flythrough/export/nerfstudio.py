"""nerfstudio camera paths: export for ``ns-render camera-path`` and the viewer's "Load Path", and import back.

Matrices are camera-to-world, OpenGL axes (the camera looks along -Z, +Y up), the convention nerfstudio
uses too, so its ``camera_to_world`` (and a keyframe's ``matrix``) is ours, flattened row-major.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from flythrough.camera import Poses
from flythrough.errors import InputError


def nerfstudio_path(poses: Poses, *, width: int, height: int, fps: float, duration: float, closed: bool) -> dict:
    """A ``camera_path.json`` for ``ns-render camera-path`` and the viewer's "Load Path".

    ``camera_path`` (what ns-render reads): every frame, row-major flattened camera_to_world, vertical fov in
    degrees and the aspect ratio, ``seconds`` the shot's duration. ``keyframes`` (what the viewer reads): every
    frame again, as the viewer writes its own (``matrix``, ``fov``, ``aspect``, transition overrides off), with
    ``default_transition_sec`` the time between frames, so the viewer's duration (transitions summed, one more
    on a cycle) is the shot's, and ``default_fov`` the first frame's fov (others that differ are overrides to
    the viewer). ``smoothness_value`` 0: the viewer's Kochanek-Bartels tension through the dense frames.
    """
    aspect = width / height
    count = len(poses)
    transitions = count if closed else count - 1
    cameras = [
        {"camera_to_world": matrix.reshape(16).tolist(), "fov": float(fov), "aspect": aspect}
        for matrix, fov in zip(poses.camera_to_world, poses.fov, strict=True)
    ]
    keyframes = [
        {"matrix": camera["camera_to_world"], "fov": camera["fov"], "aspect": aspect,
         "override_transition_enabled": False, "override_transition_sec": None}
        for camera in cameras
    ]
    return {
        "default_fov": float(poses.fov[0]),
        "default_transition_sec": duration / transitions if transitions else duration,
        "keyframes": keyframes,
        "camera_type": "perspective",
        "render_height": height,
        "render_width": width,
        "fps": fps,
        "seconds": duration,
        "is_cycle": closed,
        "smoothness_value": 0.0,
        "camera_path": cameras,
    }


def import_nerfstudio(data: Mapping[str, Any], *, scene: Mapping[str, Any]) -> dict[str, Any]:
    """Spec data (as TOML gives it) whose position, look-at and up keys reproduce a nerfstudio camera path.

    Camera i becomes key i of every channel, passed at ``i * seconds / (n - 1)``: the position, a look-at
    point one unit along its view and an up point one unit along its up (the lecture's p + z and p + y),
    fov keys unless the fov is constant. Rendered with as many frames as cameras, frame i is camera i.
    """
    try:
        cameras = list(data["camera_path"])
        width, height = int(data["render_width"]), int(data["render_height"])
        matrices = np.array([camera["camera_to_world"] for camera in cameras], dtype=np.float64)
        fovs = np.array([camera["fov"] for camera in cameras], dtype=np.float64)
    except (KeyError, TypeError, ValueError) as error:
        raise InputError(
            f"not a nerfstudio camera path: expected render_width, render_height and camera_path entries with "
            f"camera_to_world (16 numbers) and fov ({type(error).__name__}: {error})"
        ) from None
    if len(cameras) < 2 or matrices.shape[1:] != (16,) or not np.isfinite(matrices).all():
        raise InputError(f"expected at least 2 cameras with 16 finite camera_to_world numbers each, got "
                         f"{matrices.shape[0]} of shape {matrices.shape[1:]}")
    if data.get("camera_type", "perspective") != "perspective":
        raise InputError(f"camera_type {data['camera_type']!r} is not supported; expected 'perspective'")
    matrices = matrices.reshape(-1, 4, 4)
    n = len(cameras)
    fps = float(data.get("fps", 30.0))
    seconds = float(data.get("seconds", (n - 1) / fps))
    position = matrices[:, :3, 3]
    steps = np.linalg.norm(np.diff(position, axis=0), axis=1)
    if (steps == 0).any():
        i = int(np.flatnonzero(steps == 0)[0])
        raise InputError(f"cameras {i} and {i + 1} share the position {position[i].tolist()}; a flythrough "
                         "path moves between its keys (drop the repeated camera)")
    look_at = position - matrices[:, :3, 2]
    up = position + matrices[:, :3, 1]
    path: dict[str, Any] = {
        "sync": "keys",
        "position": {"kind": "catmull-rom", "keys": position.tolist(), "times": np.linspace(0, seconds, n).tolist()},
        "look_at": {"kind": "catmull-rom", "keys": look_at.tolist()},
        "up": {"kind": "catmull-rom", "keys": up.tolist()},
    }
    if np.ptp(fovs) > 0:
        path["fov"] = {"kind": "catmull-rom", "keys": fovs.tolist()}
    return {
        "scene": dict(scene),
        "output": {"width": width, "height": height, "fps": n / seconds if seconds else fps, "frames": n},
        "camera": {"fov": float(fovs[0])},
        "path": path,
    }

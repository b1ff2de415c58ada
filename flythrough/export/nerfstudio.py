"""nerfstudio camera paths: export for ``ns-render camera-path`` and the viewer's "Load Path" (import:
:mod:`flythrough.capture.nerfstudio`).

Matrices are camera-to-world, OpenGL axes (the camera looks along -Z, +Y up), the convention nerfstudio
uses too, so its ``camera_to_world`` (and a keyframe's ``matrix``) is ours, flattened row-major.
"""

from __future__ import annotations

from flythrough.animation.camera import Poses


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

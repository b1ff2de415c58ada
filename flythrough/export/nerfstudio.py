"""nerfstudio camera paths: export for ``ns-render camera-path`` and the viewer's "Load Path" (import:
:mod:`flythrough.capture.nerfstudio`).

Matrices are camera-to-world, OpenGL axes (the camera looks along -Z, +Y up), the convention nerfstudio
uses too, so its ``camera_to_world`` (and a keyframe's ``matrix``) is ours, flattened row-major.

``camera_type`` is the lens's, as ns-render reads it: "perspective", "fisheye" (equidistant with the focal
length of a pinhole of ``fov``: flythrough's ``fisheye_fov`` F gives ``fov = 2 atan(F / 2)``, F in radians),
"equirectangular" (the fov is not used), and "omnidirectional" for top-bottom stereo, whose
``render_height`` is one eye's (ns-render renders each eye and stacks them, the left on top, as flythrough
does). nerfstudio camera paths hold no distortion nor an orthographic camera: those are refused.
"""

from __future__ import annotations

from flythrough.animation.camera import Poses
from flythrough.animation.lens import PINHOLE, Lens, equivalent_fov
from flythrough.errors import InputError


def nerfstudio_path(poses: Poses, *, width: int, height: int, fps: float, duration: float, closed: bool,
                    lens: Lens = PINHOLE) -> dict:
    """A ``camera_path.json`` for ``ns-render camera-path`` and the viewer's "Load Path".

    ``camera_path`` (what ns-render reads): every frame, row-major flattened camera_to_world, vertical fov in
    degrees and the aspect ratio, ``seconds`` the shot's duration. ``keyframes`` (what the viewer reads): every
    frame again, as the viewer writes its own (``matrix``, ``fov``, ``aspect``, transition overrides off), with
    ``default_transition_sec`` the time between frames, so the viewer's duration (transitions summed, one more
    on a cycle) is the shot's, and ``default_fov`` the first frame's fov (others that differ are overrides to
    the viewer). ``smoothness_value`` 0: the viewer's Kochanek-Bartels tension through the dense frames.
    """
    kind = camera_type(lens)
    height = height // lens.eyes
    aspect = width / height
    fovs = equivalent_fov(lens, poses.fov)
    count = len(poses)
    transitions = count if closed else count - 1
    cameras = [
        {"camera_to_world": matrix.reshape(16).tolist(), "fov": float(fov), "aspect": aspect}
        for matrix, fov in zip(poses.camera_to_world, fovs, strict=True)
    ]
    keyframes = [
        {"matrix": camera["camera_to_world"], "fov": camera["fov"], "aspect": aspect,
         "override_transition_enabled": False, "override_transition_sec": None}
        for camera in cameras
    ]
    return {
        "default_fov": float(fovs[0]),
        "default_transition_sec": duration / transitions if transitions else duration,
        "keyframes": keyframes,
        "camera_type": kind,
        "render_height": height,
        "render_width": width,
        "fps": fps,
        "seconds": duration,
        "is_cycle": closed,
        "smoothness_value": 0.0,
        "camera_path": cameras,
    }


def camera_type(lens: Lens) -> str:
    """ns-render's ``camera_type`` of a lens; a lens a camera path cannot hold is refused, naming the field."""
    if lens.distortion is not None and any(lens.distortion):
        raise InputError("camera.distortion: a nerfstudio camera path holds no lens distortion; export the shot "
                         "without it (or as a dataset, whose transforms.json carries the coefficients)")
    if lens.projection == "orthographic":
        raise InputError("camera.projection: a nerfstudio camera path has no orthographic camera")
    if lens.projection == "equirectangular":
        return "omnidirectional" if lens.stereo else "equirectangular"
    return lens.projection

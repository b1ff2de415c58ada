"""What nerfstudio's viewer (render_panel.py, commit 50e0e3c) does with a camera_path.json, for tests that cannot run
the viewer itself: "Load Path" then "Generate Command" with the panel's settings (its defaults unless given).

Written from the panel's code, step for step, with the same packages it uses (``splines``, scipy's PCHIP);
tests/data/nerfstudio/viewer_driver.py runs the real panel, and its files are what this emulation is checked
against. Rotations are interpolated as the panel does (its extra 180 degree turn about x, applied on load and
undone on generate, commutes with the spline: relative rotations are taken in the global frame).
"""

from __future__ import annotations

import numpy as np
import splines
import splines.quaternion
from scipy import interpolate
from scipy.spatial.transform import Rotation

#: The panel's defaults: FPS, Loop, Spline tension, Default FOV (degrees), Resolution.
DEFAULTS = {"fps": 30.0, "loop": False, "tension": 0.0, "fov": 75.0, "resolution": (1920, 1080)}


def load_and_generate(data: dict, **panel: object) -> dict:
    """The file Generate Command writes after Load Path of ``data`` (only what ns-render reads of it)."""
    settings = {**DEFAULTS, **panel}
    fps, loop, tension = float(settings["fps"]), bool(settings["loop"]), float(settings["tension"])
    default_fov = np.radians(settings["fov"])
    transition = data.get("default_transition_sec", 0.5)
    frames = data["keyframes"]
    fovs = [np.radians(frame["fov"]) if abs(frame["fov"] - data.get("default_fov", 0.0)) > 1e-3 else default_fov
            for frame in frames]
    steps = [frame["override_transition_sec"] if frame.get("override_transition_enabled")
             and frame.get("override_transition_sec") is not None else transition for frame in frames]
    duration, cumsum = 0.0, [0.0]
    for i, step in enumerate(steps):  # compute_duration / compute_transition_times_cumsum, in floats
        if i == 0:
            continue
        duration += step
        cumsum.append(duration)
    if loop:
        duration += steps[0]
        cumsum.append(duration)
    cumsum = np.array(cumsum)
    num_frames = int(fps * duration)
    matrices = [np.reshape(frame["matrix"], (4, 4)) for frame in frames]
    ends = "closed" if loop else "natural"
    quaternions = [splines.quaternion.UnitQuaternion.from_unit_xyzw(Rotation.from_matrix(m[:3, :3]).as_quat())
                   for m in matrices]
    orientation = splines.quaternion.KochanekBartels(quaternions, tcb=(tension, 0.0, 0.0), endconditions=ends)
    position = splines.KochanekBartels([m[:3, 3] for m in matrices], tcb=(tension, 0.0, 0.0), endconditions=ends)
    fov = splines.KochanekBartels(fovs, tcb=(tension, 0.0, 0.0), endconditions=ends)
    index = np.arange(len(cumsum))
    if loop:
        to_index = interpolate.PchipInterpolator(
            np.concatenate([[-(cumsum[-1] - cumsum[-2])], cumsum, cumsum[-1:] + cumsum[1:2]]),
            np.concatenate([[-1], index, [index[-1] + 1]]))
    else:
        to_index = interpolate.PchipInterpolator(cumsum, index)
    cameras = []
    for i in range(num_frames):
        t = float(np.clip(to_index(duration * (i / num_frames)), 0, index[-1]))
        q = orientation.evaluate(t)
        pose = np.eye(4)
        pose[:3, :3] = Rotation.from_quat([*q.vector, q.scalar]).as_matrix()
        pose[:3, 3] = position.evaluate(t)
        cameras.append({"camera_to_world": pose.reshape(16).tolist(), "fov": float(np.degrees(fov.evaluate(t)))})
    width, height = settings["resolution"]
    return {"camera_path": cameras, "fps": fps, "seconds": duration, "is_cycle": loop, "smoothness_value": tension,
            "render_width": width, "render_height": height}

"""Writes the example camera paths beside this file the way nerfstudio's viewer writes them (render_panel.py,
"Generate Command"): its keys in its order, keyframes with ``matrix``/``fov``/``aspect`` and transition
overrides, and ``camera_path`` sampled as the viewer samples it (frame i of int(fps * seconds) at
i / num_frames of the duration; Kochanek-Bartels splines with tension ``smoothness_value`` for position,
orientation and fov; a PCHIP map from seconds to keyframe index through the summed transitions).

Run it again only to regenerate them: ``.venv/bin/python tests/data/nerfstudio/make_viewer_examples.py``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import splines
import splines.quaternion
from scipy import interpolate
from scipy.spatial.transform import Rotation

HERE = Path(__file__).parent


def _look(position: list[float], target: list[float]) -> np.ndarray:
    """Camera-to-world (OpenGL axes, +Z up world) at ``position`` looking at ``target``."""
    forward = np.subtract(target, position, dtype=float)
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    matrix = np.eye(4)
    matrix[:3, :3] = np.column_stack([right, np.cross(right, forward), -forward])
    matrix[:3, 3] = position
    return matrix


def _example(keys: list[dict], *, loop: bool, tension: float, default_fov: float, transition: float,
             fps: float, size: tuple[int, int], camera_type: str = "Perspective") -> dict:
    width, height = size
    aspect = width / height
    matrices = [_look(k["position"], k["target"]) for k in keys]
    overrides = [k.get("transition") for k in keys]
    steps = [overrides[i] or transition for i in range(1, len(keys))] + ([overrides[0] or transition] if loop else [])
    cumsum = np.concatenate([[0.0], np.cumsum(steps)])
    duration = float(cumsum[-1])
    ends = "closed" if loop else "natural"
    fov = [np.radians(k.get("fov", default_fov)) for k in keys]
    quats = [splines.quaternion.UnitQuaternion.from_unit_xyzw(Rotation.from_matrix(m[:3, :3]).as_quat())
             for m in matrices]
    orientation = splines.quaternion.KochanekBartels(quats, tcb=(tension, 0, 0), endconditions=ends)
    position = splines.KochanekBartels([m[:3, 3] for m in matrices], tcb=(tension, 0, 0), endconditions=ends)
    fov_spline = splines.KochanekBartels(fov, tcb=(tension, 0, 0), endconditions=ends)
    index = np.arange(len(cumsum))
    if loop:
        to_index = interpolate.PchipInterpolator(
            np.concatenate([[-(cumsum[-1] - cumsum[-2])], cumsum, cumsum[-1:] + cumsum[1:2]]),
            np.concatenate([[-1], index, [index[-1] + 1]]))
    else:
        to_index = interpolate.PchipInterpolator(cumsum, index)
    num_frames = int(fps * duration)
    path = []
    for i in range(num_frames):
        t = float(np.clip(to_index(duration * i / num_frames), 0, index[-1]))
        q = orientation.evaluate(t)
        pose = np.eye(4)
        pose[:3, :3] = Rotation.from_quat([*q.vector, q.scalar]).as_matrix()
        pose[:3, 3] = position.evaluate(t)
        path.append({"camera_to_world": pose.flatten().tolist(), "fov": float(np.rad2deg(fov_spline.evaluate(t))),
                     "aspect": aspect})
    keyframes = [
        {"matrix": m.flatten().tolist(), "fov": k.get("fov", default_fov), "aspect": aspect,
         "override_transition_enabled": k.get("transition") is not None,
         "override_transition_sec": k.get("transition")}
        for m, k in zip(matrices, keys, strict=True)
    ]
    return {"default_fov": default_fov, "default_transition_sec": transition, "keyframes": keyframes,
            "camera_type": camera_type.lower(), "render_height": height, "render_width": width, "fps": fps,
            "seconds": duration, "is_cycle": loop, "smoothness_value": tension, "camera_path": path}


def main() -> None:
    open_keys = [
        {"position": [3.0, -3.0, 1.5], "target": [0.0, 0.0, 0.5]},
        {"position": [3.5, 0.5, 1.0], "target": [0.0, 0.0, 0.5], "fov": 60.0},
        {"position": [1.0, 3.0, 2.0], "target": [0.0, 0.0, 0.3], "transition": 1.5},
        {"position": [-2.5, 2.0, 1.2], "target": [0.0, 0.0, 0.5]},
    ]
    ring = [{"position": [3 * np.cos(a), 3 * np.sin(a), 1.0], "target": [0.0, 0.0, 0.0]}
            for a in np.linspace(0, 2 * np.pi, 5)[:-1]]
    unzoomed = [{name: value for name, value in key.items() if name != "fov"} for key in open_keys[:3]]
    examples = {
        "viewer_open.json": _example(open_keys, loop=False, tension=0.5, default_fov=75.0, transition=1.0,
                                     fps=8.0, size=(640, 360)),
        "viewer_cycle.json": _example(ring, loop=True, tension=0.0, default_fov=50.0, transition=0.5,
                                      fps=6.0, size=(320, 240)),
        # the viewer's "Camera type" dropdown (Perspective, Fisheye, Equirectangular), written lower-cased
        "viewer_fisheye.json": _example(unzoomed, loop=False, tension=0.5, default_fov=90.0, transition=1.0,
                                        fps=8.0, size=(480, 480), camera_type="Fisheye"),
        "viewer_equirectangular.json": _example(ring, loop=True, tension=0.0, default_fov=75.0, transition=0.5,
                                                fps=6.0, size=(512, 256), camera_type="Equirectangular"),
    }
    for name, data in examples.items():
        with open(HERE / name, "w") as outfile:
            json.dump(data, outfile)  # as the viewer does: no indent


if __name__ == "__main__":
    main()

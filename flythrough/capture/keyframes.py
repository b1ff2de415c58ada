"""``flythrough import camera_path.json --keyframes``: the nerfstudio viewer's keyframes as an editable spec.

The viewer interpolates its keyframes with the ``splines`` package's Kochanek-Bartels splines of tension
``smoothness_value`` (position and fov: Hermite with natural open ends; orientation: De Casteljau slerps), all
at one spline parameter, which it maps from seconds by a monotone cubic (PCHIP) through the summed transition
times; ``camera_path`` is that sampled at frame i of ``int(fps * seconds)`` at ``i / num_frames`` of the
duration. The spec written here says exactly that: ``kochanek-bartels`` position and fov keys with that tension
and ``ends = "natural"``, the transition sums as ``times``, ``[path.orientation]`` quaternion keys with
``form = "slerp"``, ``timing = "parametric"``, ``is_cycle`` as ``closed``, and the viewer's frames
(``output.last_frame = "before-end"``, ``int(fps * seconds)`` of them). The header gives how far the spec's
frames lie from the file's ``camera_path``, frame by frame.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from flythrough.capture import Capture
from flythrough.capture.build import Imported, comment, world_up
from flythrough.capture.nerfstudio import Keyframes
from flythrough.curves.quaternion import from_matrix
from flythrough.errors import InputError


def viewer_frames(fps: float, seconds: float) -> int:
    """The viewer's frame count: ``int(fps * seconds)`` (truncated, not rounded)."""
    return int(fps * seconds)


def keyframed(keyframes: Keyframes, *, scene: Mapping[str, Any], sampled: Capture | None = None,
              source: Path | None = None) -> Imported:
    """Spec data keyed by the viewer's keyframes; ``sampled`` (the file's camera_path) is compared with it."""
    matrices = keyframes.camera_to_world
    position = matrices[:, :3, 3]
    if len(position) == 1:
        return _still(keyframes, scene=scene, source=source)
    tension = keyframes.tension
    ends = {} if keyframes.closed else {"ends": "natural"}
    seconds = float(keyframes.times[-1])
    fps = keyframes.fps or 30.0
    frames = viewer_frames(fps, seconds)
    if frames < 1:
        raise InputError(f"the keyframes last {seconds:g} s, which at {fps:g} fps is no frame (the viewer renders "
                         "int(fps * seconds) frames)")
    path: dict[str, Any] = {
        "closed": keyframes.closed, "sync": "keys", "timing": "parametric",
        "position": {"kind": "kochanek-bartels", "tension": tension, **ends, "keys": position.tolist(),
                     "times": keyframes.times.tolist()},
        "orientation": {"tension": tension, "form": "slerp", "keys": from_matrix(matrices[:, :3, :3]).tolist()},
    }
    camera: dict[str, Any] = dict(keyframes.lens)
    if keyframes.fov is not None:
        camera["fov"] = float(keyframes.fov[0])
        if np.ptp(keyframes.fov) > 0:
            path["fov"] = {"kind": "kochanek-bartels", "tension": tension, **ends, "keys": keyframes.fov.tolist()}
    data = {"scene": {**scene, **world_up(keyframes)},
            "output": {"width": keyframes.width, "height": keyframes.height, "fps": frames / seconds,
                       "frames": frames, "last_frame": "before-end"},
            "camera": camera, "path": path}
    paragraphs = [f"flythrough shot from the nerfstudio viewer's {len(position)} keyframes of "
                  f"{source.name if source else 'a camera path'}: Kochanek-Bartels keys (tension = smoothness_value "
                  f"{tension:g}{'' if keyframes.closed else ', natural ends'}), transitions as key times, paced "
                  f"uniformly in the spline parameter as the viewer paces them, {frames} frames "
                  f"(int({fps:g} fps x {seconds:g} s), frame i at i / {frames} of the duration), "
                  f"{'closed' if keyframes.closed else 'open'} (is_cycle)."]
    summary = f"{len(position)} keys from the viewer's keyframes, {frames} frames"
    if sampled is not None and len(sampled):
        distance, angle, fov, size = _deviation(data, sampled, source)
        if len(sampled) != frames:
            paragraphs.append(f"The file's camera_path has {len(sampled)} frames where its keyframes give {frames}: "
                              "it was not written from these keyframes at this rate.")
        else:
            relative = f"; {distance.max() / size:.3g} of the path's size" if size > 0 else ", a pan on the spot"
            paragraphs.append(
                f"Against the file's camera_path, at the {frames} frames this spec renders: position max "
                f"{distance.max():.3g} (scene units{relative}), view max "
                f"{angle.max():.3g} deg, fov max {fov.max():.3g} deg.")
            summary += f", within {distance.max():.3g} units and {angle.max():.3g} deg of its camera_path"
    return Imported(data=data, header=comment(*paragraphs), summary=summary)


def _still(keyframes: Keyframes, *, scene: Mapping[str, Any], source: Path | None) -> Imported:
    """One keyframe: the viewer renders nothing of it (its spline needs two); here it is a still camera, one
    frame (or as many as its duration gives)."""
    matrix = keyframes.camera_to_world[0]
    fps = keyframes.fps or 30.0
    frames = max(viewer_frames(fps, float(keyframes.times[-1])), 1)
    data = {"scene": {**scene, **world_up(keyframes)},
            "output": {"width": keyframes.width, "height": keyframes.height, "fps": fps, "frames": frames},
            "camera": {**keyframes.lens, **({} if keyframes.fov is None else {"fov": float(keyframes.fov[0])})},
            "path": {"position": {"keys": [matrix[:3, 3].tolist()]},
                     "orientation": {"keys": from_matrix(matrix[None, :3, :3]).tolist()}}}
    header = comment(f"flythrough shot from the one keyframe of {source.name if source else 'a camera path'}: a "
                     f"still camera, {frames} frame{'s' if frames > 1 else ''} (the viewer's own camera_path of one "
                     "keyframe is empty).")
    return Imported(data=data, header=header, summary=f"a still from the one keyframe, {frames} frame(s)")


def _deviation(data: dict[str, Any], sampled: Capture, source: Path | None) -> tuple[Any, ...]:
    """Per rendered frame against the file's camera_path frame: position distance, the angle (deg) between the
    two rotations (view and roll), the fov difference (deg); and the path's size (its positions' extent)."""
    from flythrough.animation.camera import shot_poses
    from flythrough.spec import parse_spec

    shot = parse_spec(data, source=source or Path("camera_path.toml"))
    poses = shot_poses(shot)
    count = min(len(poses), len(sampled))
    distance = np.linalg.norm(poses.position[:count] - sampled.position[:count], axis=1)
    angle = rotation_angle(poses.camera_to_world[:count, :3, :3], sampled.camera_to_world[:count, :3, :3])
    fov = np.abs(poses.fov[:count] - sampled.fov[:count]) if sampled.fov is not None else np.zeros(1)
    size = float(np.ptp(sampled.position, axis=0).max())
    return distance, angle, fov, size


def rotation_angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Degrees (N,) of the rotation between rotation matrices a and b (N, 3, 3), stable at small angles."""
    relative = np.einsum("nji,njk->nik", a, b)
    sine = np.linalg.norm(np.stack([relative[:, 2, 1] - relative[:, 1, 2], relative[:, 0, 2] - relative[:, 2, 0],
                                    relative[:, 1, 0] - relative[:, 0, 1]], axis=1), axis=1) / 2
    cosine = (np.trace(relative, axis1=1, axis2=2) - 1) / 2
    return np.degrees(np.arctan2(sine, cosine))

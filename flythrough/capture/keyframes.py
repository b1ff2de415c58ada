"""``flythrough import camera_path.json --keyframes``: the nerfstudio viewer's keyframes as an editable spec.

The viewer interpolates its keyframes with Kochanek-Bartels splines of tension ``smoothness_value`` (position,
orientation and fov) and passes keyframe i at the summed transition times; ``camera_path`` is that sampled at
frame i of ``int(fps * seconds)`` at ``i / num_frames`` of the duration. The spec written here keys the same
things the same way: ``kochanek-bartels`` position keys with that tension and the transition sums as ``times``,
``[path.orientation]`` quaternion keys with that tension, per-keyframe fov keys, ``is_cycle`` as ``closed``.
Two differences remain, both measured against the file's own ``camera_path`` and written into the header:
the viewer moves uniformly in its spline parameter between keyframes where flythrough moves at constant speed
along the path, and its open ends are natural (zero curvature) where flythrough's reflect the neighbour key.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from flythrough.capture import Capture
from flythrough.capture.build import Imported, comment, mean_up
from flythrough.capture.nerfstudio import Keyframes
from flythrough.curves.quaternion import from_matrix
from flythrough.errors import InputError

#: Poses along the spec's path to measure how far the file's camera_path lies from the path itself.
SHAPE_SAMPLES = 20001


def keyframed(keyframes: Keyframes, *, scene: Mapping[str, Any], sampled: Capture | None = None,
              source: Path | None = None) -> Imported:
    """Spec data keyed by the viewer's keyframes; ``sampled`` (the file's camera_path) is compared with it."""
    matrices = keyframes.camera_to_world
    position = matrices[:, :3, 3]
    steps = np.linalg.norm(np.diff(np.concatenate([position, position[:1]]) if keyframes.closed else position,
                                   axis=0), axis=1)
    if (steps == 0).any():
        i = int(np.flatnonzero(steps == 0)[0])
        raise InputError(f"keyframes[{i}] and keyframes[{(i + 1) % len(position)}] share the position "
                         f"{position[i].tolist()} (a pan on the spot): a flythrough path cannot hold the camera "
                         "still between keys yet; import its camera_path smoothed (--keys N instead of "
                         "--keyframes), or move one keyframe a little")
    tension = keyframes.tension
    path: dict[str, Any] = {
        "closed": keyframes.closed, "sync": "keys", "timing": "constant",
        "position": {"kind": "kochanek-bartels", "tension": tension, "keys": position.tolist(),
                     "times": keyframes.times.tolist()},
        "orientation": {"tension": tension, "keys": from_matrix(matrices[:, :3, :3]).tolist()},
    }
    camera: dict[str, Any] = dict(keyframes.lens)
    if keyframes.fov is not None:
        camera["fov"] = float(keyframes.fov[0])
        if np.ptp(keyframes.fov) > 0:
            path["fov"] = {"kind": "kochanek-bartels", "tension": tension, "keys": keyframes.fov.tolist()}
    data = {"scene": {**scene, **mean_up(matrices)},
            "output": {"width": keyframes.width, "height": keyframes.height, "fps": keyframes.fps or 30.0},
            "camera": camera, "path": path}
    paragraphs = [f"flythrough shot from the nerfstudio viewer's {len(position)} keyframes of "
                  f"{source.name if source else 'a camera path'}: Kochanek-Bartels keys (tension = smoothness_value "
                  f"{tension:g}), transitions as key times, {'closed' if keyframes.closed else 'open'} (is_cycle)."]
    summary = f"{len(position)} keys from the viewer's keyframes"
    if sampled is not None and len(sampled):
        distance, shape, angle, fov = _deviation(data, sampled, source)
        ends = "" if keyframes.closed else ", at the open ends"
        paragraphs.append(
            f"Against the file's camera_path ({len(sampled)} frames): the path itself within {shape.max():.3g} "
            f"(scene units{ends}); frame by frame position RMS {_rms(distance):.3g}, max {distance.max():.3g} (the "
            f"viewer moves uniformly in its spline parameter, flythrough at constant speed along the path); view "
            f"RMS {_rms(angle):.3g} deg, max {angle.max():.3g} deg; fov max {fov.max():.3g} deg.")
        summary += f", within {distance.max():.3g} units and {angle.max():.3g} deg of its camera_path"
    return Imported(data=data, header=comment(*paragraphs), summary=summary)


def _deviation(data: dict[str, Any], sampled: Capture, source: Path | None) -> tuple[np.ndarray, ...]:
    """Per camera_path frame: the distance to the spec's pose at its time, to the spec's path anywhere, and the
    view angle (deg) and fov difference (deg) at its time."""
    from flythrough.animation.camera import poses_at
    from flythrough.spec import parse_spec

    shot = parse_spec(data, source=source or Path("camera_path.toml"))
    seconds = sampled.seconds or shot.output.duration
    poses = poses_at(shot, np.arange(len(sampled)) / len(sampled) * seconds)
    distance = np.linalg.norm(poses.position - sampled.position, axis=1)
    dense = poses_at(shot, np.linspace(0.0, shot.output.duration, SHAPE_SAMPLES)).position
    shape = np.array([np.linalg.norm(dense - point, axis=1).min() for point in sampled.position])
    cosine = np.einsum("ij,ij->i", -poses.camera_to_world[:, :3, 2], sampled.forward)
    angle = np.degrees(np.arccos(np.clip(cosine, -1.0, 1.0)))
    fov = np.abs(poses.fov - sampled.fov) if sampled.fov is not None else np.zeros(1)
    return distance, shape, angle, fov


def _rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(values**2)))

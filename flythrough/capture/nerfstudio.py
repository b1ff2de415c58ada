"""nerfstudio's ``camera_path.json``, read as ``ns-render camera-path`` reads it, and its viewer ``keyframes``.

ns-render takes each ``camera_to_world`` as 16 numbers viewed as 4x4 (a flat list or nested rows), ``fov`` in
vertical degrees, ``render_width``/``render_height``, ``camera_type`` compared without case (a missing one is
perspective). The viewer also writes ``keyframes`` (``matrix``, ``fov``, ``aspect``, transition overrides),
``default_fov``, ``default_transition_sec``, ``is_cycle`` and ``smoothness_value`` (its Kochanek-Bartels
tension). Matrices are camera-to-world in OpenGL camera axes, flythrough's own convention.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from flythrough.capture import Capture, check_count, check_position
from flythrough.errors import InputError

#: ns-render's camera types that are not a pinhole camera: flythrough cannot render them.
UNSUPPORTED_TYPES = ("fisheye", "equirectangular", "omnidirectional", "vr180")
#: Relative difference between a camera's aspect and the render's above which the import warns.
ASPECT_TOLERANCE = 1e-6


def read_camera_path(data: Mapping[str, Any]) -> Capture:
    """The cameras of a camera_path.json (``data`` as JSON gives it)."""
    width, height = _size(data)
    _check_camera_type(data)
    cameras = _list(data, "camera_path")
    matrices = np.array([_matrix(camera, f"camera_path[{i}]", "camera_to_world") for i, camera in enumerate(cameras)])
    fov = np.array([_number(camera, f"camera_path[{i}]", "fov") for i, camera in enumerate(cameras)])
    warnings = []
    if data.get("crop") is not None:
        warnings.append("crop: the crop box is not carried over (flythrough renders the whole scene)")
    timed = [i for i, camera in enumerate(cameras) if isinstance(camera, Mapping) and "render_time" in camera]
    if timed:
        warnings.append(f"camera_path[{timed[0]}].render_time: render times (of a dynamic scene) are not carried "
                        f"over ({len(timed)} cameras have one)")
    warnings.extend(_aspect_warnings(cameras, "camera_path", width / height))
    return Capture(camera_to_world=matrices, fov=fov, width=width, height=height, fps=_optional(data, "fps"),
                   seconds=_optional(data, "seconds"), kind="nerfstudio camera_path",
                   warnings=tuple(warnings), closed=_cycle(data))


@dataclass(frozen=True)
class Keyframes:
    """The viewer's keyframes: what its spline interpolates, before it samples ``camera_path``.

    camera_to_world : (K, 4, 4) float; fov : (K,) vertical degrees
    times : (K,) seconds at which each keyframe is passed, (K + 1,) when closed (the return to keyframe 0)
    tension : the viewer's ``smoothness_value``, its Kochanek-Bartels tension for position, orientation and fov
    """

    camera_to_world: np.ndarray
    fov: np.ndarray
    times: np.ndarray
    tension: float
    closed: bool
    width: int
    height: int
    fps: float | None
    warnings: tuple[str, ...]


def read_keyframes(data: Mapping[str, Any]) -> Keyframes:
    """The keyframes of a viewer-written camera_path.json; transition overrides become key times.

    As the viewer computes them: keyframe i (i >= 1) is reached ``override_transition_sec`` after keyframe
    i - 1 when ``override_transition_enabled``, else ``default_transition_sec`` after it; a cycle returns to
    keyframe 0 after keyframe 0's transition.
    """
    width, height = _size(data)
    _check_camera_type(data)
    frames = _list(data, "keyframes")
    if len(frames) < 2:
        raise InputError(f"keyframes: expected at least 2 keyframes, got {len(frames)}")
    matrices = np.array([_matrix(frame, f"keyframes[{i}]", "matrix") for i, frame in enumerate(frames)])
    fov = np.array([_number(frame, f"keyframes[{i}]", "fov") for i, frame in enumerate(frames)])
    default = _optional(data, "default_transition_sec")
    closed = _cycle(data)
    steps = []
    for i in [*range(1, len(frames)), *([0] if closed else [])]:
        frame = frames[i]
        if frame.get("override_transition_enabled") and frame.get("override_transition_sec") is not None:
            step = _number(frame, f"keyframes[{i}]", "override_transition_sec")
        elif default is not None:
            step = default
        else:
            raise InputError(f"keyframes[{i}]: no transition time (give default_transition_sec)")
        if not step > 0:
            raise InputError(f"keyframes[{i}]: expected a transition of more than 0 s, got {step!r}")
        steps.append(step)
    tension = _optional(data, "smoothness_value") or 0.0
    if not 0.0 <= tension <= 1.0:
        raise InputError(f"smoothness_value: expected a number in [0, 1] (the viewer's tension), got {tension!r}")
    warnings = []
    if data.get("crop") is not None:
        warnings.append("crop: the crop box is not carried over (flythrough renders the whole scene)")
    timed = [i for i, frame in enumerate(frames) if frame.get("override_time_enabled")]
    if timed:
        warnings.append(f"keyframes[{timed[0]}].render_time: render times (of a dynamic scene) are not carried over")
    warnings.extend(_aspect_warnings(frames, "keyframes", width / height))
    return Keyframes(camera_to_world=matrices, fov=fov, times=np.concatenate([[0.0], np.cumsum(steps)]),
                     tension=float(tension), closed=closed, width=width, height=height,
                     fps=_optional(data, "fps"), warnings=tuple(warnings))


def _size(data: Mapping[str, Any]) -> tuple[int, int]:
    size = []
    for name in ("render_width", "render_height"):
        value = data.get(name)
        if isinstance(value, bool) or not isinstance(value, int | float) or value < 1 or value != int(value):
            raise InputError(f"{name}: expected a positive whole number of pixels, got {value!r}")
        size.append(int(value))
    return size[0], size[1]


def _check_camera_type(data: Mapping[str, Any]) -> None:
    kind = data.get("camera_type", "perspective")
    if not isinstance(kind, str) or kind.lower() != "perspective":
        known = f" ({kind} is ns-render's, not a pinhole camera)" if str(kind).lower() in UNSUPPORTED_TYPES else ""
        raise InputError(f"camera_type: expected 'perspective' (in any case), got {kind!r}{known}")


def _cycle(data: Mapping[str, Any]) -> bool | None:
    value = data.get("is_cycle")
    if value is not None and not isinstance(value, bool):
        raise InputError(f"is_cycle: expected true or false, got {value!r}")
    return value


def _list(data: Mapping[str, Any], name: str) -> list[Mapping[str, Any]]:
    items = data.get(name)
    if isinstance(items, list):
        check_count(len(items), name)
    if not isinstance(items, list) or not items or not all(isinstance(item, Mapping) for item in items):
        raise InputError(f"{name}: expected a non-empty list of camera objects, got {_short(items)}")
    return items


def _matrix(camera: Mapping[str, Any], where: str, name: str) -> np.ndarray:
    """16 finite numbers, flat or as 4 rows of 4 (ns-render views either as 4x4)."""
    value = camera.get(name)
    try:
        matrix = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        matrix = np.zeros(0)
    if matrix.size != 16 or matrix.shape not in ((16,), (4, 4)) or not np.isfinite(matrix).all():
        raise InputError(f"{where}.{name}: expected 16 finite numbers (flat, row-major, or 4 rows of 4), "
                         f"got {_short(value)}")
    matrix = matrix.reshape(4, 4)
    rotation = matrix[:3, :3]
    if not np.allclose(matrix[3], [0, 0, 0, 1]) or not np.allclose(rotation.T @ rotation, np.eye(3), atol=1e-6):
        raise InputError(f"{where}.{name}: expected a rigid camera-to-world matrix (orthonormal rotation, last "
                         f"row 0 0 0 1), got {matrix.tolist()}")
    check_position(matrix[:3, 3], f"{where}.{name}")
    return matrix


def _number(item: Mapping[str, Any], where: str, name: str) -> float:
    value = item.get(name)
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise InputError(f"{where}.{name}: expected a finite number, got {_short(value)}")
    return float(value)


def _optional(data: Mapping[str, Any], name: str) -> float | None:
    """A top-level number >= 0, or None when the field is missing or null."""
    value = data.get(name)
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value) or value < 0:
        raise InputError(f"{name}: expected a finite number >= 0, got {_short(value)}")
    return float(value)


def _aspect_warnings(cameras: Sequence[Mapping[str, Any]], name: str, aspect: float) -> list[str]:
    """One warning naming the first camera whose ``aspect`` differs from the render's width / height."""
    off = [i for i, camera in enumerate(cameras) if isinstance(camera.get("aspect"), int | float)
           and abs(camera["aspect"] - aspect) > ASPECT_TOLERANCE * aspect]
    if not off:
        return []
    first = cameras[off[0]]["aspect"]
    return [f"{name}[{off[0]}].aspect: {first:g} differs from the render's {aspect:g} (render_width / "
            f"render_height) in {len(off)} cameras; the spec renders at the render's size"]


def _short(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."

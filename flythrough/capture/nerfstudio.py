"""nerfstudio's ``camera_path.json``, read as ``ns-render camera-path`` reads it, and its viewer ``keyframes``.

ns-render takes each ``camera_to_world`` as 16 numbers viewed as 4x4 (a flat list or nested rows), ``fov`` in
vertical degrees, ``render_width``/``render_height``, ``camera_type`` compared without case (a missing one is
perspective; :func:`camera_lens` reads the others). The viewer also writes ``keyframes`` (``matrix``, ``fov``,
``aspect``, transition overrides), ``default_fov``, ``default_transition_sec``, ``is_cycle`` and
``smoothness_value`` (its Kochanek-Bartels tension). Matrices are camera-to-world in OpenGL camera axes,
flythrough's own convention.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from flythrough.animation.lens import MAX_FISHEYE_FOV
from flythrough.capture import Capture, check_count, check_position
from flythrough.errors import InputError

#: ns-render's camera types flythrough has no projection for.
UNSUPPORTED_TYPES = ("vr180",)
#: The interpupillary distance ns-render's omni-directional stereo uses (scene units, metres).
NERFSTUDIO_IPD = 0.064
#: Relative difference between a camera's aspect and the render's above which the import warns.
ASPECT_TOLERANCE = 1e-6


def read_camera_path(data: Mapping[str, Any]) -> Capture:
    """The cameras of a camera_path.json (``data`` as JSON gives it)."""
    width, height = _size(data)
    if data.get("camera_path") == [] and data.get("keyframes"):
        raise InputError("camera_path: empty (nerfstudio's viewer writes no camera for a single keyframe); import "
                         "the keyframe with --keyframes: a still camera")
    cameras = _list(data, "camera_path")
    matrices = np.array([_matrix(camera, f"camera_path[{i}]", "camera_to_world") for i, camera in enumerate(cameras)])
    matrices = original_world(matrices, data)
    fov = np.array([_number(camera, f"camera_path[{i}]", "fov") for i, camera in enumerate(cameras)])
    lens, fov, height, warnings = camera_lens(data, fov, "camera_path", width=width, height=height)
    if data.get("crop") is not None:
        warnings.append("crop: the crop box is not carried over (flythrough renders the whole scene)")
    timed = [i for i, camera in enumerate(cameras) if isinstance(camera, Mapping) and "render_time" in camera]
    if timed:
        warnings.append(f"camera_path[{timed[0]}].render_time: render times (of a dynamic scene) are not carried "
                        f"over ({len(timed)} cameras have one)")
    warnings.extend(_aspect_warnings(cameras, "camera_path", width / height))
    return Capture(camera_to_world=matrices, fov=fov, width=width, height=height, fps=_optional(data, "fps"),
                   seconds=_optional(data, "seconds"), kind="nerfstudio camera_path",
                   warnings=tuple(warnings), closed=_closed(data), up=nerfstudio_up(data), lens=lens)


@dataclass(frozen=True)
class Keyframes:
    """The viewer's keyframes: what its spline interpolates, before it samples ``camera_path``.

    camera_to_world : (K, 4, 4) float; fov : (K,) vertical degrees, None for a panorama or a fisheye (whose
    field of view is in ``lens``); lens : the spec's [camera] fields of a camera_type other than perspective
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
    lens: Mapping[str, Any] = field(default_factory=dict)
    up: tuple[float, float, float] | None = None


def read_keyframes(data: Mapping[str, Any]) -> Keyframes:
    """The keyframes of a viewer-written camera_path.json; transition overrides become key times.

    As the viewer computes them: keyframe i (i >= 1) is reached ``override_transition_sec`` after keyframe
    i - 1 when ``override_transition_enabled``, else ``default_transition_sec`` after it; a cycle returns to
    keyframe 0 after keyframe 0's transition.
    """
    width, height = _size(data)
    frames = _list(data, "keyframes")
    matrices = np.array([_matrix(frame, f"keyframes[{i}]", "matrix") for i, frame in enumerate(frames)])
    matrices = original_world(matrices, data)
    fov = np.array([_number(frame, f"keyframes[{i}]", "fov") for i, frame in enumerate(frames)])
    lens, fov, height, warnings = camera_lens(data, fov, "keyframes", width=width, height=height)
    default = _optional(data, "default_transition_sec")
    closed = _cycle(data)
    steps = []
    for i in [*range(1, len(frames)), *([0] if closed and len(frames) > 1 else [])]:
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
    if data.get("crop") is not None:
        warnings.append("crop: the crop box is not carried over (flythrough renders the whole scene)")
    timed = [i for i, frame in enumerate(frames) if frame.get("override_time_enabled")]
    if timed:
        warnings.append(f"keyframes[{timed[0]}].render_time: render times (of a dynamic scene) are not carried over")
    warnings.extend(_aspect_warnings(frames, "keyframes", width / height))
    return Keyframes(camera_to_world=matrices, fov=fov, times=np.concatenate([[0.0], np.cumsum(steps)]),
                     tension=float(tension), closed=closed, width=width, height=height,
                     fps=_optional(data, "fps"), warnings=tuple(warnings), up=nerfstudio_up(data),
                     lens=lens)


def nerfstudio_up(data: Mapping[str, Any]) -> tuple[float, float, float]:
    """nerfstudio's world up (+Z: its viewer's and its datasets') in the file's original world, so that a path
    imported from it and exported again lands in the same world."""
    turned = original_world(np.eye(4)[None], data)[0, :3, :3]
    return tuple(float(v) for v in turned[:, 2])


def original_world(matrices: np.ndarray, data: Mapping[str, Any]) -> np.ndarray:
    """Camera-to-world (N, 4, 4) in the data's original world: a file's ``applied_transform`` (3 x 4 or 4 x 4,
    original -> saved, as nerfstudio's transforms.json and flythrough's exports give it; flythrough's instant-ngp
    sets give it as ``flythrough.applied_rotation``) and ``applied_scale``
    (saved positions = applied_scale x the transformed original) undone; as given when the file has neither."""
    transform, scale = data.get("applied_transform"), data.get("applied_scale")
    notes = data.get("flythrough")
    if transform is None and isinstance(notes, Mapping):  # flythrough's instant-ngp sets say it only there
        transform = notes.get("applied_rotation")
    if transform is None and scale is None:
        return matrices
    full = np.eye(4)
    if transform is not None:
        try:
            given = np.array(transform, dtype=np.float64)
        except (TypeError, ValueError):
            given = np.zeros(0)
        if given.shape not in ((3, 4), (4, 4)) or not np.isfinite(given).all():
            raise InputError(f"applied_transform: expected 3 rows of 4 finite numbers, got {_short(transform)}")
        full[:3] = given[:3]
        rotation = full[:3, :3]
        if not np.allclose(rotation.T @ rotation, np.eye(3), atol=1e-6):
            raise InputError(f"applied_transform: expected a rotation and translation, got {given[:3].tolist()}")
    factor = 1.0
    if scale is not None:
        if isinstance(scale, bool) or not isinstance(scale, int | float) or not 0 < scale < math.inf:
            raise InputError(f"applied_scale: expected a number > 0, got {_short(scale)}")
        factor = float(scale)
    scaled = np.array(matrices, dtype=np.float64)
    scaled[:, :3, 3] /= factor
    back = np.linalg.inv(full) @ scaled
    back[:, 3] = [0.0, 0.0, 0.0, 1.0]
    return back


def _size(data: Mapping[str, Any]) -> tuple[int, int]:
    size = []
    for name in ("render_width", "render_height"):
        value = data.get(name)
        if isinstance(value, bool) or not isinstance(value, int | float) or value < 1 or value != int(value):
            raise InputError(f"{name}: expected a positive whole number of pixels, got {value!r}")
        size.append(int(value))
    return size[0], size[1]


def camera_lens(data: Mapping[str, Any], fov: np.ndarray, name: str, *, width: int,
                height: int) -> tuple[dict[str, Any], np.ndarray | None, int, list[str]]:
    """(the spec's [camera] lens fields, the fov the spec keeps (None: none), the frame's height, warnings) of a
    camera path's ``camera_type``, read as ns-render reads it:

    - "perspective" (or missing): a pinhole of ``fov``;
    - "fisheye": equidistant, with the focal length of a pinhole of ``fov``: f = (h/2) / tan(fov/2), so
      ``fisheye_fov`` = h / f radians = 2 tan(fov/2);
    - "equirectangular": the full sphere (``fov`` unused), a 2:1 frame;
    - "omnidirectional": omni-directional stereo, each eye an equirectangular render_width x render_height,
      stacked left over right (6.4 cm apart): ``stereo = "top-bottom"``, twice the height;
    - "vr180" (two half spheres side by side) has no flythrough projection: refused.
    """
    kind = data.get("camera_type", "perspective")
    kind = kind.lower() if isinstance(kind, str) else kind
    known = ("perspective", "fisheye", "equirectangular", "omnidirectional")
    if kind not in known:
        hint = (" (two half spheres side by side: flythrough renders the full sphere, omnidirectional)"
                if kind in UNSUPPORTED_TYPES else "")
        raise InputError(f"camera_type: expected one of {', '.join(known)} (in any case), got {kind!r}{hint}")
    if kind == "perspective":
        return {}, fov, height, []
    warnings = []
    if kind == "fisheye":
        spans = np.degrees(2.0 * np.tan(np.radians(fov) / 2.0))
        if spans[0] > MAX_FISHEYE_FOV:
            raise InputError(f"{name}[0].fov: a nerfstudio fisheye of fov {fov[0]:g} degrees spans "
                             f"{spans[0]:.4g} degrees over the frame's height (r = f theta); flythrough's "
                             f"fisheye_fov is at most {MAX_FISHEYE_FOV:g}")
        if np.ptp(fov) > 0:
            warnings.append(f"{name}[].fov: a fisheye's field of view cannot be keyed; the spec keeps the "
                            f"first's, fisheye_fov = {spans[0]:.6g}")
        warnings.append("camera_type: fisheye: flythrough's fisheye sees the circle of fisheye_fov as tall as "
                        "the frame; ns-render also fills the corners beyond it")
        return {"projection": "fisheye", "fisheye_fov": float(spans[0])}, None, height, warnings
    if width != 2 * height:
        raise InputError(f"render_width, render_height: an {kind} camera's frame is 2:1 (the full sphere), got "
                         f"{width}x{height}")
    if kind == "equirectangular":
        return {"projection": "equirectangular"}, None, height, warnings
    return ({"projection": "equirectangular", "stereo": "top-bottom", "ipd": NERFSTUDIO_IPD}, None, 2 * height,
            warnings)


def _cycle(data: Mapping[str, Any]) -> bool | None:
    value = data.get("is_cycle")
    if value is not None and not isinstance(value, bool):
        raise InputError(f"is_cycle: expected true or false, got {value!r}")
    return value


def _closed(data: Mapping[str, Any]) -> bool | None:
    """Whether the cameras are a loop: flythrough's own word (its exports' ``flythrough.closed``: their viewer
    keyframes are an open list even for a loop), else is_cycle."""
    notes = data.get("flythrough")
    if isinstance(notes, Mapping) and isinstance(notes.get("closed"), bool):
        return notes["closed"]
    return _cycle(data)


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

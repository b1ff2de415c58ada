"""nerfstudio / instant-ngp ``transforms.json``: ``frames[].transform_matrix`` (camera-to-world, OpenGL axes).

Intrinsics come from the frame or, where the frame has none, the file (nerfstudio reads per-frame ones first):
``fl_y`` with ``h``, else ``camera_angle_y``, else ``camera_angle_x`` (radians, horizontal) with ``w`` and ``h``,
else ``fl_x`` (square pixels). Frames are taken in the file's order (the capture's order as
``ns-process-data`` and instant-ngp's ``colmap2nerf`` write them).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from flythrough.capture import Capture, check_count, with_intrinsics
from flythrough.capture.nerfstudio import _matrix
from flythrough.errors import InputError


def read_transforms(data: Mapping[str, Any]) -> Capture:
    """The cameras of a transforms.json (``data`` as JSON gives it)."""
    frames = data.get("frames")
    if isinstance(frames, list):
        check_count(len(frames), "frames")
    if not isinstance(frames, list) or not frames or not all(isinstance(frame, Mapping) for frame in frames):
        raise InputError("frames: expected a non-empty list of frame objects with transform_matrix")
    matrices = np.array([_matrix(frame, f"frames[{i}]", "transform_matrix") for i, frame in enumerate(frames)])
    intrinsics = [_intrinsics({**data, **frame}) for frame in frames]
    warnings = []
    if any(item is None for item in intrinsics):
        warnings.append("fl_y: no intrinsics (fl_y with h, camera_angle_y, or camera_angle_x with w and h); "
                        "the spec keeps the default fov")
        intrinsics = None
    return with_intrinsics(matrices, intrinsics, kind="transforms.json", warnings=warnings, size_field="frames[].w, h")


def _intrinsics(fields: Mapping[str, Any]) -> tuple[float, int | None, int | None] | None:
    """(vertical fov in degrees, w, h) of one frame's merged fields, or None when they do not say."""
    w, h = _pixels(fields, "w"), _pixels(fields, "h")
    if "fl_y" in fields and h is not None:
        return math.degrees(2 * math.atan(h / (2 * _positive(fields, "fl_y")))), w, h
    if "camera_angle_y" in fields:
        return math.degrees(_positive(fields, "camera_angle_y")), w, h
    if "camera_angle_x" in fields and w is not None and h is not None:
        half = math.tan(_positive(fields, "camera_angle_x") / 2) * h / w
        return math.degrees(2 * math.atan(half)), w, h
    if "fl_x" in fields and h is not None:
        return math.degrees(2 * math.atan(h / (2 * _positive(fields, "fl_x")))), w, h
    return None


def _pixels(fields: Mapping[str, Any], name: str) -> int | None:
    value = fields.get(name)
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float) or value < 1 or value != int(value):
        raise InputError(f"{name}: expected a positive whole number of pixels, got {value!r}")
    return int(value)


def _positive(fields: Mapping[str, Any], name: str) -> float:
    value = fields.get(name)
    if isinstance(value, bool) or not isinstance(value, int | float) or not 0 < value < math.inf:
        raise InputError(f"{name}: expected a positive number, got {value!r}")
    return float(value)

"""nerfstudio / instant-ngp ``transforms.json``: ``frames[].transform_matrix`` (camera-to-world, OpenGL axes).

Intrinsics come from the frame or, where the frame has none, the file (nerfstudio reads per-frame ones first):
``fl_y`` with ``h``, else ``camera_angle_y``, else ``camera_angle_x`` (radians, horizontal) with ``w`` and ``h``,
else ``fl_x`` (square pixels). ``camera_model`` (nerfstudio's; instant-ngp's files have none and are OPENCV):
OPENCV carries ``k1, k2, p1, p2`` over as ``distortion`` (its ``k3``, if any, is not: a warning), OPENCV_FISHEYE
is an equidistant fisheye of ``fisheye_fov = h / fl_y`` radians with ``k1..k4``, EQUIRECTANGULAR the full sphere.
Frames are taken in the file's order (the capture's order as
``ns-process-data`` and instant-ngp's ``colmap2nerf`` write them). Poses are taken back to the data's original
world: ``applied_transform`` and ``applied_scale`` (nerfstudio's record of what processing did to it) undone.
instant-ngp's ``scale`` and ``offset`` are not applied: they are how instant-ngp maps the file's world into its
unit cube when it loads it, not a change of the file's poses.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from flythrough.animation.lens import MAX_FISHEYE_FOV
from flythrough.capture import Capture, check_count, with_intrinsics
from flythrough.capture.nerfstudio import _matrix, original_world
from flythrough.errors import InputError


def read_transforms(data: Mapping[str, Any]) -> Capture:
    """The cameras of a transforms.json (``data`` as JSON gives it)."""
    frames = data.get("frames")
    if isinstance(frames, list):
        check_count(len(frames), "frames")
    if not isinstance(frames, list) or not frames or not all(isinstance(frame, Mapping) for frame in frames):
        raise InputError("frames: expected a non-empty list of frame objects with transform_matrix")
    matrices = np.array([_matrix(frame, f"frames[{i}]", "transform_matrix") for i, frame in enumerate(frames)])
    matrices = original_world(matrices, data)
    merged = [{**data, **frame} for frame in frames]
    warnings: list[str] = []
    lenses = [_lens(fields, f"frames[{i}]", warnings) for i, fields in enumerate(merged)]
    intrinsics = [_intrinsics(fields, lens) for fields, lens in zip(merged, lenses, strict=True)]
    if any(item is None for item in intrinsics):
        warnings.append("fl_y: no intrinsics (fl_y with h, camera_angle_y, or camera_angle_x with w and h); "
                        "the spec keeps the default fov")
        intrinsics = None
    return with_intrinsics(matrices, intrinsics, kind="transforms.json", warnings=list(dict.fromkeys(warnings)),
                           size_field="frames[].w, h", lenses=lenses)


#: nerfstudio's camera models (its CAMERA_MODEL_TO_TYPE) flythrough renders: the perspective ones read k1, k2,
#: p1, p2 whatever their name, as its dataparser does.
CAMERA_MODELS = ("SIMPLE_PINHOLE", "PINHOLE", "SIMPLE_RADIAL", "RADIAL", "OPENCV", "OPENCV_FISHEYE", "EQUIRECTANGULAR")


def _lens(fields: Mapping[str, Any], where: str, warnings: list[str]) -> dict[str, Any]:
    """The spec's [camera] lens fields of one frame's merged fields (empty: a pinhole)."""
    model = fields.get("camera_model", "OPENCV")
    if not isinstance(model, str) or model.upper() not in CAMERA_MODELS:
        raise InputError(f"{where}.camera_model: expected one of {', '.join(CAMERA_MODELS)}, got {model!r}")
    model = model.upper()
    if model == "EQUIRECTANGULAR":
        return {"projection": "equirectangular"}
    names = ("k1", "k2", "k3", "k4") if model == "OPENCV_FISHEYE" else ("k1", "k2", "p1", "p2")
    coefficients = [_finite(fields, name) for name in names]
    if model == "OPENCV_FISHEYE":
        if ("fl_y" not in fields and "fl_x" not in fields) or _pixels(fields, "h") is None:
            raise InputError(f"{where}: an OPENCV_FISHEYE camera needs fl_y (or fl_x) and h for its field of view")
        focal = _positive(fields, "fl_y" if "fl_y" in fields else "fl_x")
        span = math.degrees(_pixels(fields, "h") / focal)
        if span > MAX_FISHEYE_FOV:
            raise InputError(f"{where}.fl_y: a fisheye of focal length {focal:g} px spans {span:.4g} degrees over "
                             f"h; flythrough's fisheye_fov is at most {MAX_FISHEYE_FOV:g}")
        lens: dict[str, Any] = {"projection": "fisheye", "fisheye_fov": span}
        return lens | ({"distortion": coefficients} if any(coefficients) else {})
    if _finite(fields, "k3"):
        warnings.append("k3: the sixth-order radial term is not carried over (flythrough's perspective distortion "
                        "is OPENCV's [k1, k2, p1, p2])")
    return {"distortion": coefficients} if any(coefficients) else {}


def _intrinsics(fields: Mapping[str, Any], lens: Mapping[str, Any]) -> tuple[float | None, int | None,
                                                                               int | None] | None:
    """(vertical fov in degrees, w, h) of one frame's merged fields, or None when they do not say (a panorama or
    a fisheye: no fov, its ``lens`` says it)."""
    w, h = _pixels(fields, "w"), _pixels(fields, "h")
    if lens.get("projection") in ("equirectangular", "fisheye"):
        return None, w, h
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


def _finite(fields: Mapping[str, Any], name: str) -> float:
    """A distortion coefficient: a finite number, 0 when missing."""
    value = fields.get(name, 0.0)
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise InputError(f"{name}: expected a finite number, got {value!r}")
    return float(value)


def _positive(fields: Mapping[str, Any], name: str) -> float:
    value = fields.get(name)
    if isinstance(value, bool) or not isinstance(value, int | float) or not 0 < value < math.inf:
        raise InputError(f"{name}: expected a positive number, got {value!r}")
    return float(value)

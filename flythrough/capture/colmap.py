"""COLMAP text models: ``images.txt`` (world-to-camera quaternion and translation, OpenCV camera axes) and,
where it lies beside it, ``cameras.txt`` for the field of view and the lens: SIMPLE_RADIAL (``k``), RADIAL
(``k1 k2``), OPENCV (``k1 k2 p1 p2``) and FULL_OPENCV's first four become the perspective ``distortion``
[k1, k2, p1, p2]; OPENCV_FISHEYE (``k1..k4``), SIMPLE_RADIAL_FISHEYE and RADIAL_FISHEYE (the same equidistant
model with fewer terms) a fisheye of ``fisheye_fov = HEIGHT / fy`` radians. What a model holds beyond that
(FULL_OPENCV's k3..k6, FOV's and THIN_PRISM_FISHEYE's terms) is not carried over, with a warning.

Each image line is ``IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME`` followed by a line of 2-D points (possibly
empty). The world-to-camera rotation R and translation t give the camera-to-world pose ``[R^T | -R^T t]``;
OpenCV's camera looks along +Z with +Y down, so its Y and Z axes are negated for flythrough's OpenGL camera.
Images are ordered by NAME: image ids follow registration, not the capture, while frame names follow the capture.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

from flythrough.animation.lens import MAX_FISHEYE_FOV
from flythrough.capture import Capture, check_count, check_position, with_intrinsics
from flythrough.errors import InputError

#: Camera models whose second parameter is fy; the others have one focal length f first.
SEPARATE_FY = ("PINHOLE", "OPENCV", "OPENCV_FISHEYE", "FULL_OPENCV", "THIN_PRISM_FISHEYE")
SINGLE_F = ("SIMPLE_PINHOLE", "SIMPLE_RADIAL", "RADIAL", "SIMPLE_RADIAL_FISHEYE", "RADIAL_FISHEYE", "FOV")
#: OpenCV camera axes (x right, y down, z forward) to OpenGL's (x right, y up, z back).
OPENCV_TO_OPENGL = np.diag([1.0, -1.0, -1.0])


def read_colmap(images: str | Iterable[str], *, cameras: str | None = None) -> Capture:
    """The cameras of an images.txt (its text, or its lines as they are read), with the fov from a cameras.txt
    text when given. Each image line is followed by its POINTS2D line (skipped as it comes); an image line where
    that was due (a file whose blank lines were stripped) is read as the image it is, with a warning."""
    lines = images.splitlines() if isinstance(images, str) else images
    records = []
    points_due = False
    unpaired = 0
    for line in lines:
        if line.lstrip().startswith("#"):
            continue
        fields = line.split()
        if points_due:
            points_due = False
            if not _image_line(fields):
                continue
            unpaired += 1
        if not fields:
            continue
        number = len(records) + 1
        if len(fields) < 10:
            raise InputError(f"image line {number}: expected IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME, "
                             f"got {line.strip()[:80]!r} (not a COLMAP images.txt?)")
        try:
            values = np.array([float(v) for v in fields[1:8]])
            camera_id = int(fields[8])
        except ValueError:
            raise InputError(f"image line {number}: expected numbers for QW..TZ and CAMERA_ID, got "
                             f"{line.strip()[:80]!r} (not a COLMAP images.txt?)") from None
        if not np.isfinite(values).all() or not np.linalg.norm(values[:4]) > 0:
            raise InputError(f"image {fields[9]}: expected a finite, non-zero quaternion, got {fields[1:5]}")
        check_position(values[4:7], f"image {fields[9]}")  # |R^T t| = |t|: the camera centre's distance
        records.append((" ".join(fields[9:]), values, camera_id))
        check_count(len(records), "images.txt")
        points_due = True
    warnings: list[str] = []
    if unpaired:
        warnings.append(f"images.txt: {unpaired} image line(s) came where a POINTS2D line was due (the file lost "
                        "its blank lines?); each was read as an image")
    if not records:
        raise InputError("no image lines; expected IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME per image")
    records.sort(key=lambda record: record[0])
    matrices = np.array([_camera_to_world(values) for _, values, _ in records])
    used = lenses = None
    if cameras is None:
        warnings.append("cameras.txt: not found beside images.txt; the spec keeps the default fov")
    else:
        intrinsics = _cameras(cameras, warnings)
        missing = sorted({camera_id for _, _, camera_id in records} - set(intrinsics))
        if missing:
            raise InputError(f"cameras.txt: has no CAMERA_ID {missing[0]} that images.txt uses")
        used = [intrinsics[camera_id][:3] for _, _, camera_id in records]
        lenses = [intrinsics[camera_id][3] for _, _, camera_id in records]
    return with_intrinsics(matrices, used, kind="COLMAP images.txt", warnings=warnings, size_field="cameras.txt",
                           lenses=lenses)


def _image_line(fields: list[str]) -> bool:
    """Whether a line's fields are an image line rather than a POINTS2D line (X Y POINT3D_ID triples, numbers
    only): at least 10 fields, and a name that is not a number or a count that is not triples."""
    if len(fields) < 10:
        return False
    try:
        float(fields[9])
    except ValueError:
        return True
    return len(fields) % 3 != 0


def _camera_to_world(values: np.ndarray) -> np.ndarray:
    """4x4 camera-to-world (OpenGL axes) from COLMAP's world-to-camera QW QX QY QZ TX TY TZ."""
    w, x, y, z = values[:4] / np.linalg.norm(values[:4])
    rotation = np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])
    matrix = np.eye(4)
    matrix[:3, :3] = rotation.T @ OPENCV_TO_OPENGL
    matrix[:3, 3] = -rotation.T @ values[4:7]
    return matrix


#: Where each model's distortion terms start among its parameters, and how many become flythrough's four.
_TERMS = {"SIMPLE_RADIAL": (3, 1), "RADIAL": (3, 2), "OPENCV": (4, 4), "FULL_OPENCV": (4, 4),
          "OPENCV_FISHEYE": (4, 4), "SIMPLE_RADIAL_FISHEYE": (3, 1), "RADIAL_FISHEYE": (3, 2)}
FISHEYE_MODELS = ("OPENCV_FISHEYE", "SIMPLE_RADIAL_FISHEYE", "RADIAL_FISHEYE")


def _lens(model: str, params: list[float], fy: float, height: int, camera_id: int) -> tuple[dict, bool]:
    """(the spec's [camera] lens fields, whether terms were left out) of one camera."""
    start, count = _TERMS.get(model, (len(params), 0))
    terms = params[start:start + count]
    coefficients = [*terms, *[0.0] * (4 - len(terms))]
    left_out = any(params[start + count:]) if model in _TERMS else any(params[4 if model in SEPARATE_FY else 3:])
    if model in FISHEYE_MODELS:
        span = math.degrees(height / fy)
        if span > MAX_FISHEYE_FOV:
            raise InputError(f"cameras.txt: camera {camera_id} ({model}, fy {fy:g} px) spans {span:.4g} degrees over "
                             f"its height; flythrough's fisheye_fov is at most {MAX_FISHEYE_FOV:g}")
        lens = {"projection": "fisheye", "fisheye_fov": span}
        return lens | ({"distortion": coefficients} if any(coefficients) else {}), left_out
    return ({"distortion": coefficients} if any(coefficients) else {}), left_out


def _cameras(text: str, warnings: list[str]) -> dict[int, tuple[float, int, int, dict]]:
    """CAMERA_ID -> (vertical fov in degrees, width, height, lens fields) of a cameras.txt text."""
    result = {}
    distorted = []
    for line in text.splitlines():
        fields = line.split()
        if not fields or fields[0].startswith("#"):
            continue
        model = fields[1].upper() if len(fields) > 1 else ""
        try:
            camera_id, width, height = int(fields[0]), int(fields[2]), int(fields[3])
            params = [float(v) for v in fields[4:]]
            fy = params[1] if model in SEPARATE_FY else params[0]
        except (ValueError, IndexError):
            raise InputError(f"cameras.txt: expected CAMERA_ID MODEL WIDTH HEIGHT PARAMS..., got "
                             f"{line.strip()[:80]!r}") from None
        if model not in SEPARATE_FY + SINGLE_F:
            raise InputError(f"cameras.txt: camera {camera_id} has the unknown model {fields[1]!r}; expected one "
                             f"of {', '.join(SEPARATE_FY + SINGLE_F)}")
        if not (0 < fy < math.inf and 0 < height <= 10**6 and 0 < width <= 10**6):
            raise InputError(f"cameras.txt: camera {camera_id} needs a size of 1 to 1000000 pixels and a positive "
                             "focal length")
        lens, left_out = _lens(model, params, fy, height, camera_id)
        if left_out:
            distorted.append(camera_id)
        result[camera_id] = (math.degrees(2 * math.atan(height / (2 * fy))), width, height, lens)
    if distorted:
        warnings.append(f"cameras.txt: camera {distorted[0]}'s lens terms beyond OpenCV's four are not carried "
                        "over (flythrough's distortion is [k1, k2, p1, p2], or [k1..k4] for a fisheye)")
    return result

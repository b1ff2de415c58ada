"""Captured camera sequences in: nerfstudio camera paths, transforms.json training sets, COLMAP text models.

A reader turns a file into a :class:`Capture` (camera-to-world 4x4 poses in flythrough's OpenGL camera axes:
+X right, +Y up, looking along -Z), and :mod:`~flythrough.capture.build` turns a capture into spec data, either
one key per camera or smoothed by the least-squares fit of :mod:`~flythrough.capture.fit`. The format is found
from the file's content, never from its name: a JSON object with ``camera_path`` is a nerfstudio camera path,
one with ``frames`` a transforms.json, text whose lines hold ``IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME``
a COLMAP ``images.txt``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from flythrough.errors import InputError
from flythrough.limits import MAX_CAPTURE_CAMERAS, MAX_COORDINATE


def check_count(count: int, what: str) -> None:
    """Refuse a capture of more cameras than :data:`MAX_CAPTURE_CAMERAS` before any array is built for them."""
    if count > MAX_CAPTURE_CAMERAS:
        raise InputError(f"{what}: {count if count < 10**9 else 'over a billion'} cameras; import reads at most "
                         f"{MAX_CAPTURE_CAMERAS} (thin the capture, e.g. every n-th frame)")


def check_position(position: object, where: str) -> None:
    """Refuse a camera centre beyond the spec's coordinate bound (the path fit and the spec could not hold it)."""
    if not np.all(np.abs(np.asarray(position, dtype=np.float64)) <= MAX_COORDINATE):
        raise InputError(f"{where}: the camera position {np.asarray(position).tolist()} lies beyond "
                         f"±{MAX_COORDINATE:g}, the largest coordinate a spec may hold")


@dataclass(frozen=True)
class Capture:
    """A camera sequence as read from a file.

    camera_to_world : (N, 4, 4) float, OpenGL camera axes, the file's world units and axes
    fov : (N,) float, vertical degrees, or None when the file gives no intrinsics
    width, height : the images' size in pixels, or None
    fps, seconds : the file's frame rate and duration where it has them, else None
    kind : which format was read ("nerfstudio camera_path", "transforms.json", "COLMAP images.txt")
    warnings : what the file holds that a spec cannot carry over, each naming the field
    closed : whether the file says the sequence is a loop (nerfstudio's is_cycle), None when it does not say
    lens : the spec's ``[camera]`` fields of a camera that is not a plain pinhole (projection, fisheye_fov,
    distortion, stereo, ipd); a panorama's fov is None (it has no vertical fov), a fisheye's is in fisheye_fov
    up : the world up the file's convention fixes (a nerfstudio camera path's +Z, in the original world), None
        when it fixes none (the cameras' own level is then taken)
    """

    camera_to_world: np.ndarray
    fov: np.ndarray | None
    width: int | None
    height: int | None
    fps: float | None
    seconds: float | None
    kind: str
    warnings: tuple[str, ...] = field(default=())
    closed: bool | None = None
    lens: Mapping[str, Any] = field(default_factory=dict)
    up: tuple[float, float, float] | None = None

    def __len__(self) -> int:
        return len(self.camera_to_world)

    @property
    def position(self) -> np.ndarray:
        """Camera centres (N, 3)."""
        return self.camera_to_world[:, :3, 3]

    @property
    def forward(self) -> np.ndarray:
        """Unit view directions (N, 3): the cameras look along their -Z axis."""
        axis = -self.camera_to_world[:, :3, 2]
        return axis / np.linalg.norm(axis, axis=1)[:, None]


def with_intrinsics(
    camera_to_world: np.ndarray,
    intrinsics: list[tuple[float | None, int | None, int | None]] | None,
    *,
    kind: str,
    warnings: list[str],
    size_field: str,
    lenses: list[Mapping[str, Any]] | None = None,
) -> Capture:
    """A capture of per-camera (vertical fov in degrees or None, width, height), or None for none; it renders at
    the first camera's size and lens (``lenses``: per camera, the [camera] fields of one that is not a pinhole),
    with a warning naming ``size_field`` when the cameras differ in size or lens."""
    fov = width = height = None
    lens: Mapping[str, Any] = {}
    if intrinsics is not None:
        width, height = intrinsics[0][1], intrinsics[0][2]
        lens = (lenses or [{}])[0]
        if "fisheye_fov" not in lens and lens.get("projection") != "equirectangular":
            fov = np.array([item[0] for item in intrinsics])
        if len({item[1:] for item in intrinsics}) > 1:
            warnings.append(f"{size_field}: the images differ in size; the spec renders at the first's, "
                            f"{width}x{height}")
        if lenses and any(other != lens for other in lenses):
            warnings.append(f"{size_field}: the cameras differ in their lens model or distortion; the spec takes "
                            f"the first's, {dict(lens) or 'a pinhole'}")
    return Capture(camera_to_world=camera_to_world, fov=fov, width=width, height=height, fps=None, seconds=None,
                   kind=kind, warnings=tuple(warnings), lens=lens)

"""Pose tables: every frame's index, time, camera-to-world matrix, position, look-at point and fov, as JSON
data or CSV text (row-major matrices, fov vertical in degrees). The JSON also holds a lens that is not a plain
pinhole (``"lens"``: projection, distortion, ...; an orthographic frame's ``ortho_height``, no fov for a panorama
or an orthographic camera); CSV has no place for one (``flythrough poses`` refuses it)."""

from __future__ import annotations

import io
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from flythrough.animation.camera import Poses
from flythrough.animation.lens import PINHOLE, Lens

_MATRIX_COLUMNS = [f"m{r}{c}" for r in range(4) for c in range(4)]


def poses_table(
    poses: Poses,
    *,
    width: int,
    height: int,
    fps: float,
    clearance: np.ndarray | None = None,
    objects: Mapping[str, np.ndarray] | None = None,
    lens: Lens = PINHOLE,
    ortho_height: np.ndarray | None = None,
) -> dict[str, Any]:
    """``{"width", "height", "fps", "frames": [{"index", "time", "camera_to_world", "position", "look_at",
    "fov", "clearance"}]}`` with the matrix as 4 rows of 4, fov vertical in degrees and clearance (N,) the
    camera's distance to the nearest surface (None where nothing is measured; left out without clearance);
    with ``objects`` (name -> (N, 4, 4) world transforms) also ``"objects": {name: [4 rows of 4 per frame]}``.
    A lens that is not a plain pinhole: ``"lens"`` (:meth:`Lens.describe`), each frame's ``ortho_height`` (N,)
    for an orthographic camera and no fov but a perspective one's (a panorama's poses hold its cube faces')."""
    perspective = lens.projection == "perspective"
    frames = [
        {
            "index": i,
            "time": float(poses.time[i]),
            "camera_to_world": poses.camera_to_world[i].tolist(),
            "position": poses.position[i].tolist(),
            "look_at": poses.look_at[i].tolist(),
        }
        | ({"fov": float(poses.fov[i])} if perspective else {})
        | ({} if ortho_height is None else {"ortho_height": float(ortho_height[i])})
        | ({} if clearance is None else {"clearance": _finite(float(clearance[i]))})
        for i in range(len(poses))
    ]
    table = {"width": width, "height": height, "fps": fps, "frames": frames}
    if lens.describe() is not None:
        table["lens"] = lens.describe()
    if objects:
        table["objects"] = {name: np.asarray(transform).tolist() for name, transform in objects.items()}
    return table


def poses_csv(poses: Poses, *, clearance: np.ndarray | None = None) -> str:
    """One row per frame: index, time, m00..m33 (row-major), position x y z, look-at x y z, fov, and with
    ``clearance`` (N,) a clearance column (inf where nothing is measured)."""
    header = ["index", "time", *_MATRIX_COLUMNS, "x", "y", "z", "look_at_x", "look_at_y", "look_at_z", "fov"]
    columns = [
        np.arange(len(poses)),
        poses.time,
        poses.camera_to_world.reshape(len(poses), 16),
        poses.position,
        poses.look_at,
        poses.fov,
    ]
    if clearance is not None:
        header.append("clearance")
        columns.append(np.asarray(clearance, dtype=np.float64))
    table = np.column_stack(columns)
    out = io.StringIO()
    out.write(",".join(header) + "\n")
    for row in table:
        out.write(",".join([str(int(row[0])), *(repr(float(v)) for v in row[1:])]) + "\n")
    return out.getvalue()


def objects_csv(time: np.ndarray, objects: Mapping[str, np.ndarray]) -> str:
    """One row per object and frame: object, index, time, m00..m33 (row-major world transform)."""
    out = io.StringIO()
    out.write(",".join(["object", "index", "time", *_MATRIX_COLUMNS]) + "\n")
    for name, transform in objects.items():
        for index, matrix in enumerate(np.asarray(transform)):
            values = [repr(float(time[index])), *(repr(float(v)) for v in matrix.reshape(16))]
            out.write(",".join([_csv_field(name), str(index), *values]) + "\n")
    return out.getvalue()


def _csv_field(text: str) -> str:
    """A CSV field, quoted when it holds a comma, quote or line break."""
    return '"' + text.replace('"', '""') + '"' if any(c in text for c in ',"\n\r') else text


def _finite(value: float) -> float | None:
    return value if math.isfinite(value) else None

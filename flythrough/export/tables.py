"""Pose tables: every frame's index, time, camera-to-world matrix, position, look-at point and fov, as JSON
data or CSV text (row-major matrices, fov vertical in degrees)."""

from __future__ import annotations

import io
from typing import Any

import numpy as np

from flythrough.camera import Poses

_MATRIX_COLUMNS = [f"m{r}{c}" for r in range(4) for c in range(4)]


def poses_table(poses: Poses, *, width: int, height: int, fps: float) -> dict[str, Any]:
    """``{"width", "height", "fps", "frames": [{"index", "time", "camera_to_world", "position", "look_at",
    "fov"}]}`` with the matrix as 4 rows of 4 and fov vertical in degrees."""
    frames = [
        {
            "index": i,
            "time": float(poses.time[i]),
            "camera_to_world": poses.camera_to_world[i].tolist(),
            "position": poses.position[i].tolist(),
            "look_at": poses.look_at[i].tolist(),
            "fov": float(poses.fov[i]),
        }
        for i in range(len(poses))
    ]
    return {"width": width, "height": height, "fps": fps, "frames": frames}


def poses_csv(poses: Poses) -> str:
    """One row per frame: index, time, m00..m33 (row-major), position x y z, look-at x y z, fov."""
    header = ["index", "time", *_MATRIX_COLUMNS, "x", "y", "z", "look_at_x", "look_at_y", "look_at_z", "fov"]
    table = np.column_stack(
        [
            np.arange(len(poses)),
            poses.time,
            poses.camera_to_world.reshape(len(poses), 16),
            poses.position,
            poses.look_at,
            poses.fov,
        ]
    )
    out = io.StringIO()
    out.write(",".join(header) + "\n")
    for row in table:
        out.write(",".join([str(int(row[0])), *(repr(float(v)) for v in row[1:])]) + "\n")
    return out.getvalue()



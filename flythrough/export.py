"""Pose formats as plain data: JSON and CSV tables of every frame, nerfstudio camera paths, TOML text.

Nothing here touches the file system: each function returns a dict or a string and the CLI writes it.
Matrices are camera-to-world, OpenGL axes (the camera looks along -Z, +Y up), the convention nerfstudio
uses too, so its ``camera_to_world`` is ours, flattened row-major. Reading captures back is
:mod:`flythrough.capture`.
"""

from __future__ import annotations

import io
import json
import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from flythrough.camera import Poses
from flythrough.errors import InputError
from flythrough.spec import Shot

#: Export formats of ``flythrough poses``.
FORMATS = ("json", "csv", "nerfstudio")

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


def nerfstudio_path(poses: Poses, *, width: int, height: int, fps: float, duration: float, closed: bool) -> dict:
    """A ``camera_path.json`` for ``ns-render camera-path``: perspective cameras, row-major flattened
    camera_to_world, vertical fov in degrees and the aspect ratio, ``seconds`` the shot's duration."""
    aspect = width / height
    return {
        "camera_type": "perspective",
        "render_height": height,
        "render_width": width,
        "fps": fps,
        "seconds": duration,
        "is_cycle": closed,
        "smoothness_value": 0.0,
        "camera_path": [
            {"camera_to_world": matrix.reshape(16).tolist(), "fov": float(fov), "aspect": aspect}
            for matrix, fov in zip(poses.camera_to_world, poses.fov, strict=True)
        ],
    }


def to_toml(data: Mapping[str, Any], *, comments: Mapping[str, str] | None = None, header: str = "") -> str:
    """TOML text of nested spec data: tables for mappings, arrays for sequences; ``comments`` by field path
    (``"path.position.keys"``) go above their line, ``header`` (lines) on top."""
    comments = comments or {}
    lines = [f"# {line}".rstrip() for line in header.splitlines()]

    def table(prefix: str, values: Mapping[str, Any]) -> None:
        scalars = {k: v for k, v in values.items() if not isinstance(v, Mapping)}
        if prefix:
            if lines:
                lines.append("")
            lines.append(f"[{prefix}]")
        for key, value in scalars.items():
            note = comments.get(f"{prefix}.{key}" if prefix else key)
            if note:
                lines.extend(f"# {line}" for line in note.splitlines())
            lines.append(f"{key} = {_value(value)}")
        for key, value in values.items():
            if isinstance(value, Mapping):
                table(f"{prefix}.{key}" if prefix else key, value)

    table("", data)
    return "\n".join(lines) + "\n"


def _value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | np.integer):
        return str(int(value))
    if isinstance(value, float | np.floating):
        if not math.isfinite(value):
            raise InputError(f"TOML cannot hold the number {value!r}")
        return repr(float(value))
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, list | tuple | np.ndarray):
        items = [_value(v) for v in value]
        if any(isinstance(v, list | tuple | np.ndarray) for v in value):
            return "[\n" + "".join(f"    {item},\n" for item in items) + "]"
        if len(items) > 8:
            rows = [", ".join(items[i : i + 6]) for i in range(0, len(items), 6)]
            return "[\n" + "".join(f"    {row},\n" for row in rows) + "]"
        return "[" + ", ".join(items) + "]"
    raise InputError(f"cannot write {value!r} ({type(value).__name__}) to TOML")


def shot_data(shot: Shot, *, folder: Path) -> dict[str, Any]:
    """A shot as spec data for :func:`to_toml`: paths relative to ``folder`` (where the spec will live),
    the duration rather than the frame count, unset fields left out."""
    data = shot.model_dump(exclude_none=True, exclude={"source"})
    data["output"].pop("frames")
    if shot.path.view != "ahead":
        data["path"].pop("look_ahead")

    def plain(value: Any) -> Any:
        if isinstance(value, Path):
            return Path(os.path.relpath(value, folder)).as_posix()
        if isinstance(value, Mapping):
            return {k: plain(v) for k, v in value.items()}
        if isinstance(value, list | tuple):
            return [plain(v) for v in value]
        return value

    return plain(data)

"""Pose formats as plain data: JSON and CSV tables of every frame, nerfstudio camera paths and back, TOML text.

Nothing here touches the file system: each function returns a dict or a string and the CLI writes it.
Matrices are camera-to-world, OpenGL axes (the camera looks along -Z, +Y up), the convention nerfstudio
uses too, so its ``camera_to_world`` is ours, flattened row-major.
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


def poses_table(
    poses: Poses, *, width: int, height: int, fps: float, clearance: np.ndarray | None = None
) -> dict[str, Any]:
    """``{"width", "height", "fps", "frames": [{"index", "time", "camera_to_world", "position", "look_at",
    "fov", "clearance"}]}`` with the matrix as 4 rows of 4, fov vertical in degrees and clearance (N,) the
    camera's distance to the nearest surface (None where nothing is measured; left out without clearance)."""
    frames = [
        {
            "index": i,
            "time": float(poses.time[i]),
            "camera_to_world": poses.camera_to_world[i].tolist(),
            "position": poses.position[i].tolist(),
            "look_at": poses.look_at[i].tolist(),
            "fov": float(poses.fov[i]),
        }
        | ({} if clearance is None else {"clearance": _finite(float(clearance[i]))})
        for i in range(len(poses))
    ]
    return {"width": width, "height": height, "fps": fps, "frames": frames}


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


def _finite(value: float) -> float | None:
    return value if math.isfinite(value) else None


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


def import_nerfstudio(data: Mapping[str, Any], *, scene: Mapping[str, Any]) -> dict[str, Any]:
    """Spec data (as TOML gives it) whose position, look-at and up keys reproduce a nerfstudio camera path.

    Camera i becomes key i of every channel, passed at ``i * seconds / (n - 1)``: the position, a look-at
    point one unit along its view and an up point one unit along its up (the lecture's p + z and p + y),
    fov keys unless the fov is constant. Rendered with as many frames as cameras, frame i is camera i.
    """
    try:
        cameras = list(data["camera_path"])
        width, height = int(data["render_width"]), int(data["render_height"])
        matrices = np.array([camera["camera_to_world"] for camera in cameras], dtype=np.float64)
        fovs = np.array([camera["fov"] for camera in cameras], dtype=np.float64)
    except (KeyError, TypeError, ValueError) as error:
        raise InputError(
            f"not a nerfstudio camera path: expected render_width, render_height and camera_path entries with "
            f"camera_to_world (16 numbers) and fov ({type(error).__name__}: {error})"
        ) from None
    if len(cameras) < 2 or matrices.shape[1:] != (16,) or not np.isfinite(matrices).all():
        raise InputError(f"expected at least 2 cameras with 16 finite camera_to_world numbers each, got "
                         f"{matrices.shape[0]} of shape {matrices.shape[1:]}")
    if data.get("camera_type", "perspective") != "perspective":
        raise InputError(f"camera_type {data['camera_type']!r} is not supported; expected 'perspective'")
    matrices = matrices.reshape(-1, 4, 4)
    n = len(cameras)
    fps = float(data.get("fps", 30.0))
    seconds = float(data.get("seconds", (n - 1) / fps))
    position = matrices[:, :3, 3]
    steps = np.linalg.norm(np.diff(position, axis=0), axis=1)
    if (steps == 0).any():
        i = int(np.flatnonzero(steps == 0)[0])
        raise InputError(f"cameras {i} and {i + 1} share the position {position[i].tolist()}; a flythrough "
                         "path moves between its keys (drop the repeated camera)")
    look_at = position - matrices[:, :3, 2]
    up = position + matrices[:, :3, 1]
    path: dict[str, Any] = {
        "sync": "keys",
        "position": {"kind": "catmull-rom", "keys": position.tolist(), "times": np.linspace(0, seconds, n).tolist()},
        "look_at": {"kind": "catmull-rom", "keys": look_at.tolist()},
        "up": {"kind": "catmull-rom", "keys": up.tolist()},
    }
    if np.ptp(fovs) > 0:
        path["fov"] = {"kind": "catmull-rom", "keys": fovs.tolist()}
    return {
        "scene": dict(scene),
        "output": {"width": width, "height": height, "fps": n / seconds if seconds else fps, "frames": n},
        "camera": {"fov": float(fovs[0])},
        "path": path,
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

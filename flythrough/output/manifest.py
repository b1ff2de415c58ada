"""The output directory's bookkeeping formats: ``manifest.json`` and one progress log per shard.

``manifest.json`` describes the whole shot (its hash, size, fps, frame pattern) and holds a record (time, lens,
pose) of every frame asked for so far; shards merge their records into it under the directory's lock (see
:mod:`flythrough.output.directory`, which owns the directory). Read back, it is untrusted input: :func:`check_manifest`
validates every field like a spec. What a process has finished goes to
its own append-only log ``.flythrough/progress-<shard>.jsonl`` (a line with the frames each run was asked for,
then one line per finished frame: index and sha256), so no two processes ever write the same file. A rerun
reads all logs to know which frames are complete.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
import socket
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from flythrough import __version__
from flythrough.errors import InputError, RenderError, quoted
from flythrough.limits import MAX_FRAME_SIDE, MAX_FRAMES, MAX_PROGRESS_BYTES
from flythrough.pattern import check_pattern, depth_pattern
from flythrough.safeio import open_nofollow, open_regular, regular_file

MANIFEST = "manifest.json"
STATE_DIR = ".flythrough"
_HASH = re.compile(r"^[0-9a-f]{64}$")


def shot_hash(description: dict, poses: np.ndarray, fov: np.ndarray, near: np.ndarray, far: np.ndarray) -> str:
    """Hex sha256 of everything that changes pixels.

    The pose arrays are hashed as float32, the precision OpenGL receives them in, so shards on machines whose
    maths differ in the last bits of float64 still agree on the hash.
    """
    digest = hashlib.sha256(json.dumps(description, sort_keys=True).encode())
    for array in (poses, fov, near, far):
        digest.update(np.ascontiguousarray(array, dtype="<f4").tobytes())
    return digest.hexdigest()


def check_manifest(data: object, path: Path, *, require_hash: bool = True) -> dict:
    """A manifest read back from disk, validated field by field as untrusted input (InputError naming the
    field): a planted or stale manifest must not point reads, writes or deletions outside its directory."""
    where = quoted(str(path))
    if not isinstance(data, dict):
        raise InputError(f"{where} is not a flythrough manifest (a JSON object); remove it or use --overwrite")
    if require_hash and not (isinstance(data.get("hash"), str) and _HASH.match(data["hash"])):
        raise InputError(f"{where} is not a flythrough manifest (no shot 'hash'); remove it or use --overwrite")
    count = data.get("frame_count")
    if not (isinstance(count, int) and not isinstance(count, bool) and 0 <= count <= MAX_FRAMES):
        raise InputError(f"{where}: 'frame_count' must be an integer in [0, {MAX_FRAMES}], got {quoted(count)}")
    try:
        check_pattern(data.get("frame_pattern"), count=count)
    except InputError as error:
        raise InputError(f"{where}: 'frame_pattern': {error}") from None
    fps = data.get("fps")
    if fps is not None and not (_number(fps) and fps > 0):
        raise InputError(f"{where}: 'fps' must be a positive number, got {quoted(fps)}")
    for side in ("width", "height"):
        value = data.get(side)
        if value is not None and not (isinstance(value, int) and not isinstance(value, bool)
                                      and 1 <= value <= MAX_FRAME_SIDE):
            raise InputError(f"{where}: {side!r} must be an integer in [1, {MAX_FRAME_SIDE}], got {quoted(value)}")
    depth = data.get("depth")
    if depth is not None:
        kind = depth.get("format") if isinstance(depth, dict) else None
        if kind not in ("npy", "png") or depth.get("pattern") != depth_pattern(data["frame_pattern"], kind):
            raise InputError(f"{where}: 'depth' must name format 'npy' or 'png' and the pattern "
                             f"'depth/<frame name>.<format>', got {quoted(depth)}")
        if kind == "png" and not (_number(depth.get("scale")) and depth["scale"] > 0):
            raise InputError(f"{where}: 'depth.scale' must be a positive number, got {quoted(depth.get('scale'))}")
    records = data.get("frames", [])
    if not isinstance(records, list) or len(records) > count or not all(
        isinstance(r, dict) and isinstance(r.get("index"), int) and 0 <= r["index"] < count for r in records
    ):
        raise InputError(f"{where}: 'frames' must be a list of at most {count} records with an 'index' in "
                         f"[0, {count})")
    return data


def _number(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def manifest_text(manifest: dict) -> str:
    """``manifest`` as JSON, one line per field and per frame record (records sorted by index)."""
    fields = [f"  {json.dumps(key)}: {json.dumps(value)}" for key, value in manifest.items() if key != "frames"]
    records = sorted(manifest.get("frames", []), key=lambda record: record["index"])
    lines = ",\n".join(f"    {json.dumps(record)}" for record in records)
    return "{\n" + ",\n".join([*fields, f'  "frames": [\n{lines}\n  ]']) + "\n}\n"


def make_manifest(*, shot: str, description: dict, fps: float) -> dict:
    """The manifest of a shot without frame records: its hash, the description's fields and fps."""
    return {"flythrough": __version__, "hash": shot, **description, "fps": fps, "frames": []}


def shot_differences(old: dict, new: dict) -> str:
    """What sets two manifests' shots apart, in the user's words ("size 320x240 vs 1280x720, samples 1 vs 16"),
    for the message that refuses to mix them; the hashes only when no described field differs."""
    def size(m: dict) -> str:
        return f"{m.get('width')}x{m.get('height')}"

    fields = {
        "size": size,
        "frames": lambda m: m.get("frame_count"),
        "fps": lambda m: m.get("fps"),
        "ssaa": lambda m: m.get("ssaa"),
        "samples per frame": lambda m: (m.get("samples") or {}).get("count") if isinstance(m.get("samples"), dict)
        else None,
        "alpha": lambda m: m.get("alpha"),
        "depth": lambda m: m.get("depth"),
        "scene": lambda m: (m.get("scene") or {}).get("name") if isinstance(m.get("scene"), dict) else None,
    }
    def shown(value: object) -> str:  # the old manifest is anyone's file: a value is cut, never printed whole
        text = str(value)
        return text if len(text) <= 60 else f"{text[:57]}..."

    changes = [f"{name} {shown(getter(new))} vs {shown(getter(old))}" for name, getter in fields.items()
               if getter(new) != getter(old)]
    if not changes and isinstance(old.get("scene"), dict) and isinstance(new.get("scene"), dict) \
            and old["scene"].get("digest") != new["scene"].get("digest"):
        changes = ["the scene's meshes (or their --draft simplification)"]
    if not changes:
        changes = [f"the camera path, timing, lens or objects (shot {shown(new.get('hash'))[:12]} vs "
                   f"{shown(old.get('hash'))[:12]})"]
    return ", ".join(changes)


def frame_records(
    indices: Iterable[int], *, poses: np.ndarray, fov: np.ndarray, near: np.ndarray, far: np.ndarray, fps: float
) -> list[dict]:
    """One manifest record per frame of ``indices``: time, lens, clip planes and camera-to-world pose."""
    return [
        {
            "index": int(index),
            "time": int(index) / fps,
            "fov": float(fov[index]),
            "near": float(near[index]),
            "far": float(far[index]),
            "camera_to_world": poses[index].tolist(),
        }
        for index in indices
    ]


def progress_path(out_dir: Path, shard: tuple[int, int] | None, *, per_process: bool = False) -> Path:
    """This process's progress log: one per shard (or per process), so concurrent processes never write the
    same file."""
    name = "all" if shard is None else f"{shard[0]}-of-{shard[1]}"
    if per_process:
        name = f"{name}-{socket.gethostname()}-{os.getpid()}"
    return Path(out_dir) / STATE_DIR / f"progress-{name}.jsonl"


def recorded_checksums(out_dir: Path, shot: str) -> dict[int, dict[str, str]]:
    """{frame index: {file kind: sha256}} from every progress log of the shot `shot` in `out_dir`.

    Lines of other shots and a last line cut off by a kill are ignored; the latest record of a frame wins.
    """
    checksums: dict[int, dict[str, str]] = {}
    for log in sorted((Path(out_dir) / STATE_DIR).glob("progress-*.jsonl")):
        if not regular_file(log):
            continue  # a planted symlink (or FIFO) is not this directory's log
        try:
            handle = open_regular(log, "progress log", limit=MAX_PROGRESS_BYTES)
        except FileNotFoundError:
            continue
        with handle:
            for line in handle:
                try:
                    record = json.loads(line)
                    if record["hash"] == shot:
                        checksums[int(record["index"])] = dict(record["sha256"])
                except (UnicodeDecodeError, KeyError, TypeError, ValueError, RecursionError):
                    continue
    return checksums


class ProgressLog:
    """Appends one JSON line per finished frame to this process's progress log (O_APPEND, one write a line)."""

    def __init__(self, path: Path, shot: str) -> None:
        self.shot = shot
        self._fd = open_nofollow(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT)

    def asked(self, indices: list[int], *, to_render: int) -> None:
        """Note which frames this run was asked for and how many of them it had to render."""
        self._write({"hash": self.shot, "asked": [int(i) for i in indices], "to_render": to_render})

    def record(self, index: int, checksums: dict[str, str]) -> None:
        """Note that frame `index` is complete, with the sha256 of each of its files."""
        self._write({"hash": self.shot, "index": int(index), "sha256": checksums})

    def _write(self, record: dict) -> None:
        try:
            os.write(self._fd, (json.dumps(record) + "\n").encode())
        except OSError as error:
            raise RenderError(f"cannot write the progress log: {error.strerror or error}") from error

    def __enter__(self) -> ProgressLog:
        return self

    def __exit__(self, *exc_info: object) -> None:
        os.close(self._fd)


def remove_progress(out_dir: Path) -> None:
    """Forget every progress log (a new shot replaces the old one with --overwrite)."""
    for log in (Path(out_dir) / STATE_DIR).glob("progress-*.jsonl"):
        log.unlink(missing_ok=True)

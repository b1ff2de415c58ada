"""The output directory's bookkeeping: ``manifest.json``, one progress log per shard, and a start-up lock.

``manifest.json`` describes the whole shot (its hash, size, fps, frame pattern, the pose of every frame) and is
the same for every shard of it, so concurrent shards may each write it. What a process has finished goes to
its own append-only log ``.flythrough/progress-<shard>.jsonl`` (a line with the frames each run was asked for,
then one line per finished frame: index and sha256), so no two processes ever write the same file. A rerun
reads all logs to know which frames are complete.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import os
import socket
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from flythrough import __version__
from flythrough.errors import RenderError
from flythrough.frames import write_atomic

MANIFEST = "manifest.json"
STATE_DIR = ".flythrough"


def shot_hash(description: dict, poses: np.ndarray, fov: np.ndarray, near: np.ndarray, far: np.ndarray) -> str:
    """Hex sha256 of everything that changes pixels.

    The pose arrays are hashed as float32, the precision OpenGL receives them in, so shards on machines whose
    maths differ in the last bits of float64 still agree on the hash.
    """
    digest = hashlib.sha256(json.dumps(description, sort_keys=True).encode())
    for array in (poses, fov, near, far):
        digest.update(np.ascontiguousarray(array, dtype="<f4").tobytes())
    return digest.hexdigest()


def read_manifest(out_dir: Path) -> dict | None:
    """The manifest in `out_dir`, or None when there is none; RenderError when it is not readable JSON."""
    path = Path(out_dir) / MANIFEST
    try:
        text = path.read_text()
    except FileNotFoundError:
        return None
    except OSError as error:
        raise RenderError(f"cannot read {str(path)!r}: {error.strerror or error}") from error
    try:
        manifest = json.loads(text)
    except json.JSONDecodeError as error:
        raise RenderError(f"{str(path)!r} is not valid JSON ({error}); remove it or use --overwrite") from error
    if not isinstance(manifest, dict) or "hash" not in manifest:
        raise RenderError(f"{str(path)!r} is not a flythrough manifest; remove it or use another output directory")
    return manifest


def write_manifest(out_dir: Path, manifest: dict) -> None:
    """Write `manifest` to `out_dir`/manifest.json atomically, one line per field and per frame record."""
    fields = [f"  {json.dumps(key)}: {json.dumps(value)}" for key, value in manifest.items() if key != "frames"]
    records = ",\n".join(f"    {json.dumps(record)}" for record in manifest.get("frames", []))
    text = "{\n" + ",\n".join([*fields, f'  "frames": [\n{records}\n  ]']) + "\n}\n"
    write_atomic(Path(out_dir) / MANIFEST, text.encode())


def make_manifest(
    *,
    shot: str,
    description: dict,
    poses: np.ndarray,
    fov: np.ndarray,
    near: np.ndarray,
    far: np.ndarray,
    fps: float,
) -> dict:
    """The manifest of a shot: its hash, the description's fields and one record per frame."""
    records = [
        {
            "index": index,
            "time": index / fps,
            "fov": float(fov[index]),
            "near": float(near[index]),
            "far": float(far[index]),
            "camera_to_world": poses[index].tolist(),
        }
        for index in range(len(poses))
    ]
    return {"flythrough": __version__, "hash": shot, **description, "fps": fps, "frames": records}


@contextlib.contextmanager
def locked(out_dir: Path) -> Iterator[None]:
    """Hold an exclusive lock on `out_dir` while a process checks and writes the manifest (start-up only)."""
    state = Path(out_dir) / STATE_DIR
    state.mkdir(exist_ok=True)
    with open(state / "lock", "a") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def progress_path(out_dir: Path, shard: tuple[int, int] | None, *, claim: bool = False) -> Path:
    """This process's progress log: one per shard (per process when claiming), so concurrent processes never
    write the same file."""
    name = "all" if shard is None else f"{shard[0]}-of-{shard[1]}"
    if claim:
        name = f"claim-{socket.gethostname()}-{os.getpid()}"
    return Path(out_dir) / STATE_DIR / f"progress-{name}.jsonl"


def recorded_checksums(out_dir: Path, shot: str) -> dict[int, dict[str, str]]:
    """{frame index: {file kind: sha256}} from every progress log of the shot `shot` in `out_dir`.

    Lines of other shots and a last line cut off by a kill are ignored; the latest record of a frame wins.
    """
    checksums: dict[int, dict[str, str]] = {}
    for log in sorted((Path(out_dir) / STATE_DIR).glob("progress-*.jsonl")):
        for line in log.read_text(errors="replace").splitlines():
            try:
                record = json.loads(line)
                if record["hash"] == shot:
                    checksums[int(record["index"])] = dict(record["sha256"])
            except (json.JSONDecodeError, KeyError, TypeError, ValueError):
                continue
    return checksums


class ProgressLog:
    """Appends one JSON line per finished frame to this process's progress log (O_APPEND, one write a line)."""

    def __init__(self, path: Path, shot: str) -> None:
        self.shot = shot
        self._fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)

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

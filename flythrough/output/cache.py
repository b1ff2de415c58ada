"""The user's cache of scene-only results: arrays by content key, so the second run of a scene skips their work.

What depends only on a scene's content (its collision geometry: merged vertices, components, which are
closed, faces turned outward) is kept in ``$XDG_CACHE_HOME/flythrough`` (default ``~/.cache/flythrough``) as
one ``.npz`` per key. The folder holds at most ``FLYTHROUGH_CACHE_MB`` megabytes (default 2048; 0 turns the
cache off): after a write the least recently used files go first. ``flythrough cache clear`` empties it.

An entry is read like any file that may come from anyone: never through a symlink, no pickles, no larger than
the cap, uncompressed members only (so nothing expands past it); a consumer checks every array's shape, type
and range before using it (see :func:`flythrough.checks.geometry.cached_geometry`), and anything unreadable is
a miss, removed, and recomputed.
"""

from __future__ import annotations

import contextlib
import io
import os
import stat
import zipfile
from pathlib import Path

import numpy as np

from flythrough.errors import InputError, WriteError
from flythrough.safeio import open_nofollow, private_dir, write_atomic

DEFAULT_MB = 2048
#: The largest cap taken (a petabyte), far past any disk.
MAX_CACHE_MB = 2**30
_SUFFIX = ".npz"


def cache_root() -> Path:
    """The cache folder: ``$XDG_CACHE_HOME/flythrough``, else ``~/.cache/flythrough``."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "flythrough"


def cache_limit() -> int:
    """The cap in bytes, from ``FLYTHROUGH_CACHE_MB`` (0: no cache)."""
    text = os.environ.get("FLYTHROUGH_CACHE_MB", str(DEFAULT_MB))
    try:
        megabytes = float(text)
    except ValueError:
        megabytes = -1.0
    if not 0 <= megabytes <= MAX_CACHE_MB:  # 1e308 megabytes would overflow the byte count
        raise InputError(f"FLYTHROUGH_CACHE_MB={text!r} must be a number of megabytes from 0 to {MAX_CACHE_MB} (0 "
                         "turns the cache off)")
    return int(megabytes * 2**20)


def _entry(kind: str, key: str) -> Path:
    if not (kind.isidentifier() and key.isalnum()):
        raise ValueError(f"cache entry {kind!r}/{key!r}: kind and key must be plain names")
    return cache_root() / f"{kind}-{key}{_SUFFIX}"


def load(kind: str, key: str) -> dict[str, np.ndarray] | None:
    """The arrays stored under ``kind``/``key``, or None (absent, off, unreadable: then removed)."""
    limit = cache_limit()
    path = _entry(kind, key)
    if not limit:
        return None
    try:
        fd = open_nofollow(path, os.O_RDONLY)
    except (InputError, WriteError):  # absent, or a symlink: not followed
        return None
    try:
        with os.fdopen(fd, "rb") as stream:
            if not stat.S_ISREG(os.fstat(stream.fileno()).st_mode) or os.fstat(stream.fileno()).st_size > limit:
                raise ValueError("not a regular file within the cap")
            data = stream.read()
        with zipfile.ZipFile(io.BytesIO(data)) as archive:  # stored members only: nothing expands past the cap
            if any(member.compress_type != zipfile.ZIP_STORED for member in archive.infolist()):
                raise ValueError("compressed members")
        with np.load(io.BytesIO(data), allow_pickle=False) as stored:
            arrays = {name: stored[name] for name in stored.files}
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile):
        _remove(path)
        return None
    with contextlib.suppress(OSError):
        os.utime(path, follow_symlinks=False)  # recently used: evicted last
    return arrays


def store(kind: str, key: str, arrays: dict[str, np.ndarray]) -> None:
    """Keep ``arrays`` under ``kind``/``key`` (atomically), then trim the folder to the cap, oldest first.
    A cache that cannot be written (read-only home, full disk) is skipped: it only saves time."""
    limit = cache_limit()
    if not limit:
        return
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    if buffer.tell() > limit:
        return
    try:
        cache_root().parent.mkdir(parents=True, exist_ok=True)
        private_dir(cache_root())  # never through a symlink
        write_atomic(_entry(kind, key), buffer.getvalue())
    except (InputError, WriteError, OSError):
        return
    _trim(limit)


def _entries() -> list[tuple[float, int, Path]]:
    """(last use, size, path) of every entry, regular files only."""
    found = []
    with contextlib.suppress(OSError):
        for path in cache_root().glob(f"*{_SUFFIX}"):
            with contextlib.suppress(OSError):
                info = os.lstat(path)
                if stat.S_ISREG(info.st_mode):
                    found.append((info.st_mtime, info.st_size, path))
    return sorted(found)


def _trim(limit: int) -> None:
    entries = _entries()
    total = sum(size for _, size, _ in entries)
    for _, size, path in entries:
        if total <= limit:
            break
        _remove(path)
        total -= size


def _remove(path: Path) -> None:
    with contextlib.suppress(OSError):
        path.unlink()


def clear() -> tuple[int, int]:
    """Remove every entry; (files, bytes) removed."""
    entries = _entries()
    for _, _, path in entries:
        _remove(path)
    return len(entries), sum(size for _, size, _ in entries)


def usage() -> tuple[int, int]:
    """(files, bytes) the cache holds now."""
    entries = _entries()
    return len(entries), sum(size for _, size, _ in entries)

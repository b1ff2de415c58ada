"""The one way flythrough creates files, and the one check for names that come from input.

Every output (frames, manifests, progress logs, videos, sheets, specs, pose files, exports) is written to a
temporary file created in the target's own folder with ``O_CREAT | O_EXCL | O_NOFOLLOW`` under an unguessable
name (mode 0666 less the umask, like any file a program creates), then renamed over the final name. A planted
symlink, at the temporary name or at the final one, is never written through: the temporary name cannot be
claimed in advance, and a final name that is a symlink is refused. A reader sees the old file, the whole new
one or nothing, never a truncated file.

Reading follows the same rule from the other side: every file flythrough reads back from a directory someone
else may have written (manifests, progress logs, claims, dataset state, frames, caches) is opened by
:func:`open_regular` / :func:`read_regular` / :func:`hash_regular`: without following a symlink, without
blocking on a FIFO, refusing anything that is not a regular file, and with a size cap checked before reading.

Names derived from a spec, a manifest or the command line go through :func:`confine`: a relative path of plain
components (no ``..``, no NUL byte, at most 255 bytes each), inside the directory, through no symlinked folder.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import os
import re
import secrets
import socket
import stat
from collections.abc import Iterator
from pathlib import Path
from typing import BinaryIO

from flythrough.errors import InputError, WriteError, quoted

#: The longest file name (one path component) Linux and macOS file systems take, in bytes.
NAME_MAX = 255
_TEMP = re.compile(r"^\..*\.(?P<host>[^.]*)\.(?P<pid>\d{1,10})\.[0-9a-f]{16}\.tmp$")
_FLAGS = os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | getattr(os, "O_CLOEXEC", 0)


def _host() -> str:
    """This host's name as temporary names carry it (no dots, so the name parses back)."""
    return re.sub(r"[^A-Za-z0-9_-]", "-", socket.gethostname())[:32]


def temp_name(path: Path) -> Path:
    """An unguessable temporary name next to ``path``: ``.NAME.<host>.<pid>.<random>.tmp`` (NAME cut short)."""
    stem = path.name[:100]
    return path.with_name(f".{stem}.{_host()}.{os.getpid()}.{secrets.token_hex(8)}.tmp")


def check_name(path: Path, what: str = "file") -> None:
    """InputError unless every component of ``path`` is at most :data:`NAME_MAX` bytes and it has no NUL byte."""
    text = os.fspath(path)
    if "\x00" in text:
        raise InputError(f"{what} name {quoted(text)} contains a NUL byte")
    for part in Path(text).parts:
        if len(os.fsencode(part)) > NAME_MAX:
            raise InputError(f"{what} name {quoted(part)} is {len(os.fsencode(part))} bytes long; file systems "
                             f"take at most {NAME_MAX}")


def check_output(path: Path, *, overwrite: bool, what: str = "output") -> None:
    """Refuse a bad final name before any work: a symlink, a directory, a too-long name, or (unless
    ``overwrite``) an existing file. Dangling symlinks count as existing."""
    path = Path(path)
    check_name(path, what)
    try:
        info = os.lstat(path)
    except FileNotFoundError:
        return
    except OSError as error:
        raise InputError(f"{what} {quoted(str(path))}: {error.strerror or error}") from None
    if stat.S_ISLNK(info.st_mode):
        raise InputError(f"{what} {quoted(str(path))} is a symbolic link; refusing to write through it "
                         f"(remove the link or choose another name)")
    if stat.S_ISDIR(info.st_mode):
        raise InputError(f"{what} {quoted(str(path))} is a directory, expected a file name")
    if not overwrite:
        raise InputError(f"{what} {quoted(str(path))} exists; pass --overwrite to replace it")


def _reason(error: OSError) -> str:
    return "the disk is full" if error.errno == errno.ENOSPC else error.strerror or str(error)


def _finish(temp: Path, path: Path, *, overwrite: bool) -> None:
    """Move the whole temporary file to its final name: replace (``overwrite``) or link without clobbering."""
    if overwrite:
        if os.path.islink(path):
            raise InputError(f"{quoted(str(path))} is a symbolic link; refusing to write through it "
                             f"(remove the link or choose another name)")
        os.replace(temp, path)
        return
    try:
        os.link(temp, path, follow_symlinks=False)
    except FileExistsError:
        raise InputError(f"{quoted(str(path))} exists; pass --overwrite to replace it") from None
    except OSError as error:
        if error.errno not in (errno.EPERM, errno.ENOTSUP, errno.EOPNOTSUPP):
            raise
        if os.path.lexists(path):  # a file system without hard links: check, then rename
            raise InputError(f"{quoted(str(path))} exists; pass --overwrite to replace it") from None
        os.replace(temp, path)
        return
    os.unlink(temp)


@contextlib.contextmanager
def scratch_file(near: Path | str) -> Iterator[Path]:
    """A freshly created, empty file with a temporary name next to ``near``, removed when the block ends
    (a stale one of a killed run is removed by :func:`remove_stale_temps`)."""
    near = Path(near)
    temp = temp_name(near)
    try:
        os.close(os.open(temp, _FLAGS, 0o666))
    except OSError as error:
        raise WriteError(f"cannot write {quoted(str(near))}: {_reason(error)}") from None
    try:
        yield temp
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(temp)


@contextlib.contextmanager
def atomic_output(path: Path | str, *, overwrite: bool = True) -> Iterator[Path]:
    """A :func:`scratch_file` renamed to ``path`` when the block succeeds (removed when it fails). For
    writers that want a file name (ffmpeg, Pillow): they must open it with truncation, not replace it.
    Raises :class:`WriteError` (disk full, no permission) or InputError (``path`` a symlink, or existing)."""
    path = Path(path)
    check_output(path, overwrite=True, what="output")
    with scratch_file(path) as temp:
        yield temp
        try:
            _finish(temp, path, overwrite=overwrite)
        except OSError as error:
            raise WriteError(f"cannot write {quoted(str(path))}: {_reason(error)}") from None


def write_atomic(path: Path | str, data: bytes | str, *, overwrite: bool = True) -> None:
    """Write ``data`` (str: UTF-8) to ``path`` through an exclusive temporary file and a rename.

    overwrite : replace an existing file; False refuses one (atomically: the rename does not clobber).
    Raises :class:`WriteError` on a full disk etc., InputError for a name that is a symlink or exists.
    """
    path = Path(path)
    payload = data.encode("utf-8") if isinstance(data, str) else bytes(data)
    temp = temp_name(path)
    try:
        fd = os.open(temp, _FLAGS, 0o666)
        try:
            view = memoryview(payload)
            while view:
                view = view[os.write(fd, view) :]
        finally:
            os.close(fd)
        _finish(temp, path, overwrite=overwrite)
    except OSError as error:
        raise WriteError(f"cannot write {quoted(str(path))}: {_reason(error)}") from None
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(temp)


def remove_stale_temps(directory: Path) -> None:
    """Delete temporary files this host's dead processes left in ``directory`` (live processes keep theirs)."""
    host = _host()
    for temp in Path(directory).glob(".*.tmp"):
        match = _TEMP.match(temp.name)
        if match is None or match["host"] != host:
            continue
        try:
            os.kill(int(match["pid"]), 0)
        except ProcessLookupError:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(temp)
        except PermissionError:
            continue


def confine(directory: Path, name: str, what: str = "file name") -> Path:
    """``directory / name`` for a name from input, checked to stay inside ``directory``.

    ``name`` must be a relative path of plain components (no empty, ``.`` or ``..`` part, no backslash, no NUL
    byte, each at most 255 bytes); a folder on the way that exists must be a real directory, not a symlink.
    """
    if not isinstance(name, str) or not name:
        raise InputError(f"{what} {quoted(name)}: expected a non-empty relative file name")
    check_name(Path(name), what)
    parts = name.split("/")
    if name.startswith("/") or "\\" in name or any(part in ("", ".", "..") for part in parts):
        raise InputError(f"{what} {quoted(name)} leaves its directory; expected a plain relative file name")
    path = Path(directory)
    for part in parts[:-1]:
        path = path / part
        with contextlib.suppress(FileNotFoundError):
            if not stat.S_ISDIR(os.lstat(path).st_mode):
                raise InputError(f"{what} {quoted(name)}: {quoted(str(path))} is not a directory (a symlink?)")
    return path / parts[-1]


def private_dir(path: Path) -> Path:
    """Create the folder ``path`` if needed; refuse one that is a symlink (state must not be written through)."""
    path = Path(path)
    try:
        path.mkdir(exist_ok=True)
        info = os.lstat(path)
    except OSError as error:
        raise WriteError(f"cannot create {quoted(str(path))}: {_reason(error)}") from None
    if not stat.S_ISDIR(info.st_mode):
        raise InputError(f"{quoted(str(path))} is a symbolic link or not a directory; refusing to use it "
                         f"(remove it)")
    return path


def _kind(mode: int) -> str:
    """What a file that is not a regular one is, for a message."""
    for test, name in ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
                       (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISSOCK, "a socket"), (stat.S_ISLNK, "a symbolic link")):
        if test(mode):
            return name
    return "not a regular file"


def _regular_fd(fd: int, path: Path, what: str, limit: int | None) -> os.stat_result:
    """fstat of an open descriptor: InputError (``fd`` closed) unless a regular file of at most ``limit`` bytes."""
    info = os.fstat(fd)
    problem = None
    if not stat.S_ISREG(info.st_mode):
        problem = f"is not a regular file ({_kind(info.st_mode)}); refusing to read it (remove it)"
    elif limit is not None and info.st_size > limit:
        problem = (f"is too large ({info.st_size} bytes; at most {limit} are read), so it is not one flythrough "
                   f"wrote (remove it)")
    if problem is not None:
        os.close(fd)
        raise InputError(f"{what} {quoted(str(path))} {problem}")
    return info


def open_nofollow(path: Path, flags: int) -> int:
    """``os.open`` with ``O_NOFOLLOW``: a file descriptor of ``path`` itself, never of a symlink's target, and
    of a regular file (a FIFO, device or directory planted at the name is refused without blocking)."""
    try:
        fd = os.open(path, flags | os.O_NOFOLLOW | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0), 0o666)
    except OSError as error:
        if error.errno == errno.ELOOP:
            raise InputError(f"{quoted(str(path))} is a symbolic link; refusing to follow it (remove it)") from None
        if error.errno in (errno.ENXIO, errno.EISDIR):
            raise InputError(f"{quoted(str(path))} is not a regular file; refusing to use it (remove it)") from None
        raise WriteError(f"cannot open {quoted(str(path))}: {_reason(error)}") from None
    _regular_fd(fd, path, "file", None)
    os.set_blocking(fd, True)
    return fd


# ---------------------------------------------------------------------------------------------------------------
# Reading what someone else may have written


def open_regular(path: Path | str, what: str = "file", *, limit: int, follow: bool = False) -> BinaryIO:
    """A binary reader of ``path`` as an untrusted input: the file itself (a symlink is refused, never
    followed), a regular file (a FIFO, device, socket or directory is refused without blocking on it) of at
    most ``limit`` bytes. Raises FileNotFoundError when there is none, InputError naming ``what`` and the path
    otherwise. The caller reads at most ``limit`` bytes even when the file grows meanwhile
    (:func:`read_regular`) or reads it in chunks. ``follow``: a symlink is followed (the user's own input,
    such as a mesh's textures), but what it leads to must still be a regular file within the limit."""
    path = Path(path)
    nofollow = 0 if follow else os.O_NOFOLLOW
    try:
        fd = os.open(path, os.O_RDONLY | nofollow | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        raise
    except OSError as error:
        if error.errno == errno.ELOOP:
            raise InputError(f"{what} {quoted(str(path))} is a symbolic link; refusing to follow it "
                             f"(remove it)") from None
        raise InputError(f"cannot read {what} {quoted(str(path))}: {error.strerror or error}") from None
    _regular_fd(fd, path, what, limit)
    os.set_blocking(fd, True)
    return os.fdopen(fd, "rb")


def read_regular(path: Path | str, what: str = "file", *, limit: int, follow: bool = False) -> bytes:
    """The bytes of ``path`` read as :func:`open_regular` opens it: at most ``limit`` bytes, or InputError."""
    with open_regular(path, what, limit=limit, follow=follow) as handle:
        data = handle.read(limit + 1)
    if len(data) > limit:
        raise InputError(f"{what} {quoted(str(path))} is too large (more than {limit} bytes; it grew while read)")
    return data


def regular_file(path: Path | str) -> bool:
    """Whether ``path`` is a regular file itself (a symlink, even to a file, is not; nothing is opened)."""
    try:
        return stat.S_ISREG(os.lstat(path).st_mode)
    except OSError:
        return False


def hash_regular(path: Path | str, what: str = "file", *, limit: int, chunk: int = 1 << 20) -> str:
    """Hex sha256 of a file opened as :func:`open_regular` opens it, read in chunks (memory stays ``chunk``)."""
    digest = hashlib.sha256()
    with open_regular(path, what, limit=limit) as handle:
        for block in iter(lambda: handle.read(chunk), b""):
            digest.update(block)
    return digest.hexdigest()

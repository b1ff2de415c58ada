"""Dynamic frame claiming (``render --claim``): processes sharing one output directory take frames one by one.

Static shards wait for the slowest machine; claiming lets every process take the next unclaimed frame, so N
processes started together finish together. A claim is a file ``.flythrough/claims/<index>.claim`` holding the
claimant's host and pid, made by hard-linking a finished temporary file to that name (it fails when the claim
exists, atomically, like ``O_EXCL``, on local file systems and on NFS, and no claim is ever seen half-written);
the claimant removes it once the frame is written and logged. A claim is **stale**, and taken over, when:

- its host is this host and its pid no longer runs (a killed or crashed render on this machine), or
- its host is another machine and the file's mtime is older than ``stale_after`` seconds: every claimant
  touches its claims every ``heartbeat`` seconds while it works, so only a dead machine's claims age.

Taking over a stale claim happens under an ``flock`` of ``claims/.lock``, re-reading the claim first, so two
processes that both find the same stale claim never both take it.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import os
import socket
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path

from flythrough.safeio import open_nofollow, private_dir

CLAIMS_DIR = "claims"
#: Seconds between touches of a process's live claims, and the age after which another host's claim is dead.
HEARTBEAT = 10.0
STALE_AFTER = 60.0


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's live process
        return True
    return True


class FrameClaims:
    """This process's claims in one output directory's ``.flythrough/claims/`` (a context manager).

    ``acquire(index)`` is True when this process now owns frame `index` (and must render it);
    ``release(index)`` once the frame is written and logged; claims still held at exit are removed.
    """

    def __init__(self, state_dir: Path, *, heartbeat: float = HEARTBEAT, stale_after: float = STALE_AFTER) -> None:
        self.folder = Path(state_dir) / CLAIMS_DIR
        self.host, self.pid = socket.gethostname(), os.getpid()
        self._heartbeat, self._stale_after = heartbeat, stale_after
        self._held: set[int] = set()
        self._mutex = threading.Lock()
        self._stop = threading.Event()
        self._toucher: threading.Thread | None = None

    def __enter__(self) -> FrameClaims:
        private_dir(self.folder)
        self._toucher = threading.Thread(target=self._touch_loop, name="flythrough-claims", daemon=True)
        self._toucher.start()
        return self

    def __exit__(self, *exc_info: object) -> None:
        self._stop.set()
        if self._toucher is not None:
            self._toucher.join()
        for index in list(self._held):
            self.release(index)

    def _path(self, index: int) -> Path:
        return self.folder / f"{int(index)}.claim"

    def acquire(self, index: int) -> bool:
        """Claim frame `index`: True when it is now this process's, False while another live process holds it."""
        if self._create(index):
            return True
        if not self.stale(index):
            return False
        with self._takeover_lock():
            if not self.stale(index):  # someone else took it over (or finished it) meanwhile
                return False
            self._path(index).unlink(missing_ok=True)
            return self._create(index)

    def release(self, index: int) -> None:
        """Give up frame `index` (it is written, or this process stops)."""
        with self._mutex:
            self._held.discard(index)
        with contextlib.suppress(FileNotFoundError):
            if self.owner(index) == (self.host, self.pid):
                self._path(index).unlink()

    def owner(self, index: int) -> tuple[str, int] | None:
        """(host, pid) of frame `index`'s claim; None when unclaimed; ("", 0) when unreadable (being written)."""
        try:
            fd = os.open(self._path(index), os.O_RDONLY | os.O_NOFOLLOW)
        except FileNotFoundError:
            return None
        except OSError as error:
            if error.errno == errno.ELOOP:
                return ("", 0)
            raise
        with os.fdopen(fd, "rb") as handle:
            data = handle.read(4096)
        try:
            record = json.loads(data)
            return str(record["host"]), int(record["pid"])
        except (ValueError, KeyError, TypeError):
            return ("", 0)

    def stale(self, index: int) -> bool:
        """Whether frame `index`'s claim belongs to a process that is gone (see the module docstring)."""
        owner = self.owner(index)
        if owner is None:
            return True
        host, pid = owner
        if host == self.host and pid:
            return not _alive(pid)
        try:
            age = time.time() - self._path(index).lstat().st_mtime
        except FileNotFoundError:
            return True
        return age > self._stale_after

    def _create(self, index: int) -> bool:
        """Make the claim whole or not at all: written to a private temporary name, then hard-linked to the
        claim's name, which fails when it exists (atomic like O_EXCL, and a claim is never seen empty)."""
        record = json.dumps({"host": self.host, "pid": self.pid, "time": time.time()}).encode()
        temp = self.folder / f".{int(index)}.{self.host}.{self.pid}.tmp"
        fd = open_nofollow(temp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
        try:
            os.write(fd, record)
        finally:
            os.close(fd)
        try:
            os.link(temp, self._path(index), follow_symlinks=False)
        except FileExistsError:
            return False
        finally:
            temp.unlink(missing_ok=True)
        with self._mutex:
            self._held.add(index)
        return True

    @contextlib.contextmanager
    def _takeover_lock(self) -> Iterator[None]:
        fd = open_nofollow(self.folder / ".lock", os.O_RDWR | os.O_CREAT)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX)
            yield
        finally:
            os.close(fd)

    def _touch_loop(self) -> None:
        """Keep this process's claims fresh for other hosts (their mtime is the heartbeat)."""
        while not self._stop.wait(self._heartbeat):
            with self._mutex:
                held = list(self._held)
            for index in held:
                with contextlib.suppress(OSError):
                    os.utime(self._path(index), follow_symlinks=False)


def claimed_batches(
    todo: Iterable[int], claims: FrameClaims, *, done: Callable[[int], bool], poll: float = 0.2
) -> Iterator[Iterable[int]]:
    """Batches of the frames of `todo` this process gets to render, each to be rendered (and every claim of it
    released) before the next is asked for.

    The first batch is lazy: every frame of `todo` it can claim, claimed only when the renderer asks for it.
    The frames other processes held then are waited for (polling every `poll` seconds, outside any batch, so
    this process's own finished frames are all written first and two processes never wait on each other);
    each later batch is those whose claimant died without finishing them. `done(index)` says whether a frame
    is complete on disk (another process may have finished it since this one looked).
    """
    waiting: list[int] = []

    def first_pass() -> Iterator[int]:
        for index in todo:
            if not claims.acquire(index):
                waiting.append(index)
            elif done(index):
                claims.release(index)
            else:
                yield index

    yield first_pass()
    while waiting:
        taken, still = [], []
        for index in waiting:
            if claims.owner(index) is None and done(index):
                continue  # its claimant finished it
            if not claims.acquire(index):
                still.append(index)
            elif done(index):
                claims.release(index)
            else:
                taken.append(index)
        waiting = still
        if taken:
            yield taken
        elif waiting:
            time.sleep(poll)

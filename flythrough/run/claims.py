"""Dynamic frame claiming (``render --claim``): processes sharing one output directory take frames one by one.

Static shards wait for the slowest machine; claiming lets every process take the next unclaimed frame, so N
processes started together finish together. A claim is a file ``.flythrough/claims/<index>.claim`` holding the
claimant's host and pid, made by hard-linking a finished temporary file to that name (it fails when the claim
exists, atomically, like ``O_EXCL``, on local file systems and on NFS, and no claim is ever seen half-written);
the claimant removes it once the frame is written and logged. A claim records its process's start time and
the machine's boot id beside the pid, so a pid the system gave to another process since (or, after a container
restart, to this very process) is not taken for the claimant. A claim is **stale**, and taken over, when:

- its host is this host and its pid no longer runs, or runs another process (another start time or boot), or
  the claim has no start time to check (only another program writes such a claim), or
- its heartbeat stopped: every claimant touches its claims every ``heartbeat`` seconds while it works, so a
  claim whose mtime is older than ``stale_after`` seconds, or that this process has watched for
  ``stale_after`` seconds of its own clock without its mtime changing (a future mtime, a skewed clock, a claim
  planted by hand), belongs to nobody working.

A claim is read as untrusted input (:func:`flythrough.safeio.read_regular`: never through a symlink, never
blocking on a FIFO, at most 4 KiB); anything but a regular file at a claim's name is an error naming it. A
process that waits for other processes' claims says which, and for how long, every ``NOTE_EVERY`` seconds.

Taking over a stale claim happens under an ``flock`` of ``claims/.lock``, re-reading the claim first, so two
processes that both find the same stale claim never both take it.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import socket
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path

from flythrough.errors import InputError
from flythrough.safeio import open_nofollow, private_dir, read_regular

CLAIMS_DIR = "claims"
#: Seconds between touches of a process's live claims, and the age after which another host's claim is dead.
HEARTBEAT = 10.0
STALE_AFTER = 60.0
#: Seconds between the notes of a process waiting for other processes' claims.
NOTE_EVERY = 30.0
_CLAIM_BYTES = 4096


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError):  # another user's live process; a pid out of range is nobody
        return not isinstance(pid, int) or 0 < pid < 2**31
    return True


def _boot_id() -> str:
    """This machine's boot id ("" where the system does not say): a pid names one process per boot."""
    try:
        return Path("/proc/sys/kernel/random/boot_id").read_text(encoding="ascii").strip()[:64]
    except OSError:
        return ""


def process_start(pid: int) -> str:
    """A token of process ``pid``'s start ("" when unknown): its start time in clock ticks since boot, from
    ``/proc/PID/stat`` (Linux). Two processes that share a pid in one boot have different tokens."""
    try:
        text = Path(f"/proc/{int(pid)}/stat").read_text(encoding="ascii", errors="replace")
        return text.rsplit(")", 1)[1].split()[19]  # field 22, counted after the command name's parenthesis
    except (OSError, IndexError, ValueError, OverflowError):
        return ""


class FrameClaims:
    """This process's claims in one output directory's ``.flythrough/claims/`` (a context manager).

    ``acquire(index)`` is True when this process now owns frame `index` (and must render it);
    ``release(index)`` once the frame is written and logged; claims still held at exit are removed.
    """

    def __init__(self, state_dir: Path, *, heartbeat: float = HEARTBEAT, stale_after: float = STALE_AFTER) -> None:
        self.folder = Path(state_dir) / CLAIMS_DIR
        self.host, self.pid = socket.gethostname(), os.getpid()
        self._heartbeat, self.stale_after = heartbeat, stale_after
        self._held: set[int] = set()
        self._mutex = threading.Lock()
        self._stop = threading.Event()
        self._toucher: threading.Thread | None = None
        self.start, self.boot = process_start(self.pid), _boot_id()
        self._seen: dict[int, tuple[float, float]] = {}  # index -> (mtime, when this process first saw it)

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
        with contextlib.suppress(FileNotFoundError, InputError):  # a claim replaced by a FIFO is not ours
            if self.owner(index) == (self.host, self.pid):
                self._path(index).unlink()

    def owner(self, index: int) -> tuple[str, int] | None:
        """(host, pid) of frame `index`'s claim; None when unclaimed; ("", 0) when unreadable (being written)."""
        record = self._record(index)
        return None if record is None else (record["host"], record["pid"])

    def _record(self, index: int) -> dict | None:
        """Frame `index`'s claim as {"host", "pid", "start", "boot"}; None when unclaimed. A claim that is not
        a regular file of at most 4 KiB is an InputError naming it (it is not a claim this program made)."""
        try:
            data = read_regular(self._path(index), "frame claim", limit=_CLAIM_BYTES)
        except FileNotFoundError:
            return None
        empty = {"host": "", "pid": 0, "start": None, "boot": None}
        try:
            record = json.loads(data)
        except (ValueError, RecursionError):
            return empty
        if not isinstance(record, dict):
            return empty
        host, pid = record.get("host"), record.get("pid")
        if not isinstance(host, str) or not isinstance(pid, int) or isinstance(pid, bool) or not 0 < pid < 2**31:
            return empty
        start, boot = record.get("start"), record.get("boot")
        return {"host": host[:255], "pid": pid, "start": start if isinstance(start, str) else None,
                "boot": boot if isinstance(boot, str) else None}

    def stale(self, index: int) -> bool:
        """Whether frame `index`'s claim belongs to a process that is gone (see the module docstring)."""
        record = self._record(index)
        if record is None:
            return True
        if record["host"] == self.host and record["pid"]:
            if not _alive(record["pid"]):
                return True
            if record["start"] is None or record["start"] != process_start(record["pid"]):
                return True  # no start time to check, or the pid is another process's now
            if record["boot"] is not None and self.boot and record["boot"] != self.boot:
                return True
            if record["pid"] == self.pid and index not in self._held:
                return True  # this process's pid and start, yet not its claim: a restart in place
        try:
            mtime = self._path(index).lstat().st_mtime
        except FileNotFoundError:
            return True
        now = time.monotonic()
        seen_mtime, since = self._seen.get(index, (None, now))
        if seen_mtime != mtime:
            self._seen[index] = (mtime, now)
            since = now
        return time.time() - mtime > self.stale_after or now - since > self.stale_after

    def _create(self, index: int) -> bool:
        """Make the claim whole or not at all: written to a private temporary name, then hard-linked to the
        claim's name, which fails when it exists (atomic like O_EXCL, and a claim is never seen empty)."""
        record = json.dumps({"host": self.host, "pid": self.pid, "start": self.start, "boot": self.boot,
                             "time": time.time()}).encode()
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
    todo: Iterable[int], claims: FrameClaims, *, done: Callable[[int], bool], poll: float = 0.2,
    report: Callable[[str], None] | None = None, note_every: float = NOTE_EVERY,
) -> Iterator[Iterable[int]]:
    """Batches of the frames of `todo` this process gets to render, each to be rendered (and every claim of it
    released) before the next is asked for.

    The first batch is lazy: every frame of `todo` it can claim, claimed only when the renderer asks for it.
    The frames other processes held then are waited for (polling every `poll` seconds, outside any batch, so
    this process's own finished frames are all written first and two processes never wait on each other);
    each later batch is those whose claimant died without finishing them. `done(index)` says whether a frame
    is complete on disk (another process may have finished it since this one looked). While it waits,
    `report` gets a line every `note_every` seconds: which frames, held by whom, waited on for how long.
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
    started = last_note = time.monotonic()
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
            now = time.monotonic()
            if report is not None and now - last_note >= note_every:
                last_note = now
                report(_waiting_note(claims, waiting, now - started))
            time.sleep(poll)


def _waiting_note(claims: FrameClaims, waiting: list[int], seconds: float) -> str:
    """'waiting 30 s for 3 frames claimed by other processes: 4 (host b, pid 12), ...' (the first five)."""
    shown = []
    for index in waiting[:5]:
        with contextlib.suppress(InputError):
            owner = claims.owner(index)
            shown.append(f"{index}" + (f" (host {owner[0]}, pid {owner[1]})" if owner else ""))
    more = f", ... ({len(waiting) - 5} more)" if len(waiting) > 5 else ""
    return (f"waiting {seconds:.0f} s for {len(waiting)} frame(s) claimed by other processes: "
            f"{', '.join(shown)}{more} (a claim nobody refreshes is taken over after {claims.stale_after:g} s)")

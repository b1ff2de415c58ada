"""The one owner of a render's output directory: its lock, its manifest, its frame names and its writes.

Everything that touches a frame directory goes through :class:`RenderDirectory`: the renderer (and every
executor behind it) only hands encoded frames over, ``video`` and ``sheet`` list the frames through it, so no
name from a manifest or spec can point anywhere but inside the directory.

Writing happens in a :meth:`RenderDirectory.session`: the start-up lock ``.flythrough/lock`` is taken before
the manifest is read, the manifest is checked (another shot's is refused, or with ``overwrite`` replaced and
only the files its checked pattern names inside the directory deleted), and a shared ``.flythrough/busy`` lock
is held until the session ends, so a render of a different shot is refused while this one runs. Frames are
accepted through :func:`flythrough.safeio.write_atomic` and logged in this process's progress log.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import os
import stat
from collections.abc import Iterable, Iterator
from pathlib import Path

from flythrough.errors import InputError, RenderError, quoted
from flythrough.limits import MAX_MANIFEST_BYTES, max_frame_bytes
from flythrough.output.files import npy_complete, png_complete, sha256_file
from flythrough.output.manifest import (
    MANIFEST,
    STATE_DIR,
    ProgressLog,
    check_manifest,
    manifest_text,
    progress_path,
    recorded_checksums,
    remove_progress,
    shot_differences,
)
from flythrough.safeio import (
    confine,
    open_nofollow,
    private_dir,
    read_regular,
    regular_file,
    remove_stale_temps,
    write_atomic,
)


class RenderDirectory:
    """A frame directory: ``manifest.json``, the frames its pattern names, and ``.flythrough/`` state."""

    def __init__(self, path: Path | str) -> None:
        self.path = Path(path).absolute()

    # -- reading ----------------------------------------------------------------------------------------------

    def read_manifest(self, *, require_hash: bool = True) -> dict | None:
        """The validated manifest, None when there is none; InputError when it is unreadable or invalid.

        require_hash : a render's manifest carries its shot hash; video and sheet also take a manifest of
        another tool with just ``frame_count`` and ``frame_pattern`` (and ``fps``).
        """
        path = self.path / MANIFEST
        try:
            data = read_regular(path, "manifest", limit=MAX_MANIFEST_BYTES)
        except FileNotFoundError:
            return None
        except InputError as error:
            raise InputError(f"{error}; not a manifest of a shot within the frame limit (remove it or use "
                             f"--overwrite)") from None
        try:
            manifest = json.loads(data.decode("utf-8"))
        except (UnicodeDecodeError, ValueError, RecursionError) as error:
            reason = str(error)[:200] if not isinstance(error, RecursionError) else "nested too deeply"
            raise InputError(f"{quoted(str(path))} is not valid JSON ({reason}); remove it or use --overwrite"
                             ) from None
        return check_manifest(manifest, path, require_hash=require_hash)

    def file(self, pattern: str, index: int) -> Path:
        """The path of frame ``index`` under ``pattern`` (a checked pattern), confined to the directory."""
        return confine(self.path, pattern.format(index=index), "frame file name")

    def frame_files(self, manifest: dict, index: int) -> dict[str, Path]:
        """{kind: path} of frame ``index``'s files: ``color`` and, with depth maps, ``depth``."""
        files = {"color": self.file(manifest["frame_pattern"], index)}
        if manifest.get("depth"):
            files["depth"] = self.file(manifest["depth"]["pattern"], index)
        return files

    def present_frames(self, manifest: dict) -> dict[int, Path]:
        """{index: path} of the manifest's colour frames present as regular files (symlinks are not frames)."""
        present = self._listing(manifest["frame_pattern"], manifest["frame_count"], regular=True)
        return {index: self.path / name for index, name in present.items()}

    def shot_files(self, manifest: dict) -> list[Path]:
        """Every file of the manifest's shot present in the directory (frames and depth maps)."""
        patterns = [manifest["frame_pattern"]] + ([manifest["depth"]["pattern"]] if manifest.get("depth") else [])
        return [self.path / name for pattern in patterns
                for name in self._listing(pattern, manifest["frame_count"], regular=False).values()]

    def _listing(self, pattern: str, count: int, *, regular: bool) -> dict[int, str]:
        """{index: name relative to the directory} of the files ``pattern`` names that exist (``regular``:
        only regular files). One directory listing, not a lookup per frame: a shot may have 100 000."""
        folder, _, name_pattern = pattern.rpartition("/")
        base = confine(self.path, folder, "frame folder") if folder else self.path
        try:
            if folder and not stat.S_ISDIR(os.lstat(base).st_mode):
                return {}  # a symlink in place of depth/ leads out of the directory
            with os.scandir(base) as entries:
                found = {entry.name: entry for entry in entries}
        except (FileNotFoundError, NotADirectoryError):
            return {}
        names = ((index, name_pattern.format(index=index)) for index in range(count))
        prefix = f"{folder}/" if folder else ""
        return {
            index: prefix + name
            for index, name in names
            if name in found and (not regular or found[name].is_file(follow_symlinks=False))
        }

    # -- writing ----------------------------------------------------------------------------------------------

    @property
    def state(self) -> Path:
        """The ``.flythrough/`` folder of locks, progress logs and frame claims."""
        return self.path / STATE_DIR

    @contextlib.contextmanager
    def locked(self) -> Iterator[None]:
        """Hold the directory's start-up lock (the one a :meth:`session` starts under): a read, check and write
        of files beside the frames done inside is seen whole by every other process (``transforms.json`` listing
        what shards finishing together wrote)."""
        with _flock(self._made("") / "lock", fcntl.LOCK_EX):
            yield

    def _made(self, folder: str) -> Path:
        """The state folder, made with the directory and ``folder`` (relative; "" for none) when missing."""
        try:
            self.path.mkdir(parents=True, exist_ok=True)
            if folder:
                private_dir(confine(self.path, folder, "folder name"))
            return private_dir(self.state)
        except OSError as error:
            raise RenderError(f"cannot write to {quoted(str(self.path))}: {error.strerror or error}") from None

    def held(self, name: str) -> bool:
        """Whether another process holds the lock ``.flythrough/NAME`` (see :meth:`holding`)."""
        return _held(confine(self.state, name, "lock name"))

    @contextlib.contextmanager
    def holding(self, name: str) -> Iterator[None]:
        """Hold the lock ``.flythrough/NAME`` shared while a step works (others test it with :meth:`held`)."""
        with _flock(confine(self.state, name, "lock name"), fcntl.LOCK_SH):
            yield

    def named(self, name: str) -> Path:
        """The path of the file ``name`` beside the frames (a relative name, confined to the directory)."""
        return confine(self.path, name)

    def has(self, name: str) -> bool:
        """Whether the file ``name`` beside the frames is there as a regular file (a symlink is not)."""
        return regular_file(self.named(name))

    def write(self, name: str, data: bytes | str) -> Path:
        """Write the file ``name`` (relative, confined) atomically, its folders made (never through a symlink)."""
        path = self.named(name)
        folder = self.path
        for part in Path(name).parts[:-1]:
            folder = private_dir(folder / part)
        write_atomic(path, data)
        return path

    def remove(self, name: str) -> None:
        """Delete the file ``name`` beside the frames when it is there."""
        self.named(name).unlink(missing_ok=True)

    def tidy(self, folder: str) -> None:
        """Remove the temporary files this host's dead processes left in ``folder`` (relative, confined)."""
        path = confine(self.path, folder, "folder name") if folder else self.path
        if path.is_dir():
            remove_stale_temps(path)

    @contextlib.contextmanager
    def session(
        self,
        manifest: dict,
        *,
        shard: tuple[int, int] | None = None,
        overwrite: bool = False,
        per_process: bool = False,
    ) -> Iterator[RenderSession]:
        """Claim the directory for ``manifest``'s shot (its records: the frames this run asks for).

        per_process : a progress log of this process's own (processes claiming frames share no shard name).
        """
        fresh = not os.path.lexists(self.path)
        state = self._made("depth" if manifest.get("depth") else "")
        with contextlib.ExitStack() as stack:
            start = stack.enter_context(_flock(state / "lock", fcntl.LOCK_EX))
            busy = state / "busy"
            self._prepare(manifest, busy, overwrite=overwrite)
            stack.enter_context(_flock(busy, fcntl.LOCK_SH))
            for folder in (self.path, self.path / "depth"):
                if folder.is_dir():
                    remove_stale_temps(folder)
            start.close()
            log = stack.enter_context(ProgressLog(progress_path(self.path, shard, per_process=per_process),
                                                  manifest["hash"]))
            session = RenderSession(self, manifest, log)
            try:
                yield session
            except BaseException:
                if fresh and not session.accepted:
                    stack.close()
                    self._remove_fresh()
                raise

    def _remove_fresh(self) -> None:
        """Undo a session that created the directory and wrote no frame (it failed at the start): no stray
        manifest or state is left behind. Only the files a session creates are removed, then empty folders."""
        for name in (MANIFEST, f"{STATE_DIR}/lock", f"{STATE_DIR}/busy"):
            with contextlib.suppress(FileNotFoundError):
                os.unlink(self.path / name)
        for log in (self.path / STATE_DIR).glob("progress-*.jsonl"):
            log.unlink(missing_ok=True)
        for folder in (self.path / STATE_DIR, self.path / "depth", self.path):
            with contextlib.suppress(OSError):
                folder.rmdir()  # only when empty

    def _prepare(self, manifest: dict, busy: Path, *, overwrite: bool) -> None:
        """Under the start-up lock: make the manifest this shot's, merging the records of earlier runs."""
        try:
            existing = self.read_manifest()
        except InputError:
            if not overwrite:
                raise
            existing = None  # replaced; nothing is deleted, since its names cannot be trusted
        records = {record["index"]: record for record in manifest["frames"]}
        if existing is not None and existing["hash"] != manifest["hash"]:
            if _held(busy):
                raise RenderError(f"{quoted(str(self.path))} is being rendered by another process for a different "
                                  f"shot (hash {existing['hash'][:12]}); wait for it or choose another -o")
            old_files = self.shot_files(existing)
            if old_files and not overwrite:
                raise RenderError(
                    f"{quoted(str(self.path))} holds {len(old_files)} frame(s) of a different shot (this shot vs "
                    f"theirs: {shot_differences(existing, manifest)}): pass --overwrite to replace them or choose "
                    f"another output directory with -o"
                )
            for path in old_files:
                path.unlink(missing_ok=True)
            remove_progress(self.path)
            existing = None
        if existing is None and not overwrite:
            strays = self.shot_files(manifest)
            if strays:
                raise RenderError(
                    f"{quoted(str(self.path))} holds frame files ({strays[0].name}, ...) but no manifest.json: "
                    f"pass --overwrite to replace them or choose another output directory with -o"
                )
        if existing is not None:
            records = {record["index"]: record for record in existing.get("frames", [])} | records
        merged = manifest | {"frames": list(records.values())}
        if merged != existing:
            write_atomic(self.path / MANIFEST, manifest_text(merged))


class RenderSession:
    """An open claim on a directory for one shot: says which frames are missing, accepts encoded frames."""

    def __init__(self, directory: RenderDirectory, manifest: dict, log: ProgressLog) -> None:
        self.directory, self.manifest, self._log = directory, manifest, log
        self.accepted = 0

    def missing(self, indices: Iterable[int], *, overwrite: bool = False) -> tuple[list[int], list[int]]:
        """(to render, already complete) of ``indices``; complete frames newly verified are logged."""
        indices = [int(i) for i in indices]
        if overwrite:
            return indices, []
        recorded = recorded_checksums(self.directory.path, self.manifest["hash"])
        todo, skipped = [], []
        for index in indices:
            checksums = self._complete(index, recorded.get(index))
            if checksums is None:
                todo.append(index)
            else:
                skipped.append(index)
                if index not in recorded:
                    self._log.record(index, checksums)
        return todo, skipped

    def asked(self, indices: list[int], *, to_render: int) -> None:
        """Note in the progress log which frames this run was asked for and how many it renders."""
        self._log.asked(indices, to_render=to_render)

    def accept(self, index: int, files: dict[str, bytes]) -> None:
        """Write frame ``index``'s encoded files (``{"color": png, "depth": ...}``) atomically, then log them."""
        paths = self.directory.frame_files(self.manifest, index)
        checksums = {}
        for kind, data in files.items():
            write_atomic(paths[kind], data)
            checksums[kind] = hashlib.sha256(data).hexdigest()
        self._log.record(index, checksums)
        self.accepted += 1

    def _complete(self, index: int, recorded: dict[str, str] | None) -> dict[str, str] | None:
        checksums = {}
        for kind, path in self.directory.frame_files(self.manifest, index).items():
            if not regular_file(path):
                return None
            checksum = sha256_file(path, max_frame_bytes(self.manifest["width"], self.manifest["height"]))
            if checksum is None:
                return None
            whole = recorded.get(kind) == checksum if recorded is not None else self._whole(kind, path)
            if not whole:
                return None
            checksums[kind] = checksum
        return checksums

    def _whole(self, kind: str, path: Path) -> bool:
        width, height = self.manifest["width"], self.manifest["height"]
        if kind == "color" or self.manifest["depth"]["format"] == "png":
            return png_complete(path, width, height)
        return npy_complete(path, (height, width))


@contextlib.contextmanager
def _flock(path: Path, operation: int) -> Iterator[contextlib.ExitStack]:
    """Hold ``flock(operation)`` on ``path`` (opened without following a symlink); ``close()`` releases early."""
    fd = open_nofollow(path, os.O_RDWR | os.O_CREAT)
    with contextlib.ExitStack() as release:
        release.callback(os.close, fd)
        fcntl.flock(fd, operation)
        yield release


def _held(path: Path) -> bool:
    """Whether another process holds a lock on ``path`` (a render is running in the directory)."""
    fd = open_nofollow(path, os.O_RDWR | os.O_CREAT)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    finally:
        os.close(fd)
    return False

"""The spec being edited: key and option edits on the TOML document itself, validated by the spec's own rules.

:class:`EditSession` is what ``flythrough edit`` drives; it knows nothing of browsers, so every edit the editor
offers is testable here. The document is a tomlkit document, so a save keeps the user's comments, field order
and formatting; only the values edited change. Every pose it reports comes from :func:`~flythrough.animation.camera.
shot_poses` on the spec as it would be saved, so the editor shows exactly what ``render`` renders.
"""

from __future__ import annotations

import contextlib
import functools
import os
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import tomlkit
from tomlkit.items import Table

from flythrough.animation.camera import Poses, key_pass_times, orbit_shot, shot_poses
from flythrough.curves import FAMILIES, family_options
from flythrough.edit.renders import SceneCache
from flythrough.edit.world import EditWorld, read_world, world_key
from flythrough.errors import InputError, SceneError, SpecError
from flythrough.export.spec_text import shot_data, to_toml
from flythrough.run.pipeline import Production
from flythrough.safeio import write_atomic
from flythrough.spec import Shot, parse_spec

#: Channels that hold one key per position key when they are keyed (sync = "keys").
SYNCED = ("look_at", "up", "roll", "fov", "focus")
#: Channels the editor can move keys of.
CHANNELS = ("position", *SYNCED)
#: An object's channels (``[objects.position]`` ...), those after position one key per position key.
OBJECT_CHANNELS = ("position", "forward", "up", "scale")
#: Channels whose keys are numbers (the others are points [x, y, z]; scale keys may be either).
SCALARS = ("roll", "fov", "focus")
#: Significant digits kept of an edited coordinate (a dragged gizmo gives 17).
DIGITS = 7


def _number(value: float) -> float:
    return float(f"{float(value):.{DIGITS}g}")


def _point(value: Sequence[float] | np.ndarray) -> list[float]:
    point = np.asarray(value, dtype=np.float64).reshape(-1)
    if point.shape != (3,) or not np.isfinite(point).all():
        raise InputError(f"expected a point of 3 finite numbers [x, y, z], got {np.asarray(value).tolist()}")
    return [_number(v) for v in point]


#: Seconds within which repeated edits of one field are one undo step (a drag, or typing a number).
MERGE_SECONDS = 2.0


def _undoable(fields: int | None = None) -> Callable[[Callable], Callable]:
    """An edit verb as one step of undo: the document as it was before is kept for :meth:`EditSession.undo`, and a
    verb that fails half-way leaves the document as it was (no half-made edit).

    fields : how many leading arguments name the field edited (a channel and key index, a dotted path); edits
    of the same field following each other within :data:`MERGE_SECONDS` are one step, as a gizmo's drag or a
    number typed digit by digit is one edit to the user. None: every call is a step of its own.
    """

    def wrap(verb: Callable) -> Callable:
        @functools.wraps(verb)
        def step(self: EditSession, *args: Any, **kwargs: Any) -> Any:
            if self._editing:  # a verb calling another is one step
                return verb(self, *args, **kwargs)
            before = tomlkit.dumps(self.document)
            self._editing = True
            with contextlib.suppress(SpecError, InputError):  # an invalid spec keeps the last length known
                self._duration = float(self.shot().output.duration)  # the shot's length before this edit
            try:
                result = verb(self, *args, **kwargs)
            except BaseException:
                self.document = tomlkit.parse(before)
                raise
            finally:
                self._editing = False
            if tomlkit.dumps(self.document) != before:
                key = None if fields is None else (verb.__name__, *args[:fields], kwargs.get("owner"))
                now = time.monotonic()
                last_key, last_time = self._last_step
                if key is None or key != last_key or now - last_time > MERGE_SECONDS or not self._undo:
                    self._undo.append(before)
                self._last_step = (key, now)
                self._redo.clear()
            return result

        return step

    return wrap


class EditSession:
    """One spec under edit: a tomlkit document, the file it saves to, and whether it has unsaved edits.

    path : the spec file (for a session started from a mesh: the file Save will create)
    document : the tomlkit document (comments and order of the file it was read from)
    """

    def __init__(self, document: tomlkit.TOMLDocument, path: Path, *, existing: bool) -> None:
        self.document = document
        self.path = Path(path).resolve()
        self.saved = False
        self._existing = existing
        self._baseline = tomlkit.dumps(document)  # the text on disk (or, from a mesh, the text it started as)
        self._undo: list[str] = []
        self._redo: list[str] = []
        self._editing = False
        self._last_step: tuple[tuple | None, float] = (None, 0.0)  # the field of the last step, and when
        self._duration = 0.0
        self._cache: tuple[str, Shot] | None = None
        self._world: EditWorld | None = None
        self._productions: dict[tuple, tuple[str, Production]] = {}
        self._scenes = SceneCache()
        if self.shot().path.sampler is not None:  # a session starts from a valid spec of a path
            raise InputError(f"{self.path}: a sampler shot ([path] sampler = {self.shot().path.sampler!r}) has "
                             "views, not keys to edit")

    # -- construction ------------------------------------------------------------------------------------------

    @classmethod
    def from_spec(cls, path: str | Path) -> EditSession:
        """Edit an existing spec file; SpecError if it cannot be read or does not validate."""
        path = Path(path).resolve()
        try:
            text = path.read_text(encoding="utf-8")
        except FileNotFoundError:
            raise SpecError(path, ["file not found"]) from None
        except (OSError, UnicodeDecodeError) as error:
            raise SpecError(path, [f"cannot read the file: {error}"]) from None
        try:
            document = tomlkit.parse(text)
        except tomlkit.exceptions.ParseError as error:
            raise SpecError(path, [f"not valid TOML: {error}"]) from None
        return cls(document, path, existing=True)

    @classmethod
    def from_mesh(cls, mesh: str | Path, spec: str | Path | None = None) -> EditSession:
        """A new spec for a mesh file (or built-in scene name), starting as the automatic orbit.

        spec : the file Save writes; default ``<mesh stem>.toml`` beside the mesh (a built-in: in the current
        folder). Nothing is written until :meth:`save`, which never replaces an existing file unless asked.
        """
        from flythrough.scene.builtins import BUILTIN_SCENES
        from flythrough.scene.load import scene_bounds

        source = Path(mesh)
        if source.is_file():
            source = Path(os.path.abspath(source))  # not resolved: a link's spec goes beside the link
            scene: dict[str, Any] = {"mesh": source}
            default = source.with_suffix(".toml")
        elif str(mesh) in BUILTIN_SCENES:
            scene = {"builtin": str(mesh)}
            default = Path.cwd() / f"{mesh}.toml"
            source = str(mesh)
        else:
            raise SceneError(f"mesh {str(mesh)!r} is neither a file nor a built-in scene ({', '.join(BUILTIN_SCENES)})")
        target = Path(spec).resolve() if spec is not None else default
        shot = orbit_shot(scene_bounds(source), source=target, scene=scene)
        header = (f"flythrough shot of {Path(str(mesh)).name}, written by `flythrough edit`.\n"
                  f"Check it with `flythrough validate {target.name}`, render it with `flythrough render "
                  f"{target.name}`.")
        data = shot_data(shot, folder=target.parent)
        if "mesh" in scene:  # as given: the shot holds the resolved file, a link's target
            data["scene"]["mesh"] = Path(os.path.relpath(source, target.parent)).as_posix()
        return cls(tomlkit.parse(to_toml(data, header=header)), target, existing=False)

    # -- reading -----------------------------------------------------------------------------------------------

    @property
    def modified(self) -> bool:
        """Whether the document differs from the file (or, for a new spec, from the orbit it started as)."""
        return tomlkit.dumps(self.document) != self._baseline

    @property
    def on_disk(self) -> bool:
        """Whether the spec file exists as this session knows it (read from it, or saved)."""
        return self._existing or self.saved

    def data(self) -> dict[str, Any]:
        """The spec as plain TOML data (what a save would write)."""
        return self.document.unwrap()

    def shot(self, source: Path | None = None) -> Shot:
        """The validated shot of the document as it stands; SpecError with every problem otherwise."""
        source = Path(source).resolve() if source is not None else self.path
        text = tomlkit.dumps(self.document)
        if source == self.path and self._cache is not None and self._cache[0] == text:
            return self._cache[1]
        data = self.data()
        if source != self.path:
            data = _rebased(data, self.path.parent, source.parent)
        shot = parse_spec(data, source=source)
        if source == self.path:
            self._cache = (text, shot)
        return shot

    def problems(self) -> list[str]:
        """What makes the document an invalid spec now (empty when it is valid)."""
        try:
            shot_poses(self.shot())
        except SpecError as error:
            return error.problems
        except InputError as error:
            return [str(error)]
        return []

    def production(self, *, size: tuple[int, int] | None = None, draft: bool = False) -> Production:
        """The shot as ``render`` films it, from the pipeline (:func:`~flythrough.run.pipeline.produce`): every
        frame's camera, every object's transform, the scene checks. The scene is read once per session."""
        written = self.shot()
        if self._world is None or self._world.key != world_key(written):
            self._world = read_world(written)
            self._productions.clear()
        text = tomlkit.dumps(self.document)
        key = (size, draft)
        cached = self._productions.get(key)
        if cached is None or cached[0] != text:
            if len(self._productions) > 4:
                self._productions.clear()
            cached = (text, self._world.production(written, size=size, draft=draft))
            self._productions[key] = cached
        return cached[1]

    @property
    def world(self) -> EditWorld:
        """The scene as read for the current spec (read on first use)."""
        if self._world is None:
            self.production()
        return self._world

    def refusals(self) -> list[str]:
        """Why ``validate`` and ``render`` would refuse the spec as it stands (empty: they take it)."""
        problems = self.problems()
        if problems:
            return problems
        production = self.production()
        capped = production.shot.path.max_turn_rate is not None and production.turns is not None
        return [*production.check.errors, *(production.turns.errors if capped else ())]

    def poses(self) -> Poses:
        """Every frame's pose, exactly as ``render`` would compute them from the saved spec."""
        return shot_poses(self.shot())

    def key_times(self) -> np.ndarray | None:
        """Seconds at which the camera passes each position key (None for approximating families)."""
        times = key_pass_times(self.shot())
        return None if times is None else times[: len(self.keys("position"))]

    def keys(self, channel: str, *, owner: str | None = None) -> list[Any]:
        """The keys of a channel of the camera (owner None) or of an object, as plain values ([] when the
        channel is not given)."""
        table = self._channel(channel, create=False, owner=owner)
        return [] if table is None else list(table.unwrap().get("keys", []))

    def times(self, *, owner: str | None = None) -> list[float] | None:
        """The position keys' times in seconds of the camera or an object, None when the spec gives none."""
        table = self._channel("position", create=False, owner=owner)
        times = None if table is None else table.get("times")
        return None if times is None else [float(t) for t in times]

    def surface_point(self, origin: Sequence[float], direction: Sequence[float]) -> list[float] | None:
        """Where the ray from ``origin`` along ``direction`` first meets the static scene (the collider's ray
        query), or None when it meets nothing."""
        return self.world.surface_point(origin, direction)

    def render_frame(self, index: int, *, size: tuple[int, int] | None = None) -> np.ndarray:
        """(H, W, 3) uint8: frame ``index`` of the shot as it stands, rendered by the pipeline at ``size``
        (width, height; default the spec's), as ``render`` would write it."""
        from flythrough.edit.renders import render_frame

        production = self.production(size=size)
        return render_frame(self._scenes.scene(production.shot), production, index)

    def draft_video(self, *, size: tuple[int, int] | None = None,
                    progress: Callable[[int, int], None] | None = None) -> Path:
        """Render the whole shot as it stands (one sample a frame, as ``render --draft``) at ``size`` and write
        it as ``draft.mp4`` in the spec's output directory; returns its path."""
        from flythrough.edit.renders import DRAFT_VIDEO, draft_video

        production = self.production(size=size, draft=True)
        output = Path(production.shot.output.dir) / DRAFT_VIDEO
        return draft_video(self._scenes.scene(production.shot), production, output, progress=progress)

    # -- undo --------------------------------------------------------------------------------------------------

    def undo(self) -> bool:
        """Take back the last edit (False when there is none); unlimited within the session."""
        return self._step(self._undo, self._redo)

    def redo(self) -> bool:
        """Make again the last edit undone (False when there is none); a new edit clears what could be redone."""
        return self._step(self._redo, self._undo)

    @property
    def can_undo(self) -> bool:
        return bool(self._undo)

    @property
    def can_redo(self) -> bool:
        return bool(self._redo)

    def _step(self, source: list[str], other: list[str]) -> bool:
        if not source:
            return False
        other.append(tomlkit.dumps(self.document))
        self.document = tomlkit.parse(source.pop())
        self._last_step = (None, 0.0)
        return True

    # -- editing -----------------------------------------------------------------------------------------------

    @_undoable()
    def add_key(self, position: Sequence[float], look_at: Sequence[float] | None, index: int | None = None) -> int:
        """Insert a camera key (position and the point it looks at) before key ``index``, or append it.

        Every channel synced to the position gets a key there too (up and roll/fov/focus copy their neighbour),
        key times make room (between neighbours, or one interval before the start or after the end), and a fixed
        target or look-ahead view becomes look-at keys so the new key's view is kept. Returns the new index.
        """
        point = _point(position)
        n = len(self.keys("position"))
        index = self._insertion(n, index)
        if look_at is not None:
            self._keyed_view(n)
        elif "look_at" in self._synced_channels(n):
            raise InputError("this spec has look-at keys: give the point the new key looks at")
        self._insert(None, index, point, {"look_at": None if look_at is None else _point(look_at)})
        return index

    @_undoable()
    def add_object_key(self, owner: str, position: Sequence[float], index: int | None = None) -> int:
        """Insert a position key of object ``owner`` before key ``index`` (or append it), its synced channels
        and times making room as for the camera's. Returns the new index."""
        n = len(self.keys("position", owner=owner))
        index = self._insertion(n, index)
        self._insert(owner, index, _point(position), {})
        return index

    @_undoable(2)
    def move_key(self, channel: str, index: int, point: Sequence[float] | float, *, owner: str | None = None) -> None:
        """Set key ``index`` of a channel: a point [x, y, z] (position, look_at, up, forward) or a number (roll,
        fov, focus; scale takes either)."""
        keys = self._existing_keys(channel, index, owner)
        scalar = channel in SCALARS or (channel == "scale" and not isinstance(point, Sequence | np.ndarray))
        keys[index] = _number(point) if scalar else _point(point)

    @_undoable(2)
    def set_value(self, channel: str, index: int, value: Sequence[float] | float) -> None:
        """Set key ``index`` of a camera channel, keying it first when the spec holds it fixed: a roll, fov or
        focus (or a held single key) becomes one key per position key, each the value it has now."""
        n = len(self.keys("position"))
        if not 0 <= int(index) < n:
            raise InputError(f"key index {index} is out of range: expected 0..{n - 1}")
        if channel in SCALARS and len(self.keys(channel)) != n and self._sync() == "keys":
            held = self.keys(channel)
            start = held[0] if held else self._lens_value(channel)
            table = self._channel(channel, create=True)
            table["keys"] = [start] * n
        self.move_key(channel, index, value)

    @_undoable(1)
    def set_time(self, index: int, seconds: float, *, owner: str | None = None) -> None:
        """Set the time of position key ``index`` (seconds), between its neighbours' times; a spec without key
        times gets them (the camera: where it passes its keys now; an object: spread evenly over the shot). The
        last camera key's time is the shot's duration."""
        current = self.times(owner=owner)
        n = len(self.keys("position", owner=owner))
        if current is None:
            current = self._pass_times(owner, n + self._closed(owner))
        if not 0 <= int(index) < n:
            raise InputError(f"key index {index} is out of range: expected 0..{n - 1}")
        seconds = float(seconds)
        if index == 0 and seconds != 0:
            raise InputError("the first key is at 0 s: key times start at 0")
        if owner is not None and index == len(current) - 1:
            raise InputError(f"object {owner!r}'s last key is at the shot's end; change the shot's duration instead")
        low = current[index - 1] if index > 0 else -np.inf
        high = current[index + 1] if index + 1 < len(current) else np.inf
        if not (low < seconds < high or (index == 0 and seconds == 0)) or not np.isfinite(seconds):
            raise InputError(f"key {index}'s time must lie between its neighbours' ({low:g} s and {high:g} s), got "
                             f"{seconds:g}")
        current[index] = seconds
        self._set_times(current, owner)

    @_undoable(0)
    def set_duration(self, seconds: float) -> None:
        """Set the shot's length, stretching the camera's key times with it (and the frame count, when the spec
        gives frames instead of a duration)."""
        seconds = float(seconds)
        if not np.isfinite(seconds) or seconds <= 0:
            raise InputError(f"expected a positive duration in seconds, got {seconds:g}")
        output = self.document.setdefault("output", tomlkit.table())
        times = self.times()
        if times is not None and times[-1] > 0:
            self._set_times([t * seconds / times[-1] for t in times], None)
        if "frames" in output:
            output["frames"] = max(1, round(seconds * float(output.get("fps", 30.0))))
        else:
            output["duration"] = _number(seconds)
        self._duration = seconds
        self._stretch_objects()

    @_undoable()
    def delete_key(self, channel: str, index: int, *, owner: str | None = None) -> None:
        """Remove key ``index`` of a channel; on ``"position"`` with sync = "keys" the whole key goes (its
        look-at, up, roll, fov and focus keys and its time), so the spec stays valid."""
        keys = self._existing_keys(channel, index, owner)
        if channel == "position":
            n = len(keys)
            for name in self._synced_channels(n, owner):
                del self._channel(name, create=False, owner=owner)["keys"][index]
            self._delete_time(index, n, owner)
        del keys[index]

    @_undoable(1)
    def set_option(self, path: str, value: Any) -> None:
        """Set a field by its dotted path (``"path.timing"``, ``"path.position.kind"``); None removes it.

        A new curve family drops the options of the old one it does not take (alpha, tension ...).
        """
        *parents, name = path.split(".")
        if not parents or not all(parents) or not name:
            raise InputError(f"expected a dotted field path like 'path.timing', got {path!r}")
        table: Any = self.document
        for part in parents:
            if part not in table:
                if value is None:
                    return
                table[part] = tomlkit.table()
            table = table[part]
            if not isinstance(table, dict):
                raise InputError(f"{path}: {part} is not a table")
        if value is None:
            table.pop(name, None)
        else:
            table[name] = value.tolist() if isinstance(value, np.ndarray) else value
        if name == "kind" and isinstance(value, str) and parents[-1] in CHANNELS:
            known = set(family_options(value)) if value in FAMILIES else set()
            for option in [k for k in table if k not in ("kind", "keys", "times", "timing") and k not in known]:
                del table[option]

    # -- saving ------------------------------------------------------------------------------------------------

    def save(self, path: str | Path | None = None, *, overwrite: bool = False) -> Path:
        """Write the spec (default: the file it was read from or is meant for), valid or not: work is never
        lost; :meth:`refusals` says what ``validate`` and ``render`` will say of it.

        Nothing is written when ``path`` exists and is not the session's own existing file, unless ``overwrite``.
        """
        target = Path(path).resolve() if path is not None else self.path
        own = target == self.path and self.on_disk
        if target.exists() and not own and not overwrite:
            raise InputError(f"{target} exists; choose another file or confirm replacing it")
        document = self.document
        if target.parent != self.path.parent:
            document = tomlkit.parse(tomlkit.dumps(self.document))
            _rebase_document(document, self.path.parent, target.parent)
        target.parent.mkdir(parents=True, exist_ok=True)
        write_atomic(target, tomlkit.dumps(document), overwrite=own or overwrite)
        if target == self.path:
            self._baseline = tomlkit.dumps(self.document)
            self.saved = True
        return target

    # -- internals ---------------------------------------------------------------------------------------------

    def _owner_table(self, owner: str | None, *, create: bool) -> Any:
        """The camera's [path] table (owner None) or the [[objects]] entry named ``owner``."""
        if owner is None:
            path = self.document.get("path")
            if path is None and create:
                path = self.document.setdefault("path", tomlkit.table())
            return path
        for entry in self.document.get("objects", []):
            if entry.get("name") == owner:
                return entry
        raise InputError(f"no object {owner!r} in this spec's [[objects]]")

    def _channel(self, name: str, *, create: bool, owner: str | None = None) -> Table | None:
        known = CHANNELS if owner is None else OBJECT_CHANNELS
        if name not in known:
            raise InputError(f"unknown channel {name!r}; expected one of {', '.join(known)}")
        table = self._owner_table(owner, create=create)
        if table is None or name not in table:
            if not create:
                return None
            table[name] = tomlkit.table()
        return table[name]

    def _existing_keys(self, channel: str, index: int, owner: str | None = None) -> Any:
        table = self._channel(channel, create=False, owner=owner)
        keys = None if table is None else table.get("keys")
        where = "path" if owner is None else f"objects {owner!r}"
        if keys is None:
            raise InputError(f"{where}.{channel} has no keys to edit")
        if not 0 <= int(index) < len(keys):
            raise InputError(f"{where}.{channel}.keys[{index}] does not exist: expected 0..{len(keys) - 1}")
        return keys

    @staticmethod
    def _insertion(n: int, index: int | None) -> int:
        index = n if index is None else int(index)
        if not 0 <= index <= n:
            raise InputError(f"key index {index} is out of range: expected 0..{n}")
        return index

    def _insert(self, owner: str | None, index: int, point: list[float], given: dict[str, Any]) -> None:
        """A new position key at ``index`` with a key in every synced channel (``given`` values, else an up
        point kept at its neighbour's offset, else the neighbour's value) and room in the times."""
        n = len(self.keys("position", owner=owner))
        neighbour = max(index - 1, 0)
        old_position = np.asarray(self.keys("position", owner=owner)[neighbour], dtype=np.float64)
        for name in self._synced_channels(n, owner):
            keys = self._channel(name, create=False, owner=owner)["keys"]
            if given.get(name) is not None:
                value: Any = given[name]
            elif name in ("up", "forward"):
                value = _point(point + (np.asarray(keys[neighbour].unwrap()) - old_position))
            elif isinstance(keys[neighbour], list):
                value = list(keys[neighbour].unwrap())
            else:
                value = _number(keys[neighbour])
            keys.insert(index, value)
        self._channel("position", create=False, owner=owner)["keys"].insert(index, point)
        self._insert_time(index, n, owner)

    def _lens_value(self, channel: str) -> float:
        """What a roll, fov or focus is while the spec does not key it."""
        shot = self.shot()
        if channel == "roll":
            return 0.0
        if channel == "fov":
            return float(shot.camera.fov)
        if isinstance(shot.camera.focus, float | int):
            return float(shot.camera.focus)
        poses = self.production().poses  # focused on the look-at point: its distance at the middle frame
        middle = len(poses) // 2
        return _number(np.linalg.norm(poses.look_at[middle] - poses.position[middle]))

    def _closed(self, owner: str | None) -> bool:
        """Whether the camera's path (owner None) or the object's is a loop, whose times end with the return."""
        return bool(self._owner_table(owner, create=False).get("closed", False))

    def _pass_times(self, owner: str | None, n: int) -> list[float]:
        """``n`` key times of a spec without them: where the camera passes its keys (and, closed, returns to
        the first), or for an object spread evenly over the shot."""
        if owner is None:
            times = key_pass_times(self.shot())
            if times is not None:
                return [_number(t) for t in times[:n]]
        duration = float(self.shot().output.duration)
        return [_number(t) for t in np.linspace(0.0, duration, n)]

    def _sync(self, owner: str | None = None) -> str:
        table = self._owner_table(owner, create=False)
        return "keys" if table is None else str(table.get("sync", "keys"))

    def _synced_channels(self, n: int, owner: str | None = None) -> list[str]:
        """Channels holding one key per position key, which follow every position key added or removed."""
        if self._sync(owner) != "keys":
            return []
        names = SYNCED if owner is None else OBJECT_CHANNELS[1:]
        return [name for name in names if len(self.keys(name, owner=owner)) == n and (n > 1 or name == "look_at")]

    def _keyed_view(self, n: int) -> None:
        """Make the view look-at keys, one per position key, from the view as it is now (target, look-ahead,
        or one held look-at key), so a new key can look where it likes and the others look where they did."""
        look = self.keys("look_at")
        if len(look) == n and (n > 1 or look):
            return
        shot = self.shot()
        if shot.path.view == "look_at" and len(look) == 1:
            points = [look[0]] * n
        elif shot.path.view == "target":
            points = [list(shot.path.target)] * n
        else:
            from flythrough.run.pipeline import world_at

            points = world_at(shot, key_pass_times(shot)[:n], rests=self.world.rests)[0].look_at.tolist()
        path = self.document["path"]
        for field in ("target", "look", "look_ahead"):
            path.pop(field, None)
        table = self._channel("look_at", create=True)
        table.setdefault("kind", "catmull-rom")
        keys = tomlkit.array()
        keys.extend([_point(p) for p in points])
        keys.multiline(True)
        table["keys"] = keys

    def _insert_time(self, index: int, n: int, owner: str | None) -> None:
        values = self.times(owner=owner)
        if values is None:
            return
        gap = values[1] - values[0] if len(values) > 1 else 1.0
        if index == 0:
            values = [0.0] + [t + gap for t in values]
        elif index < len(values):
            values.insert(index, (values[index - 1] + values[index]) / 2)
        else:
            values.append(values[-1] + (values[-1] - values[-2] if len(values) > 1 else 1.0))
        self._set_times(values, owner)

    def _delete_time(self, index: int, n: int, owner: str | None) -> None:
        values = self.times(owner=owner)
        if values is None:
            return
        if index == 0 and len(values) > 1:
            values = [t - values[1] for t in values[1:]]
        else:
            del values[index]
        self._set_times(values, owner)

    def _set_times(self, values: list[float], owner: str | None) -> None:
        """New key times; for the camera a duration or frame count given in [output] moves with the last time, an
        object's are stretched to end with the shot (as the spec asks)."""
        table = self._channel("position", create=False, owner=owner)
        if owner is not None and values[-1] > 0:  # an object's keys end with the shot: its times keep their pace
            values = [t * self._duration / values[-1] for t in values]
        times = tomlkit.array()
        times.extend([_number(t) for t in values])
        table["times"] = times
        if owner is not None:
            return
        output = self.document.get("output", {})
        if "frames" in output:
            fps = float(output.get("fps", 30.0))
            output["frames"] = max(1, round(values[-1] * fps))
            times[-1] = _number(output["frames"] / fps)
        else:
            self.document.setdefault("output", tomlkit.table())["duration"] = _number(values[-1])
        self._duration = float(times[-1])
        self._stretch_objects()

    def _stretch_objects(self) -> None:
        """Every object's key times stretched to end with the shot's new length (the spec asks them to)."""
        for entry in self.document.get("objects", []):
            name = entry.get("name")
            times = self.times(owner=name)
            if times is not None and times[-1] > 0 and times[-1] != self._duration:
                self._set_times(times, name)


def _relative(value: str, old: Path, new: Path) -> str:
    path = Path(value).expanduser()
    if path.is_absolute():
        return value
    return Path(os.path.relpath((old / path).resolve(), new)).as_posix()


def _rebased(data: dict[str, Any], old: Path, new: Path) -> dict[str, Any]:
    """Plain spec data with its relative paths (scene.mesh, output.dir) made relative to another folder."""
    data = {key: dict(value) if isinstance(value, dict) else value for key, value in data.items()}
    for section, field in (("scene", "mesh"), ("output", "dir")):
        if isinstance(data.get(section, {}).get(field), str):
            data[section][field] = _relative(data[section][field], old, new)
    return data


def _rebase_document(document: tomlkit.TOMLDocument, old: Path, new: Path) -> None:
    for section, field in (("scene", "mesh"), ("output", "dir")):
        table = document.get(section)
        if table is not None and isinstance(table.get(field), str):
            table[field] = _relative(str(table[field]), old, new)

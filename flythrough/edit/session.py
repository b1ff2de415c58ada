"""The spec being edited: key and option edits on the TOML document itself, validated by the spec's own rules.

:class:`EditSession` is what ``flythrough edit`` drives; it knows nothing of browsers, so every edit the editor
offers is testable here. The document is a tomlkit document, so a save keeps the user's comments, field order
and formatting; only the values edited change. Every pose it reports comes from :func:`~flythrough.animation.camera.
shot_poses` on the spec as it would be saved, so the editor shows exactly what ``render`` renders.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import tomlkit
from tomlkit.items import Table

from flythrough.animation.camera import Poses, key_pass_times, orbit_shot, shot_poses
from flythrough.curves import FAMILIES, family_options
from flythrough.errors import InputError, SceneError, SpecError
from flythrough.export.spec_text import shot_data, to_toml
from flythrough.safeio import write_atomic
from flythrough.spec import Shot, parse_spec

#: Channels that hold one key per position key when they are keyed (sync = "keys").
SYNCED = ("look_at", "up", "roll", "fov")
#: Channels the editor can move keys of.
CHANNELS = ("position", *SYNCED)
#: Significant digits kept of an edited coordinate (a dragged gizmo gives 17).
DIGITS = 7


def _number(value: float) -> float:
    return float(f"{float(value):.{DIGITS}g}")


def _point(value: Sequence[float] | np.ndarray) -> list[float]:
    point = np.asarray(value, dtype=np.float64).reshape(-1)
    if point.shape != (3,) or not np.isfinite(point).all():
        raise InputError(f"expected a point of 3 finite numbers [x, y, z], got {np.asarray(value).tolist()}")
    return [_number(v) for v in point]


class EditSession:
    """One spec under edit: a tomlkit document, the file it saves to, and whether it has unsaved edits.

    path : the spec file (for a session started from a mesh: the file Save will create)
    document : the tomlkit document (comments and order of the file it was read from)
    """

    def __init__(self, document: tomlkit.TOMLDocument, path: Path, *, existing: bool) -> None:
        self.document = document
        self.path = Path(path).resolve()
        self.modified = False
        self.saved = False
        self._existing = existing
        self._cache: tuple[str, Shot] | None = None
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
        text = to_toml(shot_data(shot, folder=target.parent), header=header)
        session = cls(tomlkit.parse(text), target, existing=False)
        session.modified = True  # nothing on disk yet
        return session

    # -- reading -----------------------------------------------------------------------------------------------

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
        """What stops the document from being saved now (empty when it is valid)."""
        try:
            shot_poses(self.shot())
        except SpecError as error:
            return error.problems
        except InputError as error:
            return [str(error)]
        return []

    def poses(self) -> Poses:
        """Every frame's pose, exactly as ``render`` would compute them from the saved spec."""
        return shot_poses(self.shot())

    def key_times(self) -> np.ndarray | None:
        """Seconds at which the camera passes each position key (None for approximating families)."""
        times = key_pass_times(self.shot())
        return None if times is None else times[: len(self.keys("position"))]

    def keys(self, channel: str) -> list[Any]:
        """The keys of a channel as plain values ([] when the channel is not given)."""
        table = self._channel(channel, create=False)
        return [] if table is None else list(table.unwrap().get("keys", []))

    # -- editing -----------------------------------------------------------------------------------------------

    def add_key(self, position: Sequence[float], look_at: Sequence[float] | None, index: int | None = None) -> int:
        """Insert a camera key (position and the point it looks at) before key ``index``, or append it.

        Every channel synced to the position gets a key there too (up and roll/fov copy their neighbour), key
        times make room (between neighbours, or one interval before the start or after the end), and a fixed
        target or look-ahead view becomes look-at keys so the new key's view is kept. Returns the new index.
        """
        point = _point(position)
        n = len(self.keys("position"))
        index = n if index is None else int(index)
        if not 0 <= index <= n:
            raise InputError(f"key index {index} is out of range: expected 0..{n}")
        neighbour = max(index - 1, 0)
        synced = self._synced_channels(n)
        if look_at is not None:
            self._keyed_view(n)
            synced = self._synced_channels(n)
        elif "look_at" in synced:
            raise InputError("this spec has look-at keys: give the point the new key looks at")
        old_position = np.asarray(self.keys("position")[neighbour], dtype=np.float64)
        for name in synced:
            table = self._channel(name, create=False)
            keys = table["keys"]
            if name == "look_at":
                value: Any = _point(look_at)
            elif name == "up":
                value = _point(point + (np.asarray(keys[neighbour].unwrap()) - old_position))
            else:
                value = _number(keys[neighbour])
            keys.insert(index, value)
        self._channel("position", create=False)["keys"].insert(index, point)
        self._insert_time(index, n)
        self.modified = True
        return index

    def move_key(self, channel: str, index: int, point: Sequence[float] | float) -> None:
        """Set key ``index`` of a channel: a point [x, y, z] (position, look_at, up) or a number (roll, fov)."""
        keys = self._existing_keys(channel, index)
        keys[index] = _number(point) if channel in ("roll", "fov") else _point(point)
        self.modified = True

    def delete_key(self, channel: str, index: int) -> None:
        """Remove key ``index`` of a channel; on ``"position"`` with sync = "keys" the whole camera key goes (its
        look-at, up, roll and fov keys and its time), so the spec stays valid."""
        keys = self._existing_keys(channel, index)
        if channel == "position":
            n = len(keys)
            for name in self._synced_channels(n):
                del self._channel(name, create=False)["keys"][index]
            self._delete_time(index, n)
        del keys[index]
        self.modified = True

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
        self.modified = True

    # -- saving ------------------------------------------------------------------------------------------------

    def save(self, path: str | Path | None = None, *, overwrite: bool = False) -> Path:
        """Validate, then write the spec (default: the file it was read from or is meant for).

        Nothing is written when the spec would not validate (SpecError with every problem, or the rig's error)
        or when ``path`` exists and is not the session's own existing file, unless ``overwrite``.
        """
        target = Path(path).resolve() if path is not None else self.path
        shot_poses(self.shot(target))
        own = target == self.path and (self._existing or self.saved)
        if target.exists() and not own and not overwrite:
            raise InputError(f"{target} exists; choose another file or confirm replacing it")
        document = self.document
        if target.parent != self.path.parent:
            document = tomlkit.parse(tomlkit.dumps(self.document))
            _rebase_document(document, self.path.parent, target.parent)
        target.parent.mkdir(parents=True, exist_ok=True)
        write_atomic(target, tomlkit.dumps(document), overwrite=own or overwrite)
        if target == self.path:
            self.modified = False
            self.saved = True
        return target

    # -- internals ---------------------------------------------------------------------------------------------

    def _channel(self, name: str, *, create: bool) -> Table | None:
        if name not in CHANNELS:
            raise InputError(f"unknown channel {name!r}; expected one of {', '.join(CHANNELS)}")
        path = self.document.get("path")
        if path is None or name not in path:
            if not create:
                return None
            path = self.document.setdefault("path", tomlkit.table())
            path[name] = tomlkit.table()
        return path[name]

    def _existing_keys(self, channel: str, index: int) -> Any:
        table = self._channel(channel, create=False)
        keys = None if table is None else table.get("keys")
        if keys is None:
            raise InputError(f"path.{channel} has no keys to edit")
        if not 0 <= int(index) < len(keys):
            raise InputError(f"path.{channel}.keys[{index}] does not exist: expected 0..{len(keys) - 1}")
        return keys

    def _sync(self) -> str:
        return str(self.data().get("path", {}).get("sync", "keys"))

    def _synced_channels(self, n: int) -> list[str]:
        """Channels holding one key per position key, which follow every position key added or removed."""
        if self._sync() != "keys":
            return []
        return [name for name in SYNCED if len(self.keys(name)) == n and (n > 1 or name == "look_at")]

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
            times = key_pass_times(shot)
            from flythrough.animation.camera import poses_at

            points = poses_at(shot, times[:n]).look_at.tolist()
        path = self.document["path"]
        for field in ("target", "look", "look_ahead"):
            path.pop(field, None)
        table = self._channel("look_at", create=True)
        table.setdefault("kind", "catmull-rom")
        keys = tomlkit.array()
        keys.extend([_point(p) for p in points])
        keys.multiline(True)
        table["keys"] = keys

    def _times(self) -> Any:
        table = self._channel("position", create=False)
        return table.get("times")

    def _insert_time(self, index: int, n: int) -> None:
        times = self._times()
        if times is None:
            return
        values = [float(t) for t in times]
        gap = values[1] - values[0] if len(values) > 1 else 1.0
        if index == 0:
            values = [0.0] + [t + gap for t in values]
        elif index < len(values):
            values.insert(index, (values[index - 1] + values[index]) / 2)
        else:
            values.append(values[-1] + (values[-1] - values[-2] if len(values) > 1 else 1.0))
        self._set_times(values)

    def _delete_time(self, index: int, n: int) -> None:
        times = self._times()
        if times is None:
            return
        values = [float(t) for t in times]
        if index == 0 and len(values) > 1:
            values = [t - values[1] for t in values[1:]]
        else:
            del values[index]
        self._set_times(values)

    def _set_times(self, values: list[float]) -> None:
        """New key times; a duration or frame count given in [output] moves with the last time."""
        times = self._times()
        times.clear()
        times.extend([_number(t) for t in values])
        output = self.document.get("output", {})
        if "duration" in output:
            output["duration"] = _number(values[-1])
        elif "frames" in output:
            fps = float(output.get("fps", 30.0))
            output["frames"] = max(1, round(values[-1] * fps))
            times[-1] = _number(output["frames"] / fps)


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

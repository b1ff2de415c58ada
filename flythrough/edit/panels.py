"""The editor's number panels: the selected key's every channel and time, and the shot's length, rate, size and
curve. Each field edits through one :class:`~flythrough.edit.session.EditSession` verb; :meth:`KeyPanel.show`
writes the session's values back without the writes counting as edits.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from flythrough.curves import FAMILIES, family_options
from flythrough.edit.session import EditSession
from flythrough.timing.motion import CSS_PRESETS, FORMULAS

#: Timings the dropdown offers (any other, e.g. distance-time keys, stays as the spec gives it).
TIMINGS = ("constant", *(name for name in FORMULAS if name != "linear"), *CSS_PRESETS)
#: The camera key's number fields: channel -> label.
CAMERA_FIELDS = {"position": "position", "look_at": "look at", "up": "up point", "roll": "roll (deg)",
                 "fov": "fov (deg)", "focus": "focus distance"}
#: A curve family's options the shot panel edits as numbers, with their range.
FAMILY_NUMBERS = {"tension": (-1.0, 1.0), "bias": (-1.0, 1.0), "continuity": (-1.0, 1.0), "alpha": (0.0, 1.0)}

#: The editor's edit: ``edit(change, source=handle)`` runs ``change`` on the session and redraws; ``source`` is
#: the field the value came from.
Edit = Callable[..., None]


class Quiet:
    """The editor's writes to GUI handles, which are not edits: viser calls a handle's callbacks on a server
    write too (with no client), and :meth:`guard` lets only a browser's updates through.

    typing : the field whose edit is being applied; it is not written back, as the browser may already hold
    the next keystroke of a number being typed (a write of the value being applied would take it away)."""

    def __init__(self) -> None:
        self.typing: Any = None

    def set(self, handle: Any, value: Any) -> None:
        if handle is not self.typing:
            handle.value = value

    @staticmethod
    def guard(action: Callable[[Any], None]) -> Callable[[Any], None]:
        return lambda event: None if event.client is None else action(event)


class KeyPanel:
    """Numbers of the selected key of the camera or of an object; ``selection()`` gives (owner, index)."""

    def __init__(self, gui: Any, session: EditSession, edit: Edit, selection: Callable[[], tuple[str | None, int]],
                 quiet: Quiet) -> None:
        self.session, self.edit, self.selection, self.quiet = session, edit, selection, quiet
        self.time = gui.add_number("time (s)", initial_value=0.0, step=0.01, hint="when the camera passes this key")
        self.interval = gui.add_markdown("")
        self.fields: dict[str, Any] = {}
        for channel, label in CAMERA_FIELDS.items():
            if channel in ("position", "look_at", "up"):
                handle = gui.add_vector3(label, initial_value=(0.0, 0.0, 0.0), step=0.01)
            else:
                handle = gui.add_number(label, initial_value=0.0, step=0.1)
            handle.on_update(quiet.guard(lambda event, c=channel: self._set(c)))
            self.fields[channel] = handle
        self.time.on_update(quiet.guard(lambda event: self._time()))

    def _set(self, channel: str) -> None:
        owner, index = self.selection()
        value = self.fields[channel].value
        source = self.fields[channel]
        if owner is None:
            self.edit(lambda: self.session.set_value(channel, index, value), source=source)
        else:
            self.edit(lambda: self.session.move_key(channel, index, value, owner=owner), source=source)

    def _time(self) -> None:
        owner, index = self.selection()
        seconds = float(self.time.value)
        self.edit(lambda: self.session.set_time(index, seconds, owner=owner), source=self.time)

    def show(self, key_times: list[float] | None) -> None:
        """Fill the fields with the selected key's values (a channel the key does not have: its field hidden)."""
        owner, index = self.selection()
        times = self.session.times(owner=owner) or key_times
        self.time.visible = times is not None and index < len(times)
        if self.time.visible:
            self.quiet.set(self.time, round(float(times[index]), 6))
        self.interval.content = interval_text(self.session.data(), owner, index, times)
        for channel, handle in self.fields.items():
            keys = self._keys(channel, owner)
            value = keys[index] if index < len(keys) else keys[0] if len(keys) == 1 else None
            if value is None and owner is None and channel in ("roll", "fov", "focus"):
                value = self.session._lens_value(channel)  # shown as it is, keyed on the first edit
            handle.visible = value is not None
            if value is not None:
                self.quiet.set(handle, tuple(float(v) for v in value) if isinstance(value, list) else float(value))

    def _keys(self, channel: str, owner: str | None) -> list[Any]:
        if owner is not None and channel not in ("position", "up"):
            return []
        return self.session.keys(channel, owner=owner)


def interval_text(data: dict[str, Any], owner: str | None, index: int, times: list[float] | None) -> str:
    """The interval after key ``index``: its length and how it is eased. The spec has one timing that eases
    every key-to-key interval alike (with key times), so the Shot panel's timing is where it is changed."""
    if owner is None:
        timing = data.get("path", {}).get("timing", "constant")
    else:
        timing = next((o.get("timing") for o in data.get("objects", []) if o.get("name") == owner), None) or "constant"
    if not isinstance(timing, str):
        eased = "eased by distance-time keys"
    else:
        eased = "constant speed" if timing == "constant" else f"eased `{timing}`"
    if times is None:
        return f"over the shot: {eased}"
    if index + 1 >= len(times):
        return "after this key: the end of the shot"
    return f"to key {index + 1}: {times[index + 1] - times[index]:.3g} s, {eased} (the shot's timing)"


class ShotPanel:
    """The shot's duration, frame rate, size, curve family (with its numeric options), timing and loop."""

    def __init__(self, gui: Any, session: EditSession, edit: Edit, quiet: Quiet) -> None:
        self.session, self.edit, self.quiet = session, edit, quiet
        self.duration = gui.add_number("duration (s)", initial_value=1.0, min=0.01, step=0.1)
        self.fps = gui.add_number("fps", initial_value=30.0, min=1.0, max=240.0, step=1.0)
        self.size = gui.add_vector2("resolution", initial_value=(1280, 720), min=(16, 16), max=(8192, 8192), step=1)
        self.family = gui.add_dropdown("curve family", options=FAMILIES, initial_value=FAMILIES[0])
        self.options = {name: gui.add_number(name, initial_value=0.0, min=low, max=high, step=0.05)
                        for name, (low, high) in FAMILY_NUMBERS.items()}
        self.timings = {name: name for name in TIMINGS}
        self.timing = gui.add_dropdown("timing", options=tuple(self.timings), initial_value="constant")
        self.closed = gui.add_checkbox("closed", initial_value=False)
        self._on(self.duration, lambda value: session.set_duration(float(value)))
        self._on(self.fps, lambda value: session.set_option("output.fps", float(value)))
        self._on(self.size, self._size)
        self._on(self.family, lambda value: session.set_option("path.position.kind", value))
        for name, handle in self.options.items():
            self._on(handle, lambda value, n=name: session.set_option(f"path.position.{n}", float(value)))
        self._on(self.timing, lambda value: session.set_option("path.timing", self.timings[value]))
        self._on(self.closed, lambda value: session.set_option("path.closed", bool(value)))

    def _on(self, handle: Any, change: Callable[[Any], object]) -> None:
        """A field's updates as edits: ``change(value)`` with the field's value when the update came."""
        handle.on_update(self.quiet.guard(lambda event: self.edit(lambda v=handle.value: change(v), source=handle)))

    def _size(self, value: tuple[int, int]) -> None:
        width, height = (int(v) for v in value)
        self.session.set_option("output.width", width)
        self.session.set_option("output.height", height)

    def show(self) -> None:
        """Fill the fields from the shot as it stands."""
        shot = self.session.shot()
        data = self.session.data().get("path", {})
        quiet = self.quiet
        quiet.set(self.duration, float(shot.output.duration))
        quiet.set(self.fps, float(shot.output.fps))
        quiet.set(self.size, (int(shot.output.width), int(shot.output.height)))
        quiet.set(self.family, shot.path.position.kind)
        known = family_options(shot.path.position.kind)
        for name, handle in self.options.items():
            value = shot.path.position.options.get(name, known.get(name))
            handle.visible = name in known and isinstance(value, int | float)  # per-key lists stay in the file
            if handle.visible:
                quiet.set(handle, float(value))
        timing = data.get("timing", "constant")
        self.timings.setdefault(str(timing), timing)
        if tuple(self.timing.options) != tuple(self.timings):
            self.timing.options = tuple(self.timings)
        quiet.set(self.timing, str(timing))
        quiet.set(self.closed, bool(shot.path.closed))

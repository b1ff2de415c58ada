"""Stops (Ctrl-C, SIGTERM) recorded as well as raised.

trimesh wraps its optional imports and some of its loading in ``except BaseException``: the KeyboardInterrupt a
stop raises there is swallowed, and the command would run on to exit 0, or fail later on a module that is
missing. So the handler records the signal before it raises; :func:`check` raises it again once control is back
in flythrough (after a scene is loaded, before each frame), and the command line reports a recorded stop
whatever happened after it.
"""

from __future__ import annotations

import signal

_received: list[int] = []


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where the main thread is, so it unwinds exactly like Ctrl-C."""


def stop(signum: int) -> KeyboardInterrupt:
    """The exception a stop by ``signum`` unwinds with."""
    return Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()


def handle(signum: int, frame: object) -> None:
    """A command's handler of SIGINT and SIGTERM: record the signal, then raise its exception."""
    _received.append(signum)
    raise stop(signum)


def received() -> int | None:
    """The first stop signal recorded since :func:`clear`, if any."""
    return _received[0] if _received else None


def clear() -> None:
    """Forget the stops recorded (a command that ended, in a process that goes on)."""
    _received.clear()


def check() -> None:
    """Raise a stop that arrived while a library had control and swallowed its exception."""
    if _received:
        raise stop(_received[0])

"""One exception family for the whole package.

The CLI maps :class:`InputError` (the user's input is at fault) to exit status 2 and every other
:class:`FlythroughError` (something failed while working) to exit status 1. Input errors are also
``ValueError`` so library callers can catch them the standard way.
"""

from __future__ import annotations

from collections.abc import Sequence
from difflib import get_close_matches

#: The most characters of a value an error message quotes (a 50 MB string is cut, not printed).
QUOTE_LIMIT = 200


def quoted(value: object, limit: int = QUOTE_LIMIT) -> str:
    """``repr(value)`` cut to about ``limit`` characters, saying how long it was when cut."""
    text = repr(value)
    if len(text) <= limit:
        return text
    size = len(value) if isinstance(value, str | bytes | list | tuple | dict) else len(text)
    return f"{text[: limit - 20]}... ({size} long)"


def closest(value: str, known: Sequence[str]) -> str | None:
    """The known name nearest to ``value`` (a typo's likely meaning), or None; every layer words its
    "did you mean" with it."""
    hint = get_close_matches(value[:100], known, n=1)
    return hint[0] if hint else None


class FlythroughError(Exception):
    """Base of every error flythrough raises on purpose."""


class InputError(FlythroughError, ValueError):
    """The input (points, options, spec, files) is wrong; the message says what was expected."""


class CurveError(InputError):
    """Bad points or options for a curve family."""


class TimingError(InputError):
    """Bad motion curve, timing keys or key times."""


class CameraError(InputError):
    """A camera rig that cannot give a valid pose (e.g. look-at point on the camera)."""


class SpecError(InputError):
    """A spec file that does not validate; carries every problem found, each with its field path."""

    def __init__(self, path: object, problems: list[str]) -> None:
        self.path = path
        self.problems = list(problems)
        lines = "\n".join(f"  - {p}" for p in self.problems)
        super().__init__(f"{path}: {len(self.problems)} problem(s) in the spec:\n{lines}")


class SceneError(InputError):
    """A scene that cannot be loaded: missing, unreadable or empty mesh file, unknown built-in."""


class RenderError(FlythroughError):
    """Rendering failed while working: no OpenGL platform, unwritable output, disk full."""


class VideoError(FlythroughError):
    """Encoding a video or contact sheet failed."""


class WriteError(RenderError, VideoError):
    """An output file could not be written (disk full, no permission); a failure of rendering and of encoding."""


class SceneWarning(UserWarning):
    """A scene that loads but will not look as its file says: a texture dropped, faces with NaN vertices."""

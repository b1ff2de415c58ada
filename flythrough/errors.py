"""One exception family for the whole package.

The CLI maps :class:`InputError` (the user's input is at fault) to exit status 2 and every other
:class:`FlythroughError` (something failed while working) to exit status 1. Input errors are also
``ValueError`` so library callers can catch them the standard way.
"""

from __future__ import annotations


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

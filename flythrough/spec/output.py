"""The ``[output]`` section: the frames' size, rate, count, folder and file names.

Only what the section says on its own is checked here; the duration a shot takes from its key times and the
default folder next to the spec are filled in by :class:`flythrough.spec.shot.Shot`, which sees the whole file.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import Field, ValidationInfo, field_validator, model_validator

from flythrough.limits import MAX_FRAMES
from flythrough.pattern import DEFAULT_PATTERN, check_pattern
from flythrough.spec.fields import Number, StrictModel, resolve_path


class Output(StrictModel):
    """The frames: size, rate, count and where they go. After loading, frames and duration are both set."""

    width: int = Field(1280, ge=1, le=16384)
    """Frame width in pixels (`render --size WxH` or `--scale F` makes a quick look beside it)."""
    height: int = Field(720, ge=1, le=16384)
    """Frame height in pixels."""
    fps: Number = Field(30.0, gt=0.0, le=1000.0)
    """Frames per second."""
    duration: Number | None = Field(None, gt=0.0)
    """Seconds (or frames, not both); default: the last position key time, else 8 s."""
    frames: int | None = Field(None, ge=1, le=MAX_FRAMES)
    """The frame count N instead of duration; the duration is then N / fps."""
    dir: Path | None = None
    """Where the frames go, relative to the spec; default "renders/<spec name>"."""
    pattern: str = DEFAULT_PATTERN
    """Frame file names: str.format with index (and nothing else)."""
    last_frame: Literal["end", "before-end"] | None = None
    """Where the frames sit in the shot: "end" (frame k at k / (N - 1) of the duration, the last shows the end: an
    open path's default) or "before-end" (k / N: a loop's default, and nerfstudio's viewer's for every path)."""

    @field_validator("dir", mode="before")
    @classmethod
    def _output_dir(cls, value: object, info: ValidationInfo) -> object:
        return resolve_path(value, info, "folder")

    @field_validator("pattern")
    @classmethod
    def _frame_pattern(cls, value: str) -> str:
        return check_pattern(value)  # an InputError is a ValueError: reported under output.pattern

    @model_validator(mode="after")
    def _duration_or_frames(self) -> Output:
        if self.duration is not None and self.frames is not None:
            raise ValueError("give duration (seconds) or frames (a count), not both")
        return self

"""flythrough's own frames of the shot under edit: one frame as an RGB array, or a draft video of the whole shot.

Both go through the render driver (:func:`~flythrough.run.driver.render_frames`) on the session's production,
exactly as ``render`` would film the spec as it stands, lens, motion blur and look included; the frames are
written to a temporary directory (the driver owns its output directory) and only the video lands in the spec's
output directory, as ``draft.mp4``.
"""

from __future__ import annotations

import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np

from flythrough.errors import InputError
from flythrough.run.pipeline import Production
from flythrough.spec import Shot

#: Name of the draft video in the spec's output directory.
DRAFT_VIDEO = "draft.mp4"
#: Frames a draft video renders between two progress reports (at most).
_BATCH = 12


class SceneCache:
    """The renderer's scene of a spec (:func:`~flythrough.run.targets.spec_scene`, as ``render`` loads it), loaded
    once per [scene] section, set of objects and [look]."""

    def __init__(self) -> None:
        self._key: str | None = None
        self._scene: object = None

    def scene(self, shot: Shot) -> object:
        from flythrough.run.targets import Sampling, spec_scene

        look = None if shot.look is None else shot.look.model_dump()
        key = repr((shot.scene.model_dump(), [item.model_dump() for item in shot.objects], look))
        if key != self._key:
            self._scene = spec_scene(shot, Sampling(), Path(shot.output.dir))
            self._key = key
        return self._scene


def _render(scene: object, production: Production, out_dir: Path, frames: range) -> None:
    from flythrough.run.driver import RenderOptions, render_frames

    render_frames(scene, production, RenderOptions(out_dir=out_dir, frames=frames, quiet=True))


def render_frame(scene: object, production: Production, index: int) -> np.ndarray:
    """(H, W, 3) uint8: frame ``index`` of ``production`` as ``render`` writes it."""
    from PIL import Image

    if not 0 <= int(index) < len(production):
        raise InputError(f"frame {index} does not exist: the shot has frames 0..{len(production) - 1}")
    with tempfile.TemporaryDirectory(prefix="flythrough-frame-") as folder:
        _render(scene, production, Path(folder), range(int(index), int(index) + 1))
        with Image.open(Path(folder) / production.pattern.format(index=int(index))) as image:
            return np.asarray(image.convert("RGB"))


def draft_video(scene: object, production: Production, output: Path, *,
                progress: Callable[[int, int], None] | None = None) -> Path:
    """Render every frame of ``production`` and encode them as ``output`` (an mp4, replaced if there);
    ``progress(done, total)`` is called after each batch of frames."""
    from flythrough.output.video import encode_video

    total = len(production)
    with tempfile.TemporaryDirectory(prefix="flythrough-draft-") as folder:
        for start in range(0, total, _BATCH):
            _render(scene, production, Path(folder), range(start, min(start + _BATCH, total)))
            if progress is not None:
                progress(min(start + _BATCH, total), total)
        output.parent.mkdir(parents=True, exist_ok=True)
        return encode_video(folder, output, fps=production.fps, overwrite=True)

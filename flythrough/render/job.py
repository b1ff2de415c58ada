"""What an executor is: frame indices in, encoded frames out; the driver alone writes them.

The render driver (:func:`flythrough.run.driver.render_frames`) owns the output directory through
:class:`~flythrough.output.directory.RenderSession`; an executor (local now; claim-based or Ray later) only renders the
frames of a :class:`RenderJob` it is given and yields each one's file bytes. It never opens the output
directory, so however it is distributed it cannot write outside it or skip the safe-write path.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from flythrough.animation.exposure import Exposure
from flythrough.animation.lens import PINHOLE, Lens
from flythrough.scene.scene import Scene

#: One rendered frame: its index and the bytes of each of its files, ``{"color": png, "depth": npy|png}``.
EncodedFrame = tuple[int, dict[str, bytes]]


@dataclass(frozen=True)
class RenderJob:
    """Everything needed to render any frame of one shot (plain values, so it can be shipped to a worker).

    poses : (N, 4, 4) camera-to-world; fov, near, far : (N,) per frame (degrees, scene units).
    width, height : output pixels; ssaa : supersampling factor; msaa : GPU samples (0: off).
    depth : the manifest's depth layout (``format``, ``pattern``, ``scale``) or None.
    exposure : the K samples of every frame the accumulator averages (its ssaa is ``ssaa``), with the animated
    objects' poses at every sample (:attr:`~flythrough.animation.exposure.Exposure.objects`).
    lens : the projection (:class:`~flythrough.animation.lens.Lens`); ortho_height : (N,) an orthographic camera's
    frame height per frame, scene units (its samples' are the exposure's).
    """

    scene: Scene
    poses: np.ndarray
    fov: np.ndarray
    near: np.ndarray
    far: np.ndarray
    width: int
    height: int
    ssaa: int = 1
    msaa: int = 4
    alpha: bool = False
    depth: dict | None = None
    platform: str | None = None
    workers: int = 1
    exposure: Exposure | None = None
    lens: Lens = PINHOLE
    ortho_height: np.ndarray | None = None


class Executor(Protocol):
    """Renders frames of a job; yields them in any order, each exactly once, as they are done."""

    def check(self, job: RenderJob) -> None:
        """Raise (InputError, RenderError) before any file is written when the job cannot run: e.g. frames
        larger than the GL frame buffer of the machines that would render them."""
        ...

    def frames(self, job: RenderJob, indices: Sequence[int]) -> Iterator[EncodedFrame]:
        """The encoded frames of ``indices``; raises RenderError when a frame cannot be rendered."""
        ...

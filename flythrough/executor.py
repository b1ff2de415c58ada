"""What an executor is: frame indices in, encoded frames out; the driver alone writes them.

The render driver (:func:`flythrough.render.render_frames`) owns the output directory through
:class:`~flythrough.outdir.RenderSession`; an executor (local now; claim-based or Ray later) only renders the
frames of a :class:`RenderJob` it is given and yields each one's file bytes. It never opens the output
directory, so however it is distributed it cannot write outside it or skip the safe-write path.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from flythrough.scene import Scene

#: One rendered frame: its index and the bytes of each of its files, ``{"color": png, "depth": npy|png}``.
EncodedFrame = tuple[int, dict[str, bytes]]


@dataclass(frozen=True)
class RenderJob:
    """Everything needed to render any frame of one shot (plain values, so it can be shipped to a worker).

    poses : (N, 4, 4) camera-to-world; fov, near, far : (N,) per frame (degrees, scene units).
    width, height : output pixels; ssaa : supersampling factor; msaa : GPU samples (0: off).
    depth : the manifest's depth layout (``format``, ``pattern``, ``scale``) or None.
    objects : the animated objects' world transforms (N, 4, 4) by name; an executor sets frame i's before
    drawing it (:meth:`~flythrough.scene.Scene.set_objects`).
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
    objects: Mapping[str, np.ndarray] = field(default_factory=dict)

    def place(self, index: int) -> None:
        """Put the scene's objects and camera where frame ``index`` has them."""
        self.scene.set_objects({name: transform[index] for name, transform in self.objects.items()})
        self.scene.set_camera(self.poses[index], fov=self.fov[index], near=self.near[index], far=self.far[index],
                              aspect=self.width / self.height)


class Executor(Protocol):
    """Renders frames of a job; yields them in any order, each exactly once, as they are done."""

    def check(self, job: RenderJob) -> None:
        """Raise (InputError, RenderError) before any file is written when the job cannot run: e.g. frames
        larger than the GL frame buffer of the machines that would render them."""
        ...

    def frames(self, job: RenderJob, indices: Sequence[int]) -> Iterator[EncodedFrame]:
        """The encoded frames of ``indices``; raises RenderError when a frame cannot be rendered."""
        ...

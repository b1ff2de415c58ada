"""The local executor's overlapped pipeline (render on this thread, encode on workers) gives the bytes of the plain
sequential loop: render a frame, encode it, next frame, in one GL context."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from render_helpers import needs_gl, orbit

from flythrough.render.frame import encode_frame, offscreen, prepare_scene, render_frame
from flythrough.render.job import RenderJob
from flythrough.run.local import LocalExecutor

pytestmark = needs_gl
COUNT = 7


@pytest.fixture(scope="module")
def job() -> RenderJob:
    from flythrough.animation.exposure import still_exposure
    from flythrough.scene.scene import load_scene

    scene = load_scene(None, "gallery")
    poses = orbit(COUNT, scene.bounds.mean(axis=0), 1.2 * float(np.ptp(scene.bounds, axis=0).max()), 1.0)
    fov = np.full(COUNT, 50.0)
    return RenderJob(scene=scene, poses=poses, fov=fov, near=np.full(COUNT, 0.05), far=np.full(COUNT, 100.0),
                     width=96, height=64, exposure=still_exposure(poses, fov, ssaa=1),
                     depth={"format": "png", "scale": 100.0 / 65535})


def _sequential(job: RenderJob, indices: list[int]) -> dict[int, dict[str, bytes]]:
    prepare_scene(job)
    with offscreen(job) as gl:
        return {index: encode_frame(render_frame(job, gl, index), job) for index in indices}


@pytest.mark.parametrize("workers", [1, 2])
def test_overlapped_frames_are_the_sequential_loops_bytes(job, workers):
    indices = [3, 0, 6, 1, 5, 2, 4]  # any order, as frame claims hand them out
    expected = _sequential(job, indices)
    got = list(LocalExecutor().frames(dataclasses.replace(job, workers=workers), iter(indices)))
    assert [index for index, _ in got] == indices  # in the order asked, each once
    for index, files in got:
        assert set(files) == {"color", "depth"}
        assert files == expected[index], f"frame {index} differs from the sequential loop's"
    assert len({files["color"] for _, files in got}) == COUNT  # the frames differ from one another

"""The local executor: one offscreen context in this process, PNG encoding overlapped on worker threads."""

from __future__ import annotations

import collections
import sys
from collections.abc import Iterable, Iterator, Sized
from concurrent.futures import Future, ThreadPoolExecutor

from flythrough import stops
from flythrough.gl.framebuffer import check_frame_buffer
from flythrough.render.frame import encode_frame, offscreen, prepare_scene, render_frame
from flythrough.render.job import EncodedFrame, RenderJob


def progress_bar(total: int | None, *, quiet: bool) -> object:
    """The render progress bar on stderr (only on a terminal)."""
    from tqdm import tqdm

    return tqdm(
        total=total, unit="frame", desc="render", disable=quiet or not sys.stderr.isatty(), dynamic_ncols=True
    )


class LocalExecutor:
    """Renders on one offscreen context in this process; encodes on worker threads (OpenCV's PNG encoder
    releases the GIL), so the GL draw and read-back of one frame overlap the encoding of the ones before.

    The queue between them is bounded: at most ``2 * workers`` rendered frames wait or encode while the next
    renders, so memory stays flat at ``(2 * workers + 1) * width * height * (3 + 4 with depth)`` bytes of
    frames, 8.3 MB at 1280x720 with one worker. The driver writes each frame as it is yielded (an atomic
    file and a log line, well under a millisecond for a 100 kB PNG), in the order asked.

    ``indices`` may be any iterable, consumed lazily (frame claims hand out the next frame only when asked).
    """

    def __init__(self, *, quiet: bool = True) -> None:
        self.quiet = quiet

    def check(self, job: RenderJob) -> None:
        check_frame_buffer(job.width, job.height, msaa=job.msaa, platform=job.platform)

    def frames(self, job: RenderJob, indices: Iterable[int]) -> Iterator[EncodedFrame]:
        total = len(indices) if isinstance(indices, Sized) else None
        if total == 0:
            return
        prepare_scene(job)
        pending: collections.deque[tuple[int, Future]] = collections.deque()
        with (
            offscreen(job) as gl,
            ThreadPoolExecutor(max_workers=job.workers, thread_name_prefix="flythrough-encoder") as pool,
            progress_bar(total, quiet=self.quiet) as bar,
        ):
            try:
                for index in indices:
                    stops.check()  # a stop a library swallowed ends the render here
                    pending.append((index, pool.submit(encode_frame, render_frame(job, gl, index), job)))
                    bar.update()
                    while len(pending) > 2 * job.workers:
                        index, future = pending.popleft()
                        yield index, future.result()
                while pending:
                    index, future = pending.popleft()
                    yield index, future.result()
            finally:
                for _, future in pending:
                    future.cancel()

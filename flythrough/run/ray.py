"""``render --executor ray``: frames rendered by Ray actors, written by this process alone.

Each actor is one process with one offscreen GL context and the scene, shipped to it once through Ray's
object store (the loaded scene pickles whole, so no shared file system is needed). The driver hands frames
out one at a time from a queue (a fast actor takes more frames), gets back the encoded files with their
sha256, checks them and writes them through the same atomic writer and progress log as a local render, so
the output is byte-identical to one and a killed driver resumes like any render.

Faults: an actor that dies (killed, out of memory, node lost) is restarted by Ray (``max_restarts``) and its
frame goes back into the queue; a frame that fails ``tries`` times (raising, or killing its actor) is given
up, reported by index, and the run goes on with every other frame. Ray is an optional dependency
(``pip install 'flythrough[ray]'``), imported only here.
"""

from __future__ import annotations

import collections
import hashlib
import os
import signal
import sys
import time
from collections.abc import Iterable, Iterator, Sized
from dataclasses import dataclass
from types import ModuleType
from typing import TYPE_CHECKING

from flythrough.errors import InputError, RenderError

if TYPE_CHECKING:
    from flythrough.render.job import EncodedFrame, RenderJob

INSTALL_HINT = "pip install 'flythrough[ray]'"


@dataclass(frozen=True)
class RayOptions:
    """How to run on Ray.

    address : "auto" joins the cluster Ray finds (``RAY_ADDRESS``, a running ``ray start``) or, when there is
    none, starts a local instance with this machine's cores and stops it at the end; "ray://HOST:10001" or
    "HOST:6379" joins that cluster. workers : actors (None: one per CPU Ray offers, at most one per frame).
    gpus_per_worker : GPUs each actor reserves (its EGL device is the GPU Ray assigns). max_restarts : restarts
    of a dead actor; tries : attempts per frame before it is reported as failed.
    """

    address: str = "auto"
    workers: int | None = None
    gpus_per_worker: float = 0.0
    max_restarts: int = 3
    tries: int = 3

    def __post_init__(self) -> None:
        if self.workers is not None and self.workers < 1:
            raise InputError(f"--workers {self.workers}: expected a positive number of Ray actors")
        if not self.gpus_per_worker >= 0:
            raise InputError(f"--gpus-per-worker {self.gpus_per_worker}: expected a number >= 0")
        if self.tries < 1 or self.max_restarts < 0:
            raise InputError(f"tries={self.tries}, max_restarts={self.max_restarts}: expected tries >= 1, "
                             "max_restarts >= 0")


def import_ray() -> ModuleType:
    """The ray module, or an InputError that says how to install it."""
    try:
        import ray
    except ImportError:
        raise InputError(f"--executor ray needs Ray, which is not installed: {INSTALL_HINT}") from None
    return ray


class FrameActor:
    """One Ray actor: a GL context and the job's scene, rendering and encoding the frames it is handed.

    A subclass films another kind of job (the dataset's passes, :class:`flythrough.run.dataset.PassActor`)
    by overriding :meth:`_setup` and :meth:`_encode`."""

    def __init__(self, job_box: list) -> None:
        import ray

        from flythrough.gl.platform import egl_device_for_gpu, load_pyrender

        gpus = ray.get_gpu_ids()
        if gpus:  # EGL ignores CUDA_VISIBLE_DEVICES: choose the device of the GPU Ray assigned
            os.environ["EGL_DEVICE_ID"] = str(egl_device_for_gpu(int(gpus[0])))
        load_pyrender(None)  # before the job unpickles: pyrender binds its GL platform on import
        self._job = ray.get(job_box[0])
        self._setup(self._job)

    def _setup(self, job: RenderJob) -> None:
        """Open the GL context and prepare the scene, once per actor."""
        from flythrough.render.frame import offscreen, prepare_scene

        self._gl = offscreen(job).__enter__()
        prepare_scene(job)

    def _encode(self, index: int) -> dict[str, bytes]:
        """The files of frame ``index``, encoded."""
        from flythrough.render.frame import encode_frame, render_frame

        return encode_frame(render_frame(self._job, self._gl, index), self._job)

    def pid(self) -> int:
        """This actor's process id (tests kill it to check recovery)."""
        return os.getpid()

    def render(self, index: int) -> tuple[int, dict[str, bytes], dict[str, str]]:
        """Frame `index` encoded: (index, {kind: bytes}, {kind: sha256})."""
        files = self._encode(index)
        return index, files, {kind: hashlib.sha256(data).hexdigest() for kind, data in files.items()}


def _connect(ray: ModuleType, address: str) -> bool:
    """Join the cluster at `address` or start a local instance; True when this call started Ray.

    Ray's core worker installs its own SIGTERM handler in the driver, which kills the process on the spot;
    flythrough's (stop like Ctrl-C: frames written so far kept, Ray shut down, exit 143) is put back.
    """
    if ray.is_initialized():
        return False
    handlers = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    quiet = {"include_dashboard": False, "log_to_driver": False, "configure_logging": False}
    try:
        if address != "auto":
            ray.init(address=address, **quiet)
            return False
        try:
            ray.init(address="auto", **quiet)
            return False
        except ConnectionError:  # no cluster running: start one on this machine
            ray.init(num_cpus=os.cpu_count() or 1, **quiet)
            return True
    finally:
        for sig, handler in handlers.items():
            if handler is not None:
                signal.signal(sig, handler)


class RayExecutor:
    """An :class:`~flythrough.render.job.Executor` on Ray actors (see the module docstring)."""

    def __init__(self, options: RayOptions, *, quiet: bool = True, actor: type = FrameActor) -> None:
        """actor : the actor class (a :class:`FrameActor` or a subclass of it)."""
        self.options, self.quiet, self.actor = options, quiet, actor

    def check(self, job: RenderJob) -> None:
        """Nothing to check here: the frame buffer limit is the workers' (each actor's context says so)."""

    def frames(self, job: RenderJob, indices: Iterable[int]) -> Iterator[EncodedFrame]:
        from flythrough.run.local import progress_bar

        ray = import_ray()
        total = len(indices) if isinstance(indices, Sized) else None
        if total == 0:
            return
        started = _connect(ray, self.options.address)
        try:
            job_ref = ray.put(job)
            count = self.options.workers or max(1, int(ray.cluster_resources().get("CPU", 1)))
            actor_class = ray.remote(
                num_cpus=1, num_gpus=self.options.gpus_per_worker, max_restarts=self.options.max_restarts,
                max_task_retries=0,
            )(self.actor)
            actors = [actor_class.remote([job_ref]) for _ in range(count if total is None else min(count, total))]
            driver = _Driver(ray, actors, indices, tries=self.options.tries)
            with progress_bar(total, quiet=self.quiet) as bar:
                for frame in driver.results():
                    yield frame
                    bar.update()
            if driver.failed:
                shown = ", ".join(str(i) for i in sorted(driver.failed)[:20]) + (" ..." if len(driver.failed) > 20
                                                                                 else "")
                raise RenderError(f"{len(driver.failed)} frame(s) failed on {self.options.tries} tries each: {shown}"
                                  f"; every other frame is written, a rerun renders only what is missing")
        finally:
            if started:
                ray.shutdown()


class _Driver:
    """The queue of frames and the actors' in-flight calls: one frame per actor at a time, so a dead actor's
    frame is known exactly and only that frame's tries are counted. New frames are drawn from `indices`
    lazily, as actors fall idle; retried frames go first."""

    def __init__(self, ray: ModuleType, actors: list, indices: Iterable[int], *, tries: int) -> None:
        self.ray, self.tries = ray, tries
        self.fresh = iter(indices)
        self.retry: collections.deque[int] = collections.deque()
        self.idle = list(actors)
        self.in_flight: dict[object, tuple[object, int]] = {}
        self.recovering: dict[object, object] = {}
        self.attempts: collections.Counter[int] = collections.Counter()
        self.failed: dict[int, str] = {}

    def _next(self) -> int | None:
        if self.retry:
            return self.retry.popleft()
        return next(self.fresh, None)

    def results(self) -> Iterator[EncodedFrame]:
        """Yield (index, files) of each frame as it arrives, until every frame is done or given up."""
        errors = self.ray.exceptions
        while True:
            while self.idle:
                index = self._next()
                if index is None:
                    break
                actor = self.idle.pop()
                self.in_flight[actor.render.remote(index)] = (actor, index)
            if not self.in_flight and not self.recovering:
                for index in [*self.retry, *self.fresh]:
                    self.failed[index] = "no Ray actor left to render it"
                return
            ready, _ = self.ray.wait([*self.in_flight, *self.recovering], num_returns=1)
            ref = ready[0]
            if ref in self.recovering:
                actor = self.recovering.pop(ref)
                try:
                    self.ray.get(ref)
                    self.idle.append(actor)
                except errors.ActorDiedError:
                    pass  # out of restarts: the others carry on
                except errors.RayActorError:  # still restarting: ask again shortly
                    time.sleep(0.1)
                    self.recovering[actor.pid.remote()] = actor
                continue
            actor, index = self.in_flight.pop(ref)
            try:
                got, files, checksums = self.ray.get(ref)
            except errors.RayTaskError as error:  # the frame raised: the actor is fine
                self._retry(index, f"{type(error.cause).__name__}: {error.cause}")
                self.idle.append(actor)
                continue
            except errors.RayActorError as error:  # the actor died rendering it: wait for its restart
                self._retry(index, f"its Ray actor died ({type(error).__name__})")
                self.recovering[actor.pid.remote()] = actor
                continue
            self.idle.append(actor)
            if got != index or any(hashlib.sha256(files[k]).hexdigest() != v for k, v in checksums.items()):
                self._retry(index, "its files arrived damaged (checksum mismatch)")
                continue
            yield index, files

    def _retry(self, index: int, reason: str) -> None:
        self.attempts[index] += 1
        if self.attempts[index] >= self.tries:
            self.failed[index] = reason
            print(f"render: frame {index} failed on each of {self.tries} tries, last: {reason}", file=sys.stderr)
        else:
            self.retry.append(index)

"""``render --executor ray``: frames rendered by Ray actors, written by this process alone.

Each actor is one process with one offscreen GL context and the scene, shipped to it through Ray's object
store (the loaded scene pickles whole, so no shared file system is needed). The driver hands frames out one
at a time, only to actors that have started (a fast actor takes more frames), gets back the encoded files with
their sha256, checks them and writes them through the same atomic writer and progress log as a local render,
so the output is byte-identical to one and a killed driver resumes like any render.

Faults: an actor that dies (killed, out of memory, its node lost) has its frame requeued at once, with one line
saying so, and is restarted by Ray (``max_restarts``) wherever the cluster has room; the run ends as soon as
every frame is written, whether or not a restart was ever placed, and kills its actors on the way out. A frame
that fails ``tries`` times (raising, or killing its actor) is given up, reported by index, and the run goes on
with every other frame. Finding and joining the cluster: :mod:`flythrough.run.ray_cluster`.
"""

from __future__ import annotations

import collections
import contextlib
import hashlib
import logging
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Sized
from dataclasses import dataclass
from types import ModuleType
from typing import TYPE_CHECKING

from flythrough.errors import InputError, RenderError
from flythrough.run.ray_cluster import connect, disconnect, import_ray, placeable_workers

if TYPE_CHECKING:
    from flythrough.render.job import EncodedFrame, RenderJob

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


class FrameActor:
    """One Ray actor: a GL context and the job's scene, rendering and encoding the frames it is handed.

    The job comes through :meth:`start`, not the constructor: Ray keeps a restartable actor's constructor
    arguments pinned and logs an error for each one; the driver calls ``start`` again after a restart.
    A subclass films another kind of job (the dataset's passes, :class:`flythrough.run.dataset.PassActor`)
    by overriding :meth:`_setup` and :meth:`_encode`."""

    def __init__(self) -> None:
        self._job: RenderJob | None = None
        self._gl: object = None

    def start(self, job_box: list) -> tuple[str, str, int]:
        """Load the job (`job_box`: its object ref, boxed so Ray hands the ref over unresolved), once per
        process; (node id, node address, pid) of where this actor runs."""
        import ray

        from flythrough.gl.platform import egl_device_for_gpu, load_pyrender

        if self._job is None:
            gpus = ray.get_gpu_ids()
            if gpus:  # EGL ignores CUDA_VISIBLE_DEVICES: choose the device of the GPU Ray assigned
                os.environ["EGL_DEVICE_ID"] = str(egl_device_for_gpu(int(gpus[0])))
            load_pyrender(None)  # before the job unpickles: pyrender binds its GL platform on import
            job = ray.get(job_box[0])
            self._setup(job)
            self._job = job
        return ray.get_runtime_context().get_node_id(), ray.util.get_node_ip_address(), os.getpid()

    def _setup(self, job: RenderJob) -> None:
        """Open the GL context and prepare the scene, once per actor."""
        from flythrough.render.frame import offscreen, prepare_scene

        self._gl = offscreen(job).__enter__()
        prepare_scene(job)

    def _encode(self, index: int) -> dict[str, bytes]:
        """The files of frame ``index``, encoded."""
        from flythrough.render.frame import encode_frame, render_frame

        return encode_frame(render_frame(self._job, self._gl, index), self._job)

    def render(self, index: int) -> tuple[int, dict[str, bytes], dict[str, str]]:
        """Frame `index` encoded: (index, {kind: bytes}, {kind: sha256})."""
        files = self._encode(index)
        return index, files, {kind: hashlib.sha256(data).hexdigest() for kind, data in files.items()}


def _say(message: str) -> None:
    from tqdm import tqdm

    tqdm.write(message, file=sys.stderr)  # above the progress bar, when there is one


@contextlib.contextmanager
def _quiet_ray(verbose: bool) -> Iterator[None]:
    """Ray's own log lines off unless `verbose`: its Python loggers, and the messages the GCS publishes to
    every driver (a lost node's "Raylet is terminated" with 20 lines of its log, worker deaths), which Ray
    prints to stdout from a thread of its own with no switch to turn them off; flythrough says what they
    mean in one line each."""
    from ray._private import worker

    logger, printer = logging.getLogger("ray"), getattr(worker, "print_to_stdstream", None)
    level = logger.level
    if not verbose:
        logger.setLevel(logging.CRITICAL)
        if printer is not None:
            worker.print_to_stdstream = lambda data, **kwargs: (
                None if data.get("pid") == "raylet" else printer(data, **kwargs))
    try:
        yield
    finally:
        logger.setLevel(level)
        if printer is not None:
            worker.print_to_stdstream = printer


class _SignalRecorder:
    """Ray turns an exception that a signal handler raises inside ``ray.wait``/``ray.get`` into a plain
    KeyboardInterrupt (flythrough's SIGTERM would end as "interrupted (SIGINT)", 130): this wraps the
    handlers and re-raises the handler's own exception in its place."""

    def __init__(self) -> None:
        self.raised: BaseException | None = None
        self.saved: dict[int, object] = {}

    def __enter__(self) -> _SignalRecorder:
        if threading.current_thread() is not threading.main_thread():
            return self  # handlers run in the main thread only; nothing to wrap
        for sig in (signal.SIGINT, signal.SIGTERM):
            handler = signal.getsignal(sig)
            if callable(handler):
                self.saved[sig] = handler
                signal.signal(sig, self._wrap(handler))
        return self

    def _wrap(self, handler: Callable) -> Callable:
        def record(signum: int, frame: object) -> None:
            try:
                handler(signum, frame)
            except BaseException as error:
                self.raised = error
                raise

        return record

    def __exit__(self, kind: type | None, error: BaseException | None, trace: object) -> None:
        for sig, handler in self.saved.items():
            signal.signal(sig, handler)
        if isinstance(error, KeyboardInterrupt) and self.raised is not None and error is not self.raised:
            raise self.raised.with_traceback(None) from None


class RayExecutor:
    """An :class:`~flythrough.render.job.Executor` on Ray actors (see the module docstring)."""

    def __init__(self, options: RayOptions, *, quiet: bool = True, verbose: bool = False,
                 actor: type = FrameActor) -> None:
        """quiet : no progress bar; verbose : Ray's own log lines too; actor : the actor class (a
        :class:`FrameActor` or a subclass of it)."""
        self.options, self.quiet, self.verbose, self.actor = options, quiet, verbose, actor

    def check(self, job: RenderJob) -> None:
        """Nothing to check here: the frame buffer limit is the workers' (each actor's context says so)."""

    def _count(self, ray: ModuleType, total: int | None) -> int:
        """The actors to start: --workers, or one per free CPU (and GPUs), at most one per frame; a line when
        some of them cannot be placed now."""
        free = placeable_workers(ray, self.options.gpus_per_worker)
        count = self.options.workers or max(1, free)
        count = count if total is None else min(count, total)
        if count > free:
            room = (f"{free} free CPU(s)" if not self.options.gpus_per_worker
                    else f"room for {free} actor(s) of {self.options.gpus_per_worker:g} GPU(s)")
            given = f"--workers {count}" if self.options.workers else "the render"
            _say(f"render: {given}, but the Ray cluster has {room}: {count - free} actor(s) wait to be placed "
                 "(frames go to the actors that have started)")
        return count

    def frames(self, job: RenderJob, indices: Iterable[int]) -> Iterator[EncodedFrame]:
        from flythrough.run.local import progress_bar

        ray = import_ray()
        total = len(indices) if isinstance(indices, Sized) else None
        if total == 0:
            return
        with _quiet_ray(self.verbose), _SignalRecorder():
            initialized, started = connect(ray, self.options.address, verbose=self.verbose)
            actors: list = []
            try:
                actor_class = ray.remote(
                    num_cpus=1, num_gpus=self.options.gpus_per_worker, max_restarts=self.options.max_restarts,
                    max_task_retries=0,
                )(self.actor)
                actors = [actor_class.remote() for _ in range(self._count(ray, total))]
                driver = _Driver(ray, actors, [ray.put(job)], indices, tries=self.options.tries)
                with progress_bar(total, quiet=self.quiet) as bar:
                    for frame in driver.results():
                        yield frame
                        bar.update()
            finally:
                for actor in actors:  # the restarts still pending too: nothing of this run stays on the cluster
                    with contextlib.suppress(Exception):
                        ray.kill(actor, no_restart=True)
                if initialized:
                    disconnect(ray, started=started)
        if driver.failed:
            shown = ", ".join(str(i) for i in sorted(driver.failed)[:20]) + (" ..." if len(driver.failed) > 20
                                                                             else "")
            raise RenderError(f"{len(driver.failed)} frame(s) failed on {self.options.tries} tries each: {shown}"
                              f"; every other frame is written, a rerun renders only what is missing")


@dataclass
class _Worker:
    """One actor of the run: its number (as the lines name it), its handle, where it last started, and how
    often it died."""

    number: int
    handle: object
    where: str = ""
    deaths: int = 0


class _Driver:
    """The queue of frames and the actors' calls: one frame per started actor at a time, so a dead actor's
    frame is known exactly and only that frame's tries are counted. New frames are drawn from `indices`
    lazily, as actors fall idle; retried frames go first. Actors not started (not placed yet, restarting)
    are asked again, but never waited for once no frame is left."""

    def __init__(self, ray: ModuleType, actors: list, job_box: list, indices: Iterable[int], *, tries: int) -> None:
        self.ray, self.tries, self.job_box = ray, tries, job_box
        self.fresh = iter(indices)
        self.ahead: collections.deque[int] = collections.deque()  # drawn from `fresh` to see if any is left
        self.retry: collections.deque[int] = collections.deque()
        self.idle: list[_Worker] = []
        self.in_flight: dict[object, tuple[_Worker, int]] = {}
        self.starting: dict[object, _Worker] = {}
        self.attempts: collections.Counter[int] = collections.Counter()
        self.failed: dict[int, str] = {}
        self.start_error = ""
        for number, actor in enumerate(actors):
            self._start(_Worker(number, actor))

    def _start(self, worker: _Worker) -> None:
        self.starting[worker.handle.start.remote(self.job_box)] = worker

    def _next(self) -> int | None:
        if self.retry:
            return self.retry.popleft()
        if self.ahead:
            return self.ahead.popleft()
        return next(self.fresh, None)

    def _frames_left(self) -> bool:
        if self.retry or self.ahead:
            return True
        following = next(self.fresh, None)
        if following is None:
            return False
        self.ahead.append(following)
        return True

    def results(self) -> Iterator[EncodedFrame]:
        """Yield (index, files) of each frame as it arrives, until every frame is done or given up."""
        while True:
            while self.idle and (index := self._next()) is not None:
                worker = self.idle.pop()
                self.in_flight[worker.handle.render.remote(index)] = (worker, index)
            if not self.in_flight and not self._frames_left():
                return
            if not self.in_flight and not self.starting:
                reason = self.start_error or "no Ray actor left to render it"
                for index in [*self.retry, *self.ahead, *self.fresh]:
                    self.failed[index] = reason
                return
            ready, _ = self.ray.wait([*self.in_flight, *self.starting], num_returns=1)
            ref = ready[0]
            if ref in self.starting:
                self._started(ref, self.starting.pop(ref))
            else:
                frame = self._rendered(ref, *self.in_flight.pop(ref))
                if frame is not None:
                    yield frame

    def _started(self, ref: object, worker: _Worker) -> None:
        errors = self.ray.exceptions
        try:
            node, address, _ = self.ray.get(ref)
        except errors.ActorDiedError:
            return  # out of restarts (or killed): the others carry on
        except errors.RayActorError:  # restarting, or its node unreachable: ask again shortly
            time.sleep(0.1)
            self._start(worker)
            return
        except errors.RayTaskError as error:  # this node cannot render (no GL, say): the others carry on
            self.start_error = f"its Ray actor could not start: {type(error.cause).__name__}: {error.cause}"
            _say(f"render: Ray actor {worker.number} could not start: {type(error.cause).__name__}: {error.cause}")
            with contextlib.suppress(Exception):
                self.ray.kill(worker.handle, no_restart=True)
            return
        worker.where = f"node {address} ({node[:8]})"
        if worker.deaths:
            _say(f"render: Ray actor {worker.number} restarted on {worker.where}")
        self.idle.append(worker)

    def _rendered(self, ref: object, worker: _Worker, index: int) -> EncodedFrame | None:
        errors = self.ray.exceptions
        try:
            got, files, checksums = self.ray.get(ref)
        except errors.RayTaskError as error:  # the frame raised: the actor is fine
            self._retry(index, f"{type(error.cause).__name__}: {error.cause}")
            self.idle.append(worker)
            return None
        except errors.RayActorError as error:  # the actor died rendering it (killed, its node lost)
            worker.deaths += 1
            again = self._retry(index, f"its Ray actor died ({type(error).__name__})")
            _say(f"render: Ray actor {worker.number} on {worker.where} lost ({type(error).__name__}): frame "
                 f"{index} {'requeued' if again else 'given up'}")
            self._start(worker)
            return None
        self.idle.append(worker)
        if got != index or any(hashlib.sha256(files[k]).hexdigest() != v for k, v in checksums.items()):
            self._retry(index, "its files arrived damaged (checksum mismatch)")
            return None
        return index, files

    def _retry(self, index: int, reason: str) -> bool:
        """Count a failed try of frame `index`; True when it goes back into the queue."""
        self.attempts[index] += 1
        if self.attempts[index] >= self.tries:
            self.failed[index] = reason
            _say(f"render: frame {index} failed on each of {self.tries} tries, last: {reason}")
            return False
        self.retry.append(index)
        return True

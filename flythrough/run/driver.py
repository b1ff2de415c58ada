"""Poses + scene -> numbered PNG frames on disk: resumable, shardable, encoding overlapped with rendering.

An executor renders the frames asked for and hands their encoded bytes over (the :class:`LocalExecutor`: one
offscreen renderer, encoder threads working on the previous frames meanwhile); the driver
:func:`render_frames` alone writes them, through the directory's owner :class:`~flythrough.output.directory.RenderDirectory`,
which checks the manifest under a lock first: a directory of another shot is refused (or, with ``overwrite``,
cleared); frames already complete (their sha256 as logged, or else a whole PNG of the right size) are skipped.
"""

from __future__ import annotations

import collections
import contextlib
import dataclasses
import hashlib
import sys
from collections.abc import Iterable, Iterator, Mapping, Sized
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from flythrough.animation.exposure import Exposure, still_exposure
from flythrough.errors import InputError
from flythrough.gl.framebuffer import check_frame_buffer
from flythrough.gl.offscreen import Frame, Offscreen
from flythrough.limits import MAX_FRAME_SIDE, MAX_FRAMES
from flythrough.output.directory import RenderDirectory
from flythrough.output.files import as_shard, encode_npy, encode_png, select_frames
from flythrough.output.manifest import frame_records, make_manifest, shot_hash
from flythrough.pattern import DEFAULT_PATTERN, check_pattern, depth_pattern
from flythrough.render.accumulate import render_exposure
from flythrough.render.job import EncodedFrame, Executor, RenderJob
from flythrough.run.claims import FrameClaims, claimed_batches
from flythrough.scene.clip import clip_planes
from flythrough.scene.scene import Scene

DEPTH_FORMATS = ("npy", "png")
_DEPTH_COUNTS = 65535  # 16-bit depth PNGs: counts, 0 meaning nothing was hit


@dataclass(frozen=True)
class RenderResult:
    """What a call rendered: the output directory, the frames rendered and those found complete."""

    out_dir: Path
    rendered: tuple[int, ...]
    skipped: tuple[int, ...]


def _validate(
    camera_to_world: np.ndarray, fov: np.ndarray, *, width: int, height: int, fps: float, ssaa: int, depth: str | None
) -> tuple[np.ndarray, np.ndarray]:
    poses = np.asarray(camera_to_world, dtype=np.float64)
    if poses.ndim != 3 or poses.shape[1:] != (4, 4) or len(poses) == 0:
        raise InputError(f"camera_to_world has shape {poses.shape}; expected (N, 4, 4) with N >= 1")
    if len(poses) > MAX_FRAMES:
        raise InputError(f"{len(poses)} frames; a shot has at most {MAX_FRAMES}")
    if not np.all(np.isfinite(poses)):
        raise InputError("camera_to_world holds NaN or infinite values")
    fovs = np.broadcast_to(np.asarray(fov, dtype=np.float64), (len(poses),)).copy()
    if not np.all((fovs > 0) & (fovs < 180)):
        raise InputError(f"fov must lie in (0, 180) degrees; got values from {fovs.min()} to {fovs.max()}")
    for name, value in (("width", width), ("height", height)):
        if not isinstance(value, (int, np.integer)) or not 1 <= value <= MAX_FRAME_SIDE:
            raise InputError(f"{name}={value!r} must be an integer number of pixels in [1, {MAX_FRAME_SIDE}]")
    if not isinstance(ssaa, (int, np.integer)) or not 1 <= ssaa <= 4:
        raise InputError(f"ssaa={ssaa!r} must be an integer supersampling factor in [1, 4]")
    if depth is not None and depth not in DEPTH_FORMATS:
        raise InputError(f"depth={depth!r} must be None or one of {DEPTH_FORMATS}")
    if not fps > 0:
        raise InputError(f"fps={fps!r} must be positive")
    return poses, fovs


def _validate_objects(objects: Mapping[str, np.ndarray] | None, count: int, scene: Scene) -> dict[str, np.ndarray]:
    """Object transforms as (count, 4, 4) finite float64 arrays, each naming an object of the scene."""
    checked = {}
    for name, transform in (objects or {}).items():
        array = np.asarray(transform, dtype=np.float64)
        if name not in scene.objects:
            raise InputError(f"objects[{name!r}]: the scene holds no such object (load it with objects=...)")
        if array.shape != (count, 4, 4) or not np.isfinite(array).all():
            raise InputError(f"objects[{name!r}] has shape {array.shape}; expected ({count}, 4, 4) finite values")
        checked[name] = array
    return checked


def _with_objects(exposure: Exposure, objects: Mapping[str, np.ndarray]) -> Exposure:
    """The exposure with the objects' frame poses as its samples' when it brings none (a one-sample exposure)."""
    if not objects or exposure.objects:
        return exposure
    if exposure.samples != 1:
        raise InputError("objects with a multi-sample exposure: give their poses at the sample times in "
                         "exposure.objects (flythrough.animation.objects.exposure_objects)")
    nodes = {f"object:{name}": (transform[:, None], transform) for name, transform in objects.items()}
    return dataclasses.replace(exposure, objects=nodes)


def encode_frame(frame: Frame, job: RenderJob) -> dict[str, bytes]:
    """The bytes of each file of one frame."""
    data = {"color": encode_png(frame.color)}
    if job.depth is not None:
        depth = frame.depth
        if job.depth["format"] == "npy":
            data["depth"] = encode_npy(np.ascontiguousarray(depth, dtype=np.float32))
        else:
            counts = np.clip(np.rint(depth / job.depth["scale"]), 0, _DEPTH_COUNTS).astype(np.uint16)
            data["depth"] = encode_png(counts)
    return data


def _depth_layout(depth: str, pattern: str, *, far: float) -> dict:
    """Where depth maps go (``depth/`` with the frames' names) and how to read them (16-bit: its scale)."""
    layout = {"format": depth, "pattern": depth_pattern(pattern, depth),
              "sample": "centre: the pinhole at the frame's pose and time, no motion blur or depth of field"}
    if depth == "png":
        return layout | {"scale": far / _DEPTH_COUNTS, "unit": "scene units per count, 0 = background"}
    return layout | {"unit": "scene units along the view axis, 0 = background"}


def _description(scene: Scene, job: RenderJob, *, pattern: str, count: int) -> dict:
    return {
        "width": job.width,
        "height": job.height,
        "frame_count": count,
        "frame_pattern": pattern,
        "depth": job.depth,
        "ssaa": job.ssaa,
        "samples": {"count": job.exposure.samples, "digest": job.exposure.digest()},
        "msaa": job.msaa,
        "alpha": job.alpha,
        "scene": {"name": scene.name, "digest": scene.digest, "bounds": scene.bounds.tolist()},
    }


def progress_bar(total: int | None, *, quiet: bool) -> object:
    """The render progress bar on stderr (only on a terminal)."""
    from tqdm import tqdm

    return tqdm(
        total=total, unit="frame", desc="render", disable=quiet or not sys.stderr.isatty(), dynamic_ncols=True
    )


def prepare_scene(job: RenderJob) -> None:
    """Set what a job changes in its scene before the first frame: the background's alpha."""
    scene = job.scene
    scene.pyrender.bg_color = np.append(np.asarray(scene.pyrender.bg_color)[:3], 0.0 if job.alpha else 1.0)


def offscreen(job: RenderJob) -> Offscreen:
    """The GL context a job renders with (the frame's size: supersampling is the accumulator's)."""
    return Offscreen(job.width, job.height, msaa=job.msaa, platform=job.platform)


def render_frame(job: RenderJob, gl: Offscreen, index: int) -> Frame:
    """Frame ``index`` of a job as the context ``gl`` draws it: its exposure's samples averaged (not encoded)."""
    return render_exposure(gl, job.scene, job.exposure, index, centre=(job.poses[index], job.fov[index]),
                           near=job.near[index], far=job.far[index], alpha=job.alpha, depth=job.depth is not None)


class LocalExecutor:
    """Renders on one offscreen context in this process; encodes on worker threads (OpenCV's PNG encoder
    releases the GIL), at most 2 frames per worker in flight, so memory stays flat.

    ``indices`` may be any iterable, consumed lazily (frame claims hand out the next frame only when asked).
    """

    def __init__(self, *, quiet: bool = True) -> None:
        self.quiet = quiet

    def check(self, job: RenderJob) -> None:
        check_frame_buffer(job.width, job.height, ssaa=job.ssaa, msaa=job.msaa, platform=job.platform)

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


def render_frames(
    scene: Scene,
    camera_to_world: np.ndarray,
    fov: np.ndarray | float,
    *,
    width: int,
    height: int,
    out_dir: Path,
    pattern: str = DEFAULT_PATTERN,
    fps: float = 30.0,
    frames: str | range | None = None,
    shard: str | tuple[int, int] | None = None,
    overwrite: bool = False,
    ssaa: int = 1,
    alpha: bool = False,
    depth: str | None = None,
    near: float | None = None,
    far: float | None = None,
    clearance: np.ndarray | None = None,
    quiet: bool = False,
    msaa: int = 4,
    workers: int = 1,
    platform: str | None = None,
    executor: Executor | None = None,
    claim: bool = False,
    objects: Mapping[str, np.ndarray] | None = None,
    exposure: Exposure | None = None,
) -> RenderResult:
    """Render the frames of a shot into `out_dir`, skipping those already complete there.

    camera_to_world : (N, 4, 4) float poses of the whole shot; fov : (N,) or float, vertical, degrees.
    width, height : pixels of the output frames; pattern : frame file names, str.format with ``index``.
    frames : a slice string ("0:240:10") or range of the N frames; shard : "I/N" or (I, N), applied after.
    overwrite : render every asked frame anew (and clear another shot's frames from the directory).
    ssaa : supersampling, ``ssaa x ssaa`` sub-pixel samples averaged in linear light; msaa : GPU multisamples
    (0: off). exposure : the K samples of every frame (motion blur, depth of field, supersampling; see
    :func:`flythrough.animation.exposure.shot_exposure`) instead of `ssaa`; camera_to_world and fov are then each frame's
    centre (its depth map and manifest entry).
    alpha : RGBA frames with a transparent background; depth : None, "npy" (float32 scene units) or "png"
    (uint16, scale in the manifest), written under ``depth/``; near, far : fixed clip planes (None: automatic);
    clearance : (N,) each camera's distance to the nearest surface, which lets the automatic near plane come
    as close as that without cutting (see :func:`flythrough.scene.load.clip_planes`).
    executor : renders the frames (default: :class:`LocalExecutor`; :class:`~flythrough.run.ray.RayExecutor`
    on Ray); this function alone writes them, through the directory's :class:`~flythrough.output.directory.RenderSession`.
    claim : hand frames to the executor one by one through claim files, so processes sharing ``out_dir``
    (on any machines) split the work dynamically (:mod:`flythrough.run.claims`).
    objects : the animated objects' world transforms (N, 4, 4) at the frames, by name (see
    :mod:`flythrough.animation.objects`); they enter the shot's hash, and their swept extent the bounds that set the
    automatic clip planes. A multi-sample exposure carries their poses at its sample times itself
    (:func:`flythrough.animation.objects.exposure_objects`).
    """
    factor = ssaa if exposure is None else exposure.ssaa
    poses, fovs = _validate(camera_to_world, fov, width=width, height=height, fps=fps, ssaa=factor, depth=depth)
    objects = _validate_objects(objects, len(poses), scene)
    check_pattern(pattern, count=len(poses))
    if not isinstance(workers, int) or workers < 1:
        raise InputError(f"workers={workers!r} must be a positive integer")
    if claim and overwrite:
        raise InputError("claim: cannot be combined with overwrite (every claimant would clear the others' frames); "
                         "clear the directory with one --overwrite run first")
    count = len(poses)
    if exposure is None:
        exposure = still_exposure(poses, fovs, ssaa=int(ssaa))
    elif ssaa != 1 or len(exposure) != count:
        raise InputError(f"exposure of {len(exposure)} frames with ssaa={ssaa!r}: expected one per pose "
                         f"({count}) and the supersampling in the exposure")
    exposure = _with_objects(exposure, objects)
    indices = select_frames(count, frames=frames, shard=shard)
    shard = as_shard(shard)
    if objects and clearance is not None:  # the measured clearance knows only the static scene
        clearance = np.minimum(clearance, scene.object_clearance(poses[:, :3, 3], objects))
    near_planes, far_planes = clip_planes(scene.swept_bounds(objects), poses[:, :3, 3], near=near, far=far,
                                          clearance=clearance, fov=fovs, aspect=width / height)
    job = RenderJob(
        scene=scene, poses=poses, fov=fovs, near=near_planes, far=far_planes, width=int(width), height=int(height),
        ssaa=int(factor), msaa=msaa, exposure=exposure, alpha=alpha, platform=platform, workers=workers,
        depth=None if depth is None else _depth_layout(depth, pattern, far=float(far_planes.max())),
    )  # fmt: skip
    description = _description(scene, job, pattern=pattern, count=count)
    if objects:
        description["scene"]["bounds"] = scene.swept_bounds(objects).tolist()
        description["objects"] = {name: hashlib.sha256(np.ascontiguousarray(transform, dtype="<f4")).hexdigest()
                                  for name, transform in sorted(objects.items())}
    shot = shot_hash(description, poses, fovs, near_planes, far_planes)
    manifest = make_manifest(shot=shot, description=description, fps=float(fps))
    manifest["frames"] = frame_records(indices, poses=poses, fov=fovs, near=near_planes, far=far_planes, fps=fps)
    executor = executor or LocalExecutor(quiet=quiet)
    executor.check(job)
    directory = RenderDirectory(out_dir)
    rendered: list[int] = []
    with directory.session(manifest, shard=shard, overwrite=overwrite, per_process=claim) as session:
        todo, skipped = session.missing(indices, overwrite=overwrite)
        session.asked(indices.tolist(), to_render=len(todo))
        with contextlib.ExitStack() as stack:
            batches: Iterable[Iterable[int]] = [todo]
            if claim:
                claims = stack.enter_context(FrameClaims(directory.state))
                batches = claimed_batches(todo, claims, done=lambda index: not session.missing([index])[0])
            for batch in batches:
                for index, files in executor.frames(job, batch):
                    session.accept(index, files)
                    rendered.append(index)
                    if claim:
                        claims.release(index)
    if claim:  # the frames other processes rendered count as complete here
        skipped = sorted({*skipped, *todo} - set(rendered))
    return RenderResult(out_dir=directory.path, rendered=tuple(rendered), skipped=tuple(skipped))

"""A production + scene -> numbered PNG frames on disk: resumable, shardable, claimable, on any executor.

An executor renders the frames asked for and hands their encoded bytes over (the local one,
:mod:`flythrough.run.local`, or Ray's, :mod:`flythrough.run.ray`); the driver :func:`render_frames` alone writes
them, through the directory's owner :class:`~flythrough.output.directory.RenderDirectory`, which checks the
manifest under a lock first: a directory of another shot is refused (or, with ``overwrite``, cleared); frames
already complete (their sha256 as logged, or else a whole PNG of the right size) are skipped.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import sys
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from flythrough.animation.exposure import Exposure
from flythrough.errors import InputError
from flythrough.limits import MAX_FRAME_SIDE
from flythrough.output.directory import RenderDirectory
from flythrough.output.files import as_shard, select_frames
from flythrough.output.manifest import frame_records, make_manifest, shot_hash
from flythrough.pattern import check_pattern, depth_pattern
from flythrough.render.frame import DEPTH_COUNTS
from flythrough.render.job import Executor, RenderJob
from flythrough.run.claims import FrameClaims, claimed_batches
from flythrough.run.local import LocalExecutor
from flythrough.run.pipeline import Production
from flythrough.scene.clip import clip_planes
from flythrough.scene.scene import Scene

DEPTH_FORMATS = ("npy", "png")


@dataclass(frozen=True)
class RenderResult:
    """What a call rendered: the output directory, the frames rendered and those found complete."""

    out_dir: Path
    rendered: tuple[int, ...]
    skipped: tuple[int, ...]


def _note(message: str) -> None:
    """A line on stderr while a claiming render waits for other processes."""
    print(f"flythrough render: {message}", file=sys.stderr, flush=True)


def _check_options(production: Production, options: RenderOptions) -> None:
    """What the poses' own check (:meth:`Production.of_poses`) cannot know: the frame size, depth, rate, workers."""
    for name, value in (("width", production.width), ("height", production.height)):
        if not isinstance(value, (int, np.integer)) or not 1 <= value <= MAX_FRAME_SIDE:
            raise InputError(f"{name}={value!r} must be an integer number of pixels in [1, {MAX_FRAME_SIDE}]")
    if options.depth is not None and options.depth not in DEPTH_FORMATS:
        raise InputError(f"depth={options.depth!r} must be None or one of {DEPTH_FORMATS}")
    if not production.fps > 0:
        raise InputError(f"fps={production.fps!r} must be positive")
    if not isinstance(options.workers, int) or options.workers < 1:
        raise InputError(f"workers={options.workers!r} must be a positive integer")
    lens = production.lens
    if lens.projection == "equirectangular" and production.width != (3 - lens.eyes) * production.height:
        shape = "1:1 (top-bottom stereo)" if lens.stereo else "2:1"
        raise InputError(f"camera.projection = 'equirectangular': an equirectangular frame is {shape}; got "
                         f"{production.width}x{production.height} (--size or [output] width and height)")
    if lens.projection == "orthographic" and production.ortho_height is None:
        raise InputError("an orthographic production needs ortho_height (N,): the height each frame spans")
    if options.claim and options.overwrite:
        raise InputError("claim: cannot be combined with overwrite (every claimant would clear the others' frames); "
                         "clear the directory with one --overwrite run first")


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


def _depth_layout(depth: str, pattern: str, *, far: float, along: str = "the view axis") -> dict:
    """Where depth maps go (``depth/`` with the frames' names) and how to read them (16-bit: its scale);
    ``along``: what the distance is measured along (a panorama's: the pixel's ray)."""
    layout = {"format": depth, "pattern": depth_pattern(pattern, depth),
              "sample": "centre: the pinhole at the frame's pose and time, no motion blur or depth of field"}
    if depth == "png":
        return layout | {"scale": far / DEPTH_COUNTS, "unit": "scene units per count, 0 = background"} | (
            {} if along == "the view axis" else {"along": along})
    return layout | {"unit": f"scene units along {along}, 0 = background"}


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


@dataclass(frozen=True)
class RenderOptions:
    """How to film a production: where, which frames, what files.

    out_dir : the output directory; frames : a slice string ("0:240:10") or range of the N frames; shard :
    "I/N" or (I, N), applied after. overwrite : render every asked frame anew (and clear another shot's frames
    from the directory). alpha : RGBA frames with a transparent background; depth : None, "npy" (float32 scene
    units) or "png" (uint16, scale in the manifest), written under ``depth/``; msaa : GPU multisamples (0: off).
    executor : renders the frames (default: :class:`LocalExecutor`; :class:`~flythrough.run.ray.RayExecutor` on
    Ray); claim : hand frames to the executor one by one through claim files, so processes sharing ``out_dir``
    (on any machines) split the work dynamically (:mod:`flythrough.run.claims`).
    """

    out_dir: Path
    frames: str | range | None = None
    shard: str | tuple[int, int] | None = None
    overwrite: bool = False
    alpha: bool = False
    depth: str | None = None
    quiet: bool = False
    msaa: int = 4
    workers: int = 1
    platform: str | None = None
    executor: Executor | None = None
    claim: bool = False


def frame_clip_planes(scene: Scene, production: Production) -> tuple[np.ndarray, np.ndarray]:
    """(N,) near and (N,) far planes of every frame, the ones its colour frame and its dataset passes are cut by:
    from the bounds the animated objects sweep and the production's clearance (to the static scene and every
    moving object, measured by the scene checks)."""
    poses = production.camera_to_world
    objects = _validate_objects(production.objects, len(poses), scene)
    clearance = production.clearance
    if production.lens.projection == "orthographic":  # parallel rays: a surface beside the camera may lie ahead
        clearance = None
    return clip_planes(scene.swept_bounds(objects), poses[:, :3, 3], near=production.near, far=production.far,
                       clearance=clearance, fov=production.fov, aspect=production.width / production.height)


def render_frames(scene: Scene, production: Production, options: RenderOptions) -> RenderResult:
    """Render the frames of a production into ``options.out_dir``, skipping those already complete there.

    The driver alone writes them, through the directory's :class:`~flythrough.output.directory.RenderSession`.
    The animated objects' transforms enter the shot's hash, and their swept extent the bounds that set the
    automatic clip planes; the exposure carries them at its sample times.
    """
    _check_options(production, options)
    poses, fovs, pattern, fps = production.camera_to_world, production.fov, production.pattern, production.fps
    width, height = production.width, production.height
    objects = _validate_objects(production.objects, len(poses), scene)
    check_pattern(pattern, count=len(poses))
    count = len(poses)
    exposure = _with_objects(production.exposure, objects)
    indices = select_frames(count, frames=options.frames, shard=options.shard)
    shard = as_shard(options.shard)
    near_planes, far_planes = frame_clip_planes(scene, production)
    lens = production.lens
    depth = options.depth
    along = "the pixel's ray" if lens.panoramic else "the view axis"
    job = RenderJob(
        scene=scene, poses=poses, fov=fovs, near=near_planes, far=far_planes, width=int(width), height=int(height),
        ssaa=int(exposure.ssaa), msaa=options.msaa, exposure=exposure, alpha=options.alpha, platform=options.platform,
        workers=options.workers,
        depth=None if depth is None else _depth_layout(depth, pattern, far=float(far_planes.max()), along=along),
        lens=lens, ortho_height=production.ortho_height,
    )  # fmt: skip
    description = _description(scene, job, pattern=pattern, count=count)
    if lens.describe() is not None:  # a plain perspective camera's manifest stays as it was
        description["lens"] = lens.describe()
        if production.ortho_height is not None:
            description["lens"]["ortho_height"] = np.asarray(production.ortho_height, dtype=np.float64).tolist()
    if objects:
        description["scene"]["bounds"] = scene.swept_bounds(objects).tolist()
        description["objects"] = {name: hashlib.sha256(np.ascontiguousarray(transform, dtype="<f4")).hexdigest()
                                  for name, transform in sorted(objects.items())}
    shot = shot_hash(description, poses, fovs, near_planes, far_planes)
    manifest = make_manifest(shot=shot, description=description, fps=float(fps))
    manifest["frames"] = frame_records(indices, poses=poses, fov=fovs, near=near_planes, far=far_planes, fps=fps)
    claim, overwrite = options.claim, options.overwrite
    executor = options.executor or LocalExecutor(quiet=options.quiet)
    executor.check(job)
    directory = RenderDirectory(options.out_dir)
    rendered: list[int] = []
    with directory.session(manifest, shard=shard, overwrite=overwrite, per_process=claim) as session:
        todo, skipped = session.missing(indices, overwrite=overwrite)
        session.asked(indices.tolist(), to_render=len(todo))
        with contextlib.ExitStack() as stack:
            batches: Iterable[Iterable[int]] = [todo]
            if claim:
                claims = stack.enter_context(FrameClaims(directory.state))
                batches = claimed_batches(todo, claims, done=lambda index: not session.missing([index])[0],
                                          report=None if options.quiet else _note)
            for batch in batches:
                for index, files in executor.frames(job, batch):
                    session.accept(index, files)
                    rendered.append(index)
                    if claim:
                        claims.release(index)
    if claim:  # the frames other processes rendered count as complete here
        skipped = sorted({*skipped, *todo} - set(rendered))
    return RenderResult(out_dir=directory.path, rendered=tuple(rendered), skipped=tuple(skipped))

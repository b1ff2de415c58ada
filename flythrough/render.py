"""Poses + scene -> numbered PNG frames on disk: resumable, shardable, encoding overlapped with rendering.

One offscreen renderer per call renders every frame asked for; a writer thread encodes and writes the previous
frames meanwhile (OpenCV's PNG encoder releases the GIL). Before rendering, the output directory's manifest is
checked under a lock: a directory of another shot is refused (or, with ``overwrite``, cleared); frames already
complete (their sha256 as logged, or else a whole PNG of the right size) are skipped.
"""

from __future__ import annotations

import collections
import contextlib
import hashlib
import os
import sys
import time
from collections.abc import Callable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from flythrough.claims import FrameClaims
from flythrough.errors import InputError, RenderError
from flythrough.frames import (
    as_shard,
    check_pattern,
    encode_npy,
    encode_png,
    png_complete,
    remove_stale_temps,
    select_frames,
    sha256_file,
    write_atomic,
)
from flythrough.gl import Frame, Offscreen
from flythrough.manifest import (
    STATE_DIR,
    ProgressLog,
    locked,
    make_manifest,
    progress_path,
    read_manifest,
    recorded_checksums,
    remove_progress,
    shot_hash,
    write_manifest,
)
from flythrough.scene import Scene, clip_planes

if TYPE_CHECKING:
    from flythrough.ray_executor import RayOptions

DEPTH_FORMATS = ("npy", "png")
DEFAULT_PATTERN = "frame_{index:06d}.png"
_DEPTH_COUNTS = 65535  # 16-bit depth PNGs: counts, 0 meaning nothing was hit


@dataclass(frozen=True)
class RenderResult:
    """What a call rendered: the output directory, the frames it rendered, those found complete (or, with claims,
    rendered by other processes) and those that failed on every try (Ray)."""

    out_dir: Path
    rendered: tuple[int, ...]
    skipped: tuple[int, ...]
    failed: tuple[int, ...] = ()


@dataclass(frozen=True)
class _Layout:
    """Where a shot's files go and how they are checked."""

    out_dir: Path
    pattern: str
    width: int
    height: int
    depth: dict | None

    def color(self, index: int) -> Path:
        return self.out_dir / self.pattern.format(index=index)

    def depth_file(self, index: int) -> Path | None:
        return None if self.depth is None else self.out_dir / self.depth["pattern"].format(index=index)

    def files(self, index: int) -> dict[str, Path]:
        depth = self.depth_file(index)
        return {"color": self.color(index)} | ({} if depth is None else {"depth": depth})

    def complete(self, index: int, recorded: dict[str, str] | None) -> dict[str, str] | None:
        """The checksums of frame `index` when all its files are complete, else None."""
        checksums = {}
        for kind, path in self.files(index).items():
            if not path.is_file():
                return None
            checksum = sha256_file(path)
            whole = recorded.get(kind) == checksum if recorded is not None else self._whole(kind, path)
            if not whole:
                return None
            checksums[kind] = checksum
        return checksums

    def _whole(self, kind: str, path: Path) -> bool:
        if kind == "color" or self.depth["format"] == "png":
            return png_complete(path, self.width, self.height)
        try:
            return np.load(path, mmap_mode="r").shape == (self.height, self.width)
        except (OSError, ValueError):
            return False


def _validate(
    camera_to_world: np.ndarray, fov: np.ndarray, *, width: int, height: int, fps: float, ssaa: int, depth: str | None
) -> tuple[np.ndarray, np.ndarray]:
    poses = np.asarray(camera_to_world, dtype=np.float64)
    if poses.ndim != 3 or poses.shape[1:] != (4, 4) or len(poses) == 0:
        raise InputError(f"camera_to_world has shape {poses.shape}; expected (N, 4, 4) with N >= 1")
    if not np.all(np.isfinite(poses)):
        raise InputError("camera_to_world holds NaN or infinite values")
    fovs = np.broadcast_to(np.asarray(fov, dtype=np.float64), (len(poses),)).copy()
    if not np.all((fovs > 0) & (fovs < 180)):
        raise InputError(f"fov must lie in (0, 180) degrees; got values from {fovs.min()} to {fovs.max()}")
    for name, value in (("width", width), ("height", height)):
        if not isinstance(value, (int, np.integer)) or not 1 <= value <= 16384:
            raise InputError(f"{name}={value!r} must be an integer number of pixels in [1, 16384]")
    if not isinstance(ssaa, (int, np.integer)) or not 1 <= ssaa <= 4:
        raise InputError(f"ssaa={ssaa!r} must be an integer supersampling factor in [1, 4]")
    if depth is not None and depth not in DEPTH_FORMATS:
        raise InputError(f"depth={depth!r} must be None or one of {DEPTH_FORMATS}")
    if not fps > 0:
        raise InputError(f"fps={fps!r} must be positive")
    return poses, fovs


def _downsample(image: np.ndarray, factor: int, *, alpha: bool) -> np.ndarray:
    """Box-filter an (h*factor, w*factor, c) uint8 image to (h, w, c); alpha premultiplied while averaging."""
    if factor == 1:
        return image
    h, w = image.shape[0] // factor, image.shape[1] // factor
    blocks = image.reshape(h, factor, w, factor, image.shape[2]).astype(np.float32)
    if not alpha:
        return np.rint(blocks.mean(axis=(1, 3))).astype(np.uint8)
    weight = blocks[..., 3:] / 255.0
    coverage = weight.mean(axis=(1, 3))
    colour = (blocks[..., :3] * weight).mean(axis=(1, 3)) / np.maximum(coverage, 1e-6)
    return np.rint(np.concatenate([colour, coverage * 255.0], axis=-1)).astype(np.uint8)


@dataclass(frozen=True, eq=False)
class FramePlan:
    """Everything needed to render and encode any frame of a shot, in this process or another (picklable).

    poses : (N, 4, 4) camera-to-world; fovs, near, far : (N,) degrees and clip distances.
    """

    layout: _Layout
    poses: np.ndarray
    fovs: np.ndarray
    near: np.ndarray
    far: np.ndarray
    ssaa: int
    msaa: int
    alpha: bool

    def render(self, scene: Scene, gl: Offscreen, index: int) -> Frame:
        """Frame `index` as the GL context `gl` (of size ``ssaa`` x the frame's) draws it."""
        aspect = self.layout.width / self.layout.height
        scene.set_camera(
            self.poses[index], fov=self.fovs[index], near=self.near[index], far=self.far[index], aspect=aspect
        )
        return gl.render(scene.pyrender, alpha=self.alpha, depth=self.layout.depth is not None)

    def encode(self, frame: Frame) -> dict[str, bytes]:
        """The bytes of each file of one frame ({"color": PNG, "depth": ...})."""
        ssaa, depth_layout = self.ssaa, self.layout.depth
        data = {"color": encode_png(_downsample(frame.color, ssaa, alpha=self.alpha))}
        if depth_layout is not None:
            depth = frame.depth[ssaa // 2 :: ssaa, ssaa // 2 :: ssaa]
            if depth_layout["format"] == "npy":
                data["depth"] = encode_npy(np.ascontiguousarray(depth, dtype=np.float32))
            else:
                counts = np.clip(np.rint(depth / depth_layout["scale"]), 0, _DEPTH_COUNTS).astype(np.uint16)
                data["depth"] = encode_png(counts)
        return data

    def offscreen(self, platform: str | None = None) -> Offscreen:
        """The GL context this plan renders with."""
        return Offscreen(
            self.layout.width * self.ssaa, self.layout.height * self.ssaa, msaa=self.msaa, platform=platform
        )

    def prepare(self, scene: Scene) -> None:
        """Set what the plan changes in a scene before its first frame (the background's alpha)."""
        scene.pyrender.bg_color = np.append(np.asarray(scene.pyrender.bg_color)[:3], 0.0 if self.alpha else 1.0)


def store_frame(layout: _Layout, index: int, files: dict[str, bytes]) -> dict[str, str]:
    """Atomically write one frame's encoded files; returns their sha256. The driver alone calls this."""
    checksums = {}
    for kind, data in files.items():
        write_atomic(layout.files(index)[kind], data)
        checksums[kind] = hashlib.sha256(data).hexdigest()
    return checksums


def _depth_layout(depth: str, pattern: str, *, far: float) -> dict:
    """Where depth maps go (``depth/`` with the frames' names) and how to read them (16-bit: its scale)."""
    layout = {"format": depth, "pattern": f"depth/{os.path.splitext(pattern)[0]}.{depth}"}
    if depth == "png":
        return layout | {"scale": far / _DEPTH_COUNTS, "unit": "scene units per count, 0 = background"}
    return layout | {"unit": "scene units along the view axis, 0 = background"}


def _description(scene: Scene, layout: _Layout, *, count: int, ssaa: int, msaa: int, alpha: bool) -> dict:
    return {
        "width": layout.width,
        "height": layout.height,
        "frame_count": count,
        "frame_pattern": layout.pattern,
        "depth": layout.depth,
        "ssaa": ssaa,
        "msaa": msaa,
        "alpha": alpha,
        "scene": {"name": scene.name, "digest": scene.digest, "bounds": scene.bounds.tolist()},
    }


def _shot_files(out_dir: Path, manifest: dict) -> list[Path]:
    """The frame files of an existing manifest's shot that are present."""
    patterns = [manifest.get("frame_pattern", DEFAULT_PATTERN)]
    if manifest.get("depth"):
        patterns.append(manifest["depth"]["pattern"])
    paths = (out_dir / p.format(index=i) for p in patterns for i in range(int(manifest.get("frame_count", 0))))
    return [path for path in paths if path.is_file()]


def _prepare(out_dir: Path, manifest: dict, *, overwrite: bool) -> None:
    """Make `out_dir` hold this shot's manifest; refuse (or with `overwrite` clear) another shot's frames."""
    existing = read_manifest(out_dir)
    if existing is not None and existing["hash"] != manifest["hash"]:
        old_files = _shot_files(out_dir, existing)
        if old_files and not overwrite:
            raise RenderError(
                f"{str(out_dir)!r} holds {len(old_files)} frame(s) of a different shot (hash "
                f"{existing['hash'][:12]}, this shot {manifest['hash'][:12]}): pass --overwrite to replace them "
                f"or choose another output directory with -o"
            )
        for path in old_files:
            path.unlink(missing_ok=True)
        remove_progress(out_dir)
    if existing is None and not overwrite:
        strays = _shot_files(out_dir, manifest)
        if strays:
            raise RenderError(
                f"{str(out_dir)!r} holds frame files ({strays[0].name}, ...) but no manifest.json: pass "
                f"--overwrite to replace them or choose another output directory with -o"
            )
    if existing != manifest:
        write_manifest(out_dir, manifest)


def _progress_bar(total: int, *, quiet: bool) -> object:
    from tqdm import tqdm

    return tqdm(
        total=total, unit="frame", desc="render", disable=quiet or not sys.stderr.isatty(), dynamic_ncols=True
    )


class _Writer:
    """Encodes and writes frames on worker threads, at most 2 per worker in flight (memory stays flat).

    `write` turns (index, payload) into the written files' checksums; `done` is told of each frame logged.
    """

    def __init__(
        self,
        workers: int,
        write: Callable[[int, object], dict[str, str]],
        log: ProgressLog,
        done: Callable[[int], None] = lambda index: None,
    ) -> None:
        self._pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="flythrough-writer")
        self._limit = 2 * workers
        self._pending: collections.deque[tuple[int, Future]] = collections.deque()
        self._write, self._log, self._done = write, log, done

    def submit(self, index: int, payload: object) -> None:
        self._pending.append((index, self._pool.submit(self._write, index, payload)))
        while len(self._pending) > self._limit:
            self._finish_one()

    def _finish_one(self) -> None:
        index, future = self._pending.popleft()
        self._log.record(index, future.result())
        self._done(index)

    def __enter__(self) -> _Writer:
        return self

    def __exit__(self, kind: type[BaseException] | None, *exc_info: object) -> None:
        """Wait for every frame already rendered (they are whole) and log it; the first error wins."""
        try:
            while self._pending:
                try:
                    self._finish_one()
                except RenderError:
                    if kind is None:
                        raise
        finally:
            self._pool.shutdown(wait=True)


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
    quiet: bool = False,
    msaa: int = 4,
    workers: int = 1,
    platform: str | None = None,
    claim: bool = False,
    ray: RayOptions | None = None,
) -> RenderResult:
    """Render the frames of a shot into `out_dir`, skipping those already complete there.

    camera_to_world : (N, 4, 4) float poses of the whole shot; fov : (N,) or float, vertical, degrees.
    width, height : pixels of the output frames; pattern : frame file names, str.format with ``index``.
    frames : a slice string ("0:240:10") or range of the N frames; shard : "I/N" or (I, N), applied after.
    overwrite : render every asked frame anew (and clear another shot's frames from the directory).
    ssaa : supersampling factor (render at ssaa x size, box-filter down); msaa : GPU multisamples (0: off).
    alpha : RGBA frames with a transparent background; depth : None, "npy" (float32 scene units) or "png"
    (uint16, scale in the manifest), written under ``depth/``; near, far : fixed clip planes (None: automatic).
    claim : take frames one by one through claim files, so processes sharing `out_dir` split the work
    dynamically (:mod:`flythrough.claims`); ray : render on Ray actors instead of here
    (:mod:`flythrough.ray_executor`); this process alone writes the files either way.
    """
    poses, fovs = _validate(camera_to_world, fov, width=width, height=height, fps=fps, ssaa=ssaa, depth=depth)
    check_pattern(pattern)
    if not isinstance(workers, int) or workers < 1:
        raise InputError(f"workers={workers!r} must be a positive integer")
    if claim and (overwrite or ray is not None):
        raise InputError("claim: cannot be combined with overwrite (every claimant would clear the others' frames) "
                         "or with the Ray executor (its driver already hands frames out one by one)")
    count = len(poses)
    indices = select_frames(count, frames=frames, shard=shard)
    shard = as_shard(shard)
    near_planes, far_planes = clip_planes(scene.bounds, poses[:, :3, 3], near=near, far=far)
    out_dir = Path(out_dir).resolve()
    depth_layout = None if depth is None else _depth_layout(depth, pattern, far=float(far_planes.max()))
    layout = _Layout(out_dir=out_dir, pattern=pattern, width=int(width), height=int(height), depth=depth_layout)
    description = _description(scene, layout, count=count, ssaa=int(ssaa), msaa=msaa, alpha=alpha)
    shot = shot_hash(description, poses, fovs, near_planes, far_planes)
    manifest = make_manifest(
        shot=shot, description=description, poses=poses, fov=fovs, near=near_planes, far=far_planes, fps=float(fps)
    )

    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        if depth is not None:
            (out_dir / "depth").mkdir(exist_ok=True)
        with locked(out_dir):
            _prepare(out_dir, manifest, overwrite=overwrite)
            for directory in (out_dir, out_dir / "depth"):
                if directory.is_dir():
                    remove_stale_temps(directory)
        with ProgressLog(progress_path(out_dir, shard, claim=claim), shot) as log:
            todo, skipped = _triage(layout, indices, shot=shot, overwrite=overwrite, log=log)
            log.asked(indices.tolist(), to_render=len(todo))
            plan = FramePlan(layout, poses, fovs, near_planes, far_planes, ssaa=int(ssaa), msaa=msaa, alpha=alpha)
            if ray is not None:
                from flythrough.ray_executor import render_with_ray

                rendered, failed = render_with_ray(
                    scene, plan, todo, ray, log=log, quiet=quiet, progress=_progress_bar, writer=_Writer
                )
            else:
                with contextlib.ExitStack() as stack:
                    claims = stack.enter_context(FrameClaims(out_dir / STATE_DIR)) if claim else None
                    rendered = _render(
                        scene, plan, todo, log=log, quiet=quiet, workers=workers, platform=platform, claims=claims
                    )
                failed = []
    except OSError as error:
        raise RenderError(f"cannot write to {str(out_dir)!r}: {error.strerror or error}") from error
    skipped = [i for i in [*skipped, *todo] if i not in set(rendered) | set(failed)] if claim else skipped
    return RenderResult(out_dir=out_dir, rendered=tuple(rendered), skipped=tuple(skipped), failed=tuple(failed))


def _triage(
    layout: _Layout, indices: np.ndarray, *, shot: str, overwrite: bool, log: ProgressLog
) -> tuple[list[int], list[int]]:
    """Split the asked frames into those to render and those already complete (logging newly verified ones)."""
    if overwrite:
        return [int(i) for i in indices], []
    recorded = recorded_checksums(layout.out_dir, shot)
    todo, skipped = [], []
    for index in (int(i) for i in indices):
        checksums = layout.complete(index, recorded.get(index))
        if checksums is None:
            todo.append(index)
        else:
            skipped.append(index)
            if index not in recorded:
                log.record(index, checksums)
    return todo, skipped


def _render(
    scene: Scene,
    plan: FramePlan,
    todo: list[int],
    *,
    log: ProgressLog,
    quiet: bool,
    workers: int,
    platform: str | None,
    claims: FrameClaims | None,
) -> list[int]:
    """Render `todo` in this process: GL here, encoding and writing on `workers` threads. Returns the frames
    this process rendered: all of `todo`, or with `claims` those it claimed (the others are other processes')."""
    if not todo:
        return []
    plan.prepare(scene)
    rendered: list[int] = []
    release = claims.release if claims is not None else lambda index: None

    def write(index: int, frame: object) -> dict[str, str]:
        return store_frame(plan.layout, index, plan.encode(frame))

    with (
        plan.offscreen(platform) as gl,
        _Writer(workers, write, log, done=release) as writer,
        _progress_bar(len(todo), quiet=quiet) as bar,
    ):
        for index in todo if claims is None else _claimed(todo, claims, plan.layout):
            writer.submit(index, plan.render(scene, gl, index))
            rendered.append(index)
            bar.update()
    return rendered


def _claimed(todo: list[int], claims: FrameClaims, layout: _Layout, poll: float = 0.2) -> Iterator[int]:
    """The frames of `todo` this process gets to render: claimed ones in order, then, once the first pass is
    done, those other processes held, as their claims go stale (their claimant died) without a finished frame."""
    waiting = []
    for index in todo:
        if claims.acquire(index):
            if layout.complete(index, None) is None:  # finished by another process since the triage
                yield index
                continue
            claims.release(index)
        else:
            waiting.append(index)
    while waiting:
        still = []
        for index in waiting:
            if claims.owner(index) is None and layout.complete(index, None) is not None:
                continue  # its claimant finished it
            if claims.acquire(index):
                if layout.complete(index, None) is None:
                    yield index
                    continue
                claims.release(index)
            else:
                still.append(index)
        waiting = still
        if waiting:
            time.sleep(poll)

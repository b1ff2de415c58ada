"""Poses + scene -> numbered PNG frames on disk: resumable, shardable, encoding overlapped with rendering.

One offscreen renderer per call renders every frame asked for; a writer thread encodes and writes the previous
frames meanwhile (OpenCV's PNG encoder releases the GIL). Before rendering, the output directory's manifest is
checked under a lock: a directory of another shot is refused (or, with ``overwrite``, cleared); frames already
complete (their sha256 as logged, or else a whole PNG of the right size) are skipped.
"""

from __future__ import annotations

import collections
import hashlib
import os
import sys
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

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

DEPTH_FORMATS = ("npy", "png")
DEFAULT_PATTERN = "frame_{index:06d}.png"
_DEPTH_COUNTS = 65535  # 16-bit depth PNGs: counts, 0 meaning nothing was hit


@dataclass(frozen=True)
class RenderResult:
    """What a call rendered: the output directory, the frames rendered and those found complete."""

    out_dir: Path
    rendered: tuple[int, ...]
    skipped: tuple[int, ...]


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


def _encode(frame: Frame, layout: _Layout, ssaa: int, alpha: bool) -> dict[str, bytes]:
    """The bytes of each file of one frame."""
    data = {"color": encode_png(_downsample(frame.color, ssaa, alpha=alpha))}
    if layout.depth is not None:
        depth = frame.depth[ssaa // 2 :: ssaa, ssaa // 2 :: ssaa]
        if layout.depth["format"] == "npy":
            data["depth"] = encode_npy(np.ascontiguousarray(depth, dtype=np.float32))
        else:
            counts = np.clip(np.rint(depth / layout.depth["scale"]), 0, _DEPTH_COUNTS).astype(np.uint16)
            data["depth"] = encode_png(counts)
    return data


def _write(index: int, frame: Frame, layout: _Layout, ssaa: int, alpha: bool) -> dict[str, str]:
    """Encode and atomically write one frame's files; returns their sha256."""
    checksums = {}
    for kind, data in _encode(frame, layout, ssaa, alpha).items():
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
    """Encodes and writes frames on worker threads, at most 2 per worker in flight (memory stays flat)."""

    def __init__(self, workers: int, write: Callable[[int, Frame], dict[str, str]], log: ProgressLog) -> None:
        self._pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="flythrough-writer")
        self._limit = 2 * workers
        self._pending: collections.deque[tuple[int, Future]] = collections.deque()
        self._write, self._log = write, log

    def submit(self, index: int, frame: Frame) -> None:
        self._pending.append((index, self._pool.submit(self._write, index, frame)))
        while len(self._pending) > self._limit:
            self._finish_one()

    def _finish_one(self) -> None:
        index, future = self._pending.popleft()
        self._log.record(index, future.result())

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
) -> RenderResult:
    """Render the frames of a shot into `out_dir`, skipping those already complete there.

    camera_to_world : (N, 4, 4) float poses of the whole shot; fov : (N,) or float, vertical, degrees.
    width, height : pixels of the output frames; pattern : frame file names, str.format with ``index``.
    frames : a slice string ("0:240:10") or range of the N frames; shard : "I/N" or (I, N), applied after.
    overwrite : render every asked frame anew (and clear another shot's frames from the directory).
    ssaa : supersampling factor (render at ssaa x size, box-filter down); msaa : GPU multisamples (0: off).
    alpha : RGBA frames with a transparent background; depth : None, "npy" (float32 scene units) or "png"
    (uint16, scale in the manifest), written under ``depth/``; near, far : fixed clip planes (None: automatic).
    """
    poses, fovs = _validate(camera_to_world, fov, width=width, height=height, fps=fps, ssaa=ssaa, depth=depth)
    check_pattern(pattern)
    if not isinstance(workers, int) or workers < 1:
        raise InputError(f"workers={workers!r} must be a positive integer")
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
        with ProgressLog(progress_path(out_dir, shard), shot) as log:
            todo, skipped = _triage(layout, indices, shot=shot, overwrite=overwrite, log=log)
            log.asked(indices.tolist(), to_render=len(todo))
            _render(
                scene, layout, todo, poses, fovs, near_planes, far_planes,
                log=log, quiet=quiet, ssaa=int(ssaa), msaa=msaa, alpha=alpha, workers=workers, platform=platform,
            )
    except OSError as error:
        raise RenderError(f"cannot write to {str(out_dir)!r}: {error.strerror or error}") from error
    return RenderResult(out_dir=out_dir, rendered=tuple(todo), skipped=tuple(skipped))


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
    layout: _Layout,
    todo: list[int],
    poses: np.ndarray,
    fovs: np.ndarray,
    near: np.ndarray,
    far: np.ndarray,
    *,
    log: ProgressLog,
    quiet: bool,
    ssaa: int,
    msaa: int,
    alpha: bool,
    workers: int,
    platform: str | None,
) -> None:
    if not todo:
        return
    scene.pyrender.bg_color = np.append(np.asarray(scene.pyrender.bg_color)[:3], 0.0 if alpha else 1.0)

    def write(index: int, frame: Frame) -> dict[str, str]:
        return _write(index, frame, layout, ssaa, alpha)

    aspect = layout.width / layout.height
    with (
        Offscreen(layout.width * ssaa, layout.height * ssaa, msaa=msaa, platform=platform, pixel_scale=ssaa) as gl,
        _Writer(workers, write, log) as writer,
        _progress_bar(len(todo), quiet=quiet) as bar,
    ):
        for index in todo:
            scene.set_camera(poses[index], fov=fovs[index], near=near[index], far=far[index], aspect=aspect)
            writer.submit(index, gl.render(scene.pyrender, alpha=alpha, depth=layout.depth is not None))
            bar.update()

"""The dataset step of ``flythrough render --dataset``: after the colour frames, the asked passes (depth, normals,
instance masks) of every frame beside them, then ``transforms.json`` of the frames that are complete.

The passes come from :class:`flythrough.render.passes.PassScene` in an offscreen context of their own at the output
size without multisampling, so every value is the pixel centre's (never a blend of two surfaces). They show the
world of each frame's centre sample, as the colour frame's depth map does: the production's camera, its
moving objects' transforms and the colour frames' own clip planes (:func:`~flythrough.run.driver.frame_clip_planes`).

Like the frames, the passes are rendered by an executor and written by this process alone, through the directory's
owner :class:`~flythrough.output.directory.RenderDirectory`: here (:class:`LocalPasses`) or on the Ray actors that
rendered the frames (:class:`PassActor`); with ``claim``, processes sharing the directory split them through claim
files. A rerun skips the pass files already whole for the same shot and options (kept in ``.flythrough/dataset.json``;
other ones are removed first, under the directory's lock, and refused while another process writes them), and
``transforms.json`` is rewritten under that lock from the manifest, listing every frame whose files are all on disk,
so shards finishing together never drop each other's frames.
"""

from __future__ import annotations

import contextlib
import json
from collections.abc import Callable, Iterable, Iterator, Mapping, Sized
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from flythrough.animation.lens import Lens
from flythrough.errors import InputError, RenderError, quoted
from flythrough.export.choices import DATASETS
from flythrough.export.dataset import (
    DEPTH_UNIT,
    DatasetFrame,
    depth_file,
    depth_unit,
    legend,
    mask_png,
    normals_file,
    point_cloud_ply,
    transforms,
    world_turn,
)
from flythrough.gl.offscreen import Offscreen
from flythrough.limits import MAX_SEED_POINTS, MAX_STATE_BYTES
from flythrough.output.directory import RenderDirectory
from flythrough.output.files import npy_complete, png_complete
from flythrough.output.manifest import STATE_DIR
from flythrough.render.job import EncodedFrame
from flythrough.render.passes import PassScene, instance_names
from flythrough.run.claims import FrameClaims, claimed_batches
from flythrough.run.driver import frame_clip_planes
from flythrough.run.pipeline import Production
from flythrough.run.ray import FrameActor, RayExecutor
from flythrough.safeio import private_dir, read_regular
from flythrough.scene.scene import Scene

TRANSFORMS = "transforms.json"
POINTS = "sparse_pc.ply"
LEGEND = "masks/legend.json"
_STATE = f"{STATE_DIR}/dataset.json"  # the shot hash and options the pass files were made for
_BUSY = "dataset-busy"  # held (shared) by every process writing passes of that state
_CLAIMS = "dataset"  # .flythrough/dataset/claims/: the passes' claims (--claim)
_FOLDERS = {"depth": "depths", "normal": "normals", "mask": "masks"}


@dataclass(frozen=True)
class DatasetOptions:
    """What the set holds: ``kind`` "nerfstudio" or "instant-ngp"; depth files ("npy" or "png", None: none) of
    ``depth_kind`` ("z" or "ray"), normals ("png" or "npy"), masks; split (train, val, test) fractions or None;
    points: seed points on the surfaces (nerfstudio's ply_file_path) or None."""

    kind: str
    depth: str | None = None
    depth_kind: str = "z"
    normals: str | None = None
    masks: bool = False
    split: tuple[float, float, float] | None = None
    points: int | None = None

    def __post_init__(self) -> None:
        if self.points is not None and not 1 <= self.points <= MAX_SEED_POINTS:  # refused before any frame
            raise InputError(f"--points {self.points}: a set takes 1 to {MAX_SEED_POINTS:,} seed points")

    def files(self, stem: str) -> dict[str, str]:
        """{kind: name} of the pass files of the frame whose colour file has this stem."""
        files = {}
        if self.depth:
            files["depth"] = f"{_FOLDERS['depth']}/{stem}.{self.depth}"
        if self.normals:
            files["normal"] = f"{_FOLDERS['normal']}/{stem}.{self.normals}"
        if self.masks:
            files["mask"] = f"{_FOLDERS['mask']}/{stem}.png"
        return files


@dataclass(frozen=True)
class DatasetResult:
    path: Path
    listed: int
    total: int
    unit: float


def check_dataset_lens(lens: Lens) -> None:
    """Refuse a lens a training set cannot hold: transforms.json gets pinhole intrinsics and the depth, normal and
    mask passes are pinhole renders, so any other projection (or a distortion) would mislabel every pixel."""
    if lens.pinhole:
        return
    field, what = lens.spec_field
    raise InputError(f"{field}: --dataset writes pinhole cameras only (transforms.json's intrinsics and the depth, "
                     f"normal and mask passes), not {what}; render the set with a plain perspective camera")


@dataclass(frozen=True)
class PassJob:
    """Everything needed to render the passes of any frame (plain values, so it can be shipped to a Ray actor).

    poses : (N, 4, 4) camera-to-world; fov, near, far : (N,) the colour frames' (degrees, scene units);
    objects : moving object name -> (N, 4, 4) its transform at each frame's own time (the centre sample);
    unit : scene units per depth file unit; up : the spec's world up (normals are turned like the poses).
    """

    scene: Scene
    poses: np.ndarray
    fov: np.ndarray
    near: np.ndarray
    far: np.ndarray
    width: int
    height: int
    options: DatasetOptions
    unit: float
    up: tuple[float, ...]
    objects: Mapping[str, np.ndarray] = field(default_factory=dict)
    platform: str | None = None


class PassRenderer:
    """One offscreen context of the output size without multisampling and the job's id scene: the encoded pass
    files of any frame (a context manager)."""

    def __init__(self, job: PassJob) -> None:
        self.job = job
        self.passes = PassScene(job.scene)
        self.turn = world_turn(job.up)
        self._gl = Offscreen(job.width, job.height, msaa=0, platform=job.platform)

    def __enter__(self) -> PassRenderer:
        self._gl.__enter__()
        return self

    def __exit__(self, *exc_info: object) -> None:
        self._gl.__exit__(*exc_info)

    def files(self, index: int) -> dict[str, bytes]:
        """{kind: bytes} of frame ``index``'s pass files, the moving objects where the frame has them."""
        job, options = self.job, self.job.options
        frame = self.passes.render(self._gl, job.poses[index], fov=float(job.fov[index]), near=float(job.near[index]),
                                   far=float(job.far[index]), depth_kind=options.depth_kind,
                                   objects={name: transform[index] for name, transform in job.objects.items()})
        encoded = {}
        if options.depth:
            encoded["depth"] = depth_file(frame.depth, job.unit, options.depth)
        if options.normals:
            encoded["normal"] = normals_file(frame.normal, self.turn, options.normals)
        if options.masks:
            encoded["mask"] = mask_png(frame.instance, len(self.passes.names))
        return encoded


class LocalPasses:
    """Renders the passes in this process (the executor of a local, sharded or claiming render)."""

    def frames(self, job: PassJob, indices: Iterable[int]) -> Iterator[EncodedFrame]:
        if isinstance(indices, Sized) and len(indices) == 0:
            return
        with PassRenderer(job) as renderer:
            for index in indices:
                yield index, renderer.files(index)


class PassActor(FrameActor):
    """A Ray actor rendering the passes of a :class:`PassJob` (the frames' actor, with another renderer)."""

    def _setup(self, job: PassJob) -> None:
        self._renderer = PassRenderer(job).__enter__()

    def _encode(self, index: int) -> dict[str, bytes]:
        return self._renderer.files(index)


def pass_executor(executor: object | None) -> object:
    """Where the passes are rendered: on Ray actors when the frames were (a :class:`RayExecutor`), else here."""
    if isinstance(executor, RayExecutor):
        return RayExecutor(executor.options, quiet=executor.quiet, verbose=executor.verbose, actor=PassActor)
    return LocalPasses()


def write_dataset(
    scene: Scene,
    production: Production,
    *,
    options: DatasetOptions,
    out_dir: Path,
    indices: list[int],
    overwrite: bool = False,
    executor: object | None = None,
    claim: bool = False,
) -> DatasetResult:
    """Render the passes of frames ``indices`` (missing or stale ones) and rewrite transforms.json.

    The production's poses and moving objects, and the colour frames' clip planes, give every pass; its spec gives
    the world up. executor : the colour frames' (None: local; a Ray executor renders the passes on its actors);
    claim : claim each frame's passes first, as ``render --claim`` claims the frames.
    """
    if options.kind not in DATASETS:
        raise ValueError(f"dataset kind {options.kind!r}: expected one of {DATASETS}")
    check_dataset_lens(production.lens)
    directory = RenderDirectory(out_dir)
    poses, fovs, count = production.camera_to_world, production.fov, len(production)
    width, height, pattern, up = production.width, production.height, production.pattern, production.shot.scene.up
    near_planes, far_planes = frame_clip_planes(scene, production)
    unit = depth_unit(float(far_planes.max())) if options.depth == "png" else DEPTH_UNIT
    files = [options.files(Path(pattern.format(index=i)).stem) for i in range(count)]

    def whole(index: int) -> bool:
        return all(_whole(directory, name, width, height) for name in files[index].values())

    state = {"shot": None, "options": asdict(options), "unit": unit}
    names = instance_names(scene)
    with contextlib.ExitStack() as stack:
        with directory.locked():
            state["shot"] = (directory.read_manifest() or {}).get("hash")
            stale = _read_state(directory) != json.loads(json.dumps(state))
            if stale:
                _reset(directory, files, state)
            for kind in files[0]:
                directory.tidy(_FOLDERS[kind])
            if options.masks:
                directory.write(LEGEND, legend(names))
            stack.enter_context(directory.holding(_BUSY))
            stack.enter_context(directory.holding("busy"))  # a render of another shot waits for this one too
        todo = [i for i in indices if stale or overwrite or not whole(i)]
        if files[0]:
            job = PassJob(scene=scene, poses=poses, fov=fovs, near=near_planes, far=far_planes, width=int(width),
                          height=int(height), options=options, unit=unit, up=tuple(up),
                          objects={name: np.asarray(t, dtype=np.float64) for name, t in production.objects.items()})
            _render(directory, job, todo, files, executor=pass_executor(executor), claim=claim, done=whole)
        if options.points and (stale or overwrite or not directory.has(POINTS)):
            directory.write(POINTS, point_cloud_ply(scene.meshes, options.points, up=up))
        with directory.locked():
            manifest = directory.read_manifest()
            if manifest is None or manifest["hash"] != state["shot"]:
                raise RenderError(f"{quoted(str(directory.path))}: another shot's render replaced the frames while "
                                  f"the dataset was written; render the dataset again")
            present = directory.present_frames(manifest)
            complete = [i for i in sorted(present) if all(directory.has(name) for name in files[i].values())]
            frames = [DatasetFrame(index=i, file_path=pattern.format(index=i), camera_to_world=poses[i],
                                   fov=float(fovs[i]), **files[i]) for i in complete]
            data = transforms(options.kind, frames, width=width, height=height, up=up,
                              bounds=scene.swept_bounds(production.objects), depth_kind=options.depth_kind, unit=unit,
                              split=options.split, mask_legend=LEGEND if options.masks else None,
                              ply_file_path=POINTS if options.points else None)
            path = directory.write(TRANSFORMS, json.dumps(data, indent=1) + "\n")
    return DatasetResult(path=path, listed=len(frames), total=count, unit=unit)


def _reset(directory: RenderDirectory, files: list[dict[str, str]], state: dict) -> None:
    """Under the lock: make the directory's pass files this state's (another shot's or other options' are
    removed, none of them may be listed as this set's), refused while another process writes passes."""
    if directory.held(_BUSY):
        raise RenderError(f"{quoted(str(directory.path))} is being written as a dataset of another shot or with "
                          f"other options by another process; wait for it or choose another -o")
    directory.remove(TRANSFORMS)
    for frame in files:
        for name in frame.values():
            directory.remove(name)
    directory.write(_STATE, json.dumps(state, indent=1) + "\n")


def _render(directory: RenderDirectory, job: PassJob, todo: list[int], files: list[dict[str, str]], *,
            executor: object, claim: bool, done: Callable[[int], bool]) -> None:
    """Render the passes of ``todo`` on ``executor`` and write them (each frame's claimed first with ``claim``)."""
    with contextlib.ExitStack() as stack:
        batches: Iterable[Iterable[int]] = [todo]
        if claim:
            claims = stack.enter_context(FrameClaims(private_dir(directory.state / _CLAIMS)))
            batches = claimed_batches(todo, claims, done=done)
        for batch in batches:
            for index, encoded in executor.frames(job, batch):
                for kind, data in encoded.items():
                    directory.write(files[index][kind], data)
                if claim:
                    claims.release(index)


def _whole(directory: RenderDirectory, name: str, width: int, height: int) -> bool:
    if not directory.has(name):
        return False
    path = directory.named(name)
    if path.suffix == ".npy":
        return npy_complete(path, (height, width))
    return png_complete(path, width, height)


def _read_state(directory: RenderDirectory) -> dict | None:
    """The state the pass files were made for; None when there is none or it is not valid JSON (the set is then
    remade). A state that is not a regular file of at most MAX_STATE_BYTES is an InputError naming it."""
    try:
        state = json.loads(read_regular(directory.named(_STATE), "dataset state", limit=MAX_STATE_BYTES))
    except FileNotFoundError:
        return None
    except InputError:
        raise
    except (OSError, ValueError, RecursionError):  # unreadable or not JSON (UnicodeDecodeError too)
        return None
    return state if isinstance(state, dict) else None

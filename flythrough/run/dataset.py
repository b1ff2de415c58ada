"""The dataset step of ``flythrough render --dataset``: after the colour frames, the asked passes (depth, normals,
instance masks) of every frame beside them, then ``transforms.json`` of the frames that are complete.

The passes come from :class:`flythrough.render.passes.PassScene` in an offscreen context of their own at the output size
without multisampling, so every value is the pixel centre's (never a blend of two surfaces). Pass files are
written atomically; a rerun skips those already whole for the same shot (the manifest's hash and the options are
kept in ``.flythrough/dataset.json``), so shards and resumed renders fill a dataset like they fill the frames.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from flythrough.errors import InputError
from flythrough.export.choices import DATASETS
from flythrough.export.dataset import (
    DatasetFrame,
    depth_png,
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
from flythrough.render.passes import PassScene
from flythrough.run.pipeline import Production
from flythrough.safeio import confine, private_dir, read_regular, regular_file, write_atomic
from flythrough.scene.clip import clip_planes
from flythrough.scene.load import scene_meshes
from flythrough.scene.scene import Scene

TRANSFORMS = "transforms.json"
POINTS = "sparse_pc.ply"
_STATE = f"{STATE_DIR}/dataset.json"  # the shot hash and options the pass files were made for
_LOCK = "dataset-lock"  # held while the set's state is decided and while transforms.json is listed
_FOLDERS = {"depth": "depths", "normal": "normals", "mask": "masks"}


@dataclass(frozen=True)
class DatasetOptions:
    """What the set holds: ``kind`` "nerfstudio" or "instant-ngp"; depth ("z" or "ray" kind), normals ("png" or
    "npy"), masks; split (train, val, test) fractions or None; points: seed points on the surfaces (nerfstudio's
    ply_file_path) or None."""

    kind: str
    depth: bool = False
    depth_kind: str = "z"
    normals: str | None = None
    masks: bool = False
    split: tuple[float, float, float] | None = None
    points: int | None = None

    def __post_init__(self) -> None:
        if self.points is not None and not 1 <= self.points <= MAX_SEED_POINTS:  # refused before any frame
            raise InputError(f"--points {self.points}: a set takes 1 to {MAX_SEED_POINTS:,} seed points")


@dataclass(frozen=True)
class DatasetResult:
    path: Path
    listed: int
    total: int
    unit: float


def write_dataset(
    scene: Scene,
    production: Production,
    *,
    options: DatasetOptions,
    out_dir: Path,
    indices: list[int],
    overwrite: bool = False,
    place: Callable[[int], None] | None = None,
) -> DatasetResult:
    """Render the passes of frames ``indices`` (missing or stale ones) and write transforms.json.

    The production's poses, clip planes and clearance are the colour frames' (the same planes, so the passes see
    what the frames show); its spec gives the world up and the scene (for the seed points). place : puts the
    scene's moving nodes where frame i has them (the passes follow the scene's nodes), None for a static scene.
    """
    if options.kind not in DATASETS:
        raise ValueError(f"dataset kind {options.kind!r}: expected one of {DATASETS}")
    out_dir = Path(out_dir)
    poses, fovs = production.camera_to_world, production.fov
    width, height, pattern = production.width, production.height, production.pattern
    spec = production.shot.scene
    up, scene_source = spec.up, spec.builtin or spec.mesh
    near_planes, far_planes = clip_planes(scene.bounds, poses[:, :3, 3], near=production.near, far=production.far,
                                          clearance=production.clearance, fov=fovs, aspect=width / height)
    unit = depth_unit(float(far_planes.max()))
    stem = [Path(pattern.format(index=i)).stem for i in range(len(poses))]

    def pass_files(index: int) -> dict[str, str]:
        files = {}
        if options.depth:
            files["depth"] = f"{_FOLDERS['depth']}/{stem[index]}.png"
        if options.normals:
            files["normal"] = f"{_FOLDERS['normal']}/{stem[index]}.{options.normals}"
        if options.masks:
            files["mask"] = f"{_FOLDERS['mask']}/{stem[index]}.png"
        return files

    directory = RenderDirectory(out_dir)
    state = {"shot": (directory.read_manifest() or {}).get("hash"), "options": asdict(options), "unit": unit}
    with directory.locked(_LOCK):  # shards decide in turn: the first of a new shot clears, the others see its state
        same = _read_state(out_dir) == json.loads(json.dumps(state))
        if not same:  # another shot's or other options' pass files: none of them may be listed as this set's
            asked = set(indices)
            for index in (i for i in range(len(poses)) if i not in asked):
                for name in pass_files(index).values():
                    confine(out_dir, name).unlink(missing_ok=True)
            write_atomic(out_dir / _STATE, (json.dumps(state, indent=1) + "\n").encode())
    # --overwrite remakes this run's own frames only: other shards' files for the same shot and options stay
    redo = overwrite or not same
    todo = [i for i in indices if redo or not all(_whole(confine(out_dir, f), width, height)
                                                  for f in pass_files(i).values())]
    if pass_files(0):
        for kind in pass_files(0):
            private_dir(out_dir / _FOLDERS[kind])
        names = _render_passes(scene, todo, poses, fovs, near_planes, far_planes, out_dir=out_dir, width=width,
                               height=height, options=options, unit=unit, files=pass_files, up=up, place=place)
        if options.masks:
            write_atomic(out_dir / _FOLDERS["mask"] / "legend.json", legend(names).encode())

    ply = None
    if options.points:
        ply = POINTS
        if redo or not regular_file(out_dir / POINTS):
            write_atomic(out_dir / POINTS, point_cloud_ply(scene_meshes(scene_source), options.points, up=up))
    # Listed, from what is on disk under the lock (so the last shard to finish lists every shard's frames):
    # every frame whose files are all there, regular files (written atomically, so present means whole; a
    # symlink planted in their place, leading anywhere, is not this set's file).
    path = out_dir / TRANSFORMS
    with directory.locked(_LOCK):
        complete = [i for i in range(len(poses)) if all(regular_file(confine(out_dir, f))
                                                        for f in (pattern.format(index=i), *pass_files(i).values()))]
        frames = [DatasetFrame(index=i, file_path=pattern.format(index=i), camera_to_world=poses[i],
                               fov=float(fovs[i]), **pass_files(i)) for i in complete]
        data = transforms(options.kind, frames, width=width, height=height, up=up, bounds=scene.bounds,
                          depth_kind=options.depth_kind, unit=unit, split=options.split,
                          mask_legend=f"{_FOLDERS['mask']}/legend.json" if options.masks else None,
                          ply_file_path=ply)
        write_atomic(path, (json.dumps(data, indent=1) + "\n").encode())
    return DatasetResult(path=path, listed=len(frames), total=len(poses), unit=unit)


def _render_passes(
    scene: Scene, todo: list[int], poses: np.ndarray, fovs: np.ndarray, near: np.ndarray, far: np.ndarray, *,
    out_dir: Path, width: int, height: int, options: DatasetOptions, unit: float, files, up: tuple[float, ...],
    place: Callable[[int], None] | None,
) -> list[str]:
    """Render and write the pass files of frames ``todo``; returns the instance names (id -> node)."""
    passes = PassScene(scene)
    if not todo:
        return passes.names
    turn = world_turn(up)
    with Offscreen(width, height, msaa=0) as gl:
        for index in todo:
            if place is not None:
                place(index)
            frame = passes.render(gl, poses[index], fov=float(fovs[index]), near=float(near[index]),
                                  far=float(far[index]), depth_kind=options.depth_kind)
            encoded = {
                "depth": lambda f=frame: depth_png(f.depth, unit),
                "normal": lambda f=frame: normals_file(f.normal, turn, options.normals),
                "mask": lambda f=frame: mask_png(f.instance, len(passes.names)),
            }
            for kind, name in files(index).items():
                write_atomic(confine(out_dir, name), encoded[kind]())
    return passes.names


def _whole(path: Path, width: int, height: int) -> bool:
    if path.suffix == ".npy":
        return npy_complete(path, (height, width))
    return png_complete(path, width, height)


def _read_state(out_dir: Path) -> dict | None:
    """The state the pass files were made for; None when there is none or it is not valid JSON (the set is then
    remade). A state that is not a regular file of at most MAX_STATE_BYTES is an InputError naming it."""
    try:
        state = json.loads(read_regular(out_dir / _STATE, "dataset state", limit=MAX_STATE_BYTES))
    except FileNotFoundError:
        return None
    except InputError:
        raise
    except (OSError, ValueError, RecursionError):  # unreadable or not JSON (UnicodeDecodeError too)
        return None
    return state if isinstance(state, dict) else None

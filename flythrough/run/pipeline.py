"""The one pipeline: a spec -> the shot, ready to film (:class:`Production`) -> every consumer.

spec -> paced :class:`~flythrough.spec.shot.Shot` -> the scene's geometry, read once -> one collider and each
moving object's geometry in its own frame -> camera poses (a sampler's clearance filter gets that collider; it
never reads a file), object transforms and exposure samples -> the scene checks, with the same collider and the
objects' transforms at every time the checks sample (:func:`~flythrough.checks.sampling.fine_times`).
``render``, ``validate``, ``poses``, ``preview``, ``edit``, the dataset writer and every executor read the
:class:`Production`; none of them evaluates curves, places objects or loads geometry on its own, so what one of
them sees every other sees too.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from flythrough.animation.camera import Poses, ortho_heights, poses_in_shot, shot_poses
from flythrough.animation.exposure import Exposure, check_ssaa, shot_exposure, still_exposure
from flythrough.animation.lens import PINHOLE, Lens, face_size, lens_of
from flythrough.animation.objects import exposure_objects, object_transforms
from flythrough.animation.turning import TurnReport, turn_report
from flythrough.checks.clearance import clearance_filter
from flythrough.checks.collide import Collider
from flythrough.checks.geometry import Geometry, cached_geometry, geometry_key, object_geometry_local, scene_geometry
from flythrough.checks.moving import MovingObject
from flythrough.checks.sampling import fine_times
from flythrough.checks.scene_checks import SceneCheck, check_shot
from flythrough.errors import InputError
from flythrough.limits import MAX_FRAMES
from flythrough.pattern import DEFAULT_PATTERN
from flythrough.scene.load import file_content, read_mesh, source_scene
from flythrough.scene.nodes import ObjectGeometry, object_geometry, static_scene
from flythrough.spec import Shot


@dataclass(frozen=True)
class Production:
    """The shot, ready to film: the world at every frame and at every sample of its exposure.

    poses : every frame's camera (its centre sample: the pose its depth map and manifest entry record).
    objects : name -> (N, 4, 4) world transform of each animated object at the frames; the exposure carries
    them at every sample's own time. exposure : the K samples of every frame (pose, fov, lens, focus, time).
    clearance : (N,) each camera's distance to the static scene and every moving object (None: not measured),
    which lets the automatic near plane come that close; near, far : fixed clip planes from the spec (None: automatic).
    shot, written, check : the spec as flown and as written, its scene checks (None when filmed from bare poses).
    lens : the camera's projection (intrinsics beside the per-frame fov); ortho_height : (N,) the height an
    orthographic camera's frame spans at every frame, scene units (None for other projections).
    """

    poses: Poses
    exposure: Exposure
    width: int
    height: int
    fps: float = 30.0
    pattern: str = DEFAULT_PATTERN
    objects: Mapping[str, np.ndarray] = field(default_factory=dict)
    clearance: np.ndarray | None = None
    near: float | None = None
    far: float | None = None
    shot: Shot | None = None
    written: Shot | None = None
    check: SceneCheck | None = None
    lens: Lens = PINHOLE
    ortho_height: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.poses)

    @cached_property
    def turns(self) -> TurnReport | None:
        """The view's turn rate at every frame and what it breaks (None for a sampler's views or bare poses);
        computed when first asked, as it costs a rig evaluation per frame."""
        if self.shot is None or self.shot.path.sampler is not None:
            return None
        return turn_report(self.shot, written=self.written)

    @property
    def camera_to_world(self) -> np.ndarray:
        """(N, 4, 4) every frame's camera-to-world pose."""
        return self.poses.camera_to_world

    @property
    def fov(self) -> np.ndarray:
        """(N,) every frame's vertical field of view, degrees."""
        return self.poses.fov

    @classmethod
    def of_poses(
        cls,
        camera_to_world: np.ndarray,
        fov: np.ndarray | float,
        *,
        width: int,
        height: int,
        fps: float = 30.0,
        ssaa: int = 1,
        exposure: Exposure | None = None,
        **fields: object,
    ) -> Production:
        """A production of bare poses (N, 4, 4) and fovs (N,) or one fov, degrees: frame i at i / fps seconds,
        each a still exposure of ``ssaa x ssaa`` samples unless ``exposure`` is given (with its own ssaa)."""
        matrices = np.asarray(camera_to_world, dtype=np.float64)
        if matrices.ndim != 3 or matrices.shape[1:] != (4, 4) or len(matrices) == 0:
            raise InputError(f"camera_to_world has shape {matrices.shape}; expected (N, 4, 4) with N >= 1")
        if len(matrices) > MAX_FRAMES:
            raise InputError(f"{len(matrices)} frames; a shot has at most {MAX_FRAMES}")
        if not np.all(np.isfinite(matrices)):
            raise InputError("camera_to_world holds NaN or infinite values")
        fovs = np.broadcast_to(np.asarray(fov, dtype=np.float64), (len(matrices),)).copy()
        if not np.all((fovs > 0) & (fovs < 180)):
            raise InputError(f"fov must lie in (0, 180) degrees; got values from {fovs.min()} to {fovs.max()}")
        if exposure is None:
            exposure = still_exposure(matrices, fovs, ssaa=check_ssaa(ssaa))
        elif ssaa != 1 or len(exposure) != len(matrices):
            raise InputError(f"exposure of {len(exposure)} frames with ssaa={ssaa!r}: expected one per pose "
                             f"({len(matrices)}) and the supersampling in the exposure")
        if fields.get("ortho_height") is not None:  # an orthographic camera: every sample spans its frame's height
            heights = np.broadcast_to(np.asarray(fields["ortho_height"], dtype=np.float64), (len(matrices),)).copy()
            if not (np.isfinite(heights).all() and (heights > 0).all()):
                raise InputError("ortho_height must be positive scene units")
            fields["ortho_height"] = heights
            if exposure.ortho_height is None:
                exposure = dataclasses.replace(exposure, ortho_height=np.repeat(heights[:, None], exposure.samples,
                                                                                axis=1))
        position = matrices[:, :3, 3]
        poses = Poses(camera_to_world=matrices, fov=fovs, time=np.arange(len(matrices)) / fps, position=position,
                      look_at=position - matrices[:, :3, 2])
        return cls(poses=poses, exposure=exposure, width=width, height=height, fps=fps, **fields)


def world_at(shot: Shot, times: np.ndarray, *, rests: Mapping[str, np.ndarray]) -> tuple[Poses, dict[str, np.ndarray]]:
    """The world at any seconds (k,) in [0, duration] between the frames: the camera's poses (oriented as the
    frames are) and each animated object's (k, 4, 4) world transform from its ``rests`` transform. For drawing
    a shot more finely than its frames (the editor's curves, the frusta at the keys); films read :func:`produce`."""
    times = np.atleast_1d(np.asarray(times, dtype=np.float64))
    return poses_in_shot(shot, times), object_transforms(shot, times, rest=rests)


def produce(
    shot: Shot,
    *,
    written: Shot | None = None,
    meshes: object = None,
    rests: Mapping[str, np.ndarray] | None = None,
    moving: Sequence[ObjectGeometry] | None = None,
    size: tuple[int, int] | None = None,
    ssaa: int = 1,
    draft: bool = False,
    content: str | None = None,
) -> Production:
    """The shot ready to film: ``shot`` as flown (see :func:`~flythrough.animation.turning.paced`), ``written``
    as the spec gives it (for the re-pacing note).

    meshes : the scene's static geometry (a trimesh.Scene) when already loaded, else it is read here, once
    (and not at all when its collision geometry is in the user's cache); content : its content hash (the
    loaded scene's, :attr:`Scene.content`), the key of that cache;
    rests : the animated objects' rest transforms by name (read from the scene file when None);
    moving : the animated objects' geometry (read from the scene file when None and the shot has objects);
    size : (width, height) of the frames (default the spec's); ssaa, draft : the exposure's sampling.
    """
    lens, (width, height) = lens_of(shot.camera), size or (shot.output.width, shot.output.height)
    if lens.resampled and lens.projection != "perspective":  # cube faces: a derived size, checked before any read
        face_size(lens, *lens.eye_size(width, height))
    source = shot.scene.mesh if shot.scene.mesh is not None else shot.scene.builtin
    processed = meshes is not None  # a scene loaded by the caller had trimesh's clean-up; one read here does not
    if shot.objects and (meshes is None or moving is None):  # the scene file, read once (clean-up skipped)
        loaded = source_scene(source, process=False)[0]
        found, animated = object_geometry(loaded, shot.objects, read=read_mesh)
        meshes = meshes if meshes is not None else static_scene(loaded, animated)
        moving = found if moving is None else moving
    if rests is None:
        rests = {item.name: item.rest for item in moving or ()}
    radius = 0.5 * (shot.scene.point_size_world or 0.0)
    geometry = _geometry(shot, source, meshes, content, processed=processed, point_radius=radius)
    collider = Collider(geometry)
    bodies = _moving_objects(shot, moving or (), rests, point_radius=radius)
    poses = shot_poses(shot, keep=clearance_filter(shot, collider, bodies))
    objects = object_transforms(shot, poses.time, rest=rests)
    exposure = shot_exposure(shot, poses=poses, ssaa=ssaa, draft=draft)
    if objects:  # moving objects are where they are at each sample's own time
        exposure = dataclasses.replace(exposure, objects=exposure_objects(shot, exposure.time, poses.time, rest=rests))
    check = check_shot(shot, geometry, collider=collider, poses=poses, aspect=width / height, objects=bodies)
    return Production(
        poses=poses, exposure=exposure, width=width, height=height, fps=shot.output.fps, pattern=shot.output.pattern,
        objects=objects, clearance=check.frame_clearance, near=shot.camera.near, far=shot.camera.far, shot=shot,
        written=written, check=check, lens=lens, ortho_height=ortho_heights(shot, poses.time),
    )  # fmt: skip


def _geometry(shot: Shot, source: object, meshes: object, content: str | None, *, processed: bool,
              point_radius: float) -> Geometry:
    """The scene's static collision geometry: from the user's cache when this content was seen before (a mesh
    file without moving objects is then not read at all), else built from ``meshes`` (read here when None)
    and kept there. ``processed``: ``meshes`` came from the caller, with trimesh's clean-up."""
    file = shot.scene.mesh.name if shot.scene.mesh is not None else None

    def build() -> Geometry:
        loaded = meshes if meshes is not None else source_scene(source, process=False)[0]
        return scene_geometry(loaded, point_radius=point_radius, file=file)

    content = content if content is not None or processed else file_content(source)
    if content is None:
        return build()
    static = tuple(item.node_name for item in shot.objects if item.node_name is not None)
    key = geometry_key(content, static=static, point_radius=point_radius, processed=processed, file=file)
    return cached_geometry(key, build)


def _moving_objects(shot: Shot, moving: Sequence[ObjectGeometry], rests: Mapping[str, np.ndarray], *,
                    point_radius: float) -> tuple[MovingObject, ...]:
    """Each animated object as the checks take it: its geometry in its own frame and its world transforms at
    every time the checks may sample."""
    if not shot.objects:
        return ()
    placed = object_transforms(shot, fine_times(shot), rest=rests)
    return tuple(MovingObject(name=item.name, geometry=object_geometry_local(item, point_radius=point_radius),
                              transform=placed[item.name]) for item in moving)

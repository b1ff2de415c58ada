"""A shot's exposure: the K samples of every frame, each a camera pose at a sub-frame time, on the lens.

Motion blur averages the rig over the shutter interval, centred on the frame's time (``shutter / fps``
seconds long; clamped to the shot on an open path, wrapped round on a loop): every sample's pose, fov and
focus distance come from the exact curves at its own time (:func:`flythrough.animation.camera.poses_at`), never
interpolated between frames. Depth of field moves each sample's camera onto the aperture disc (its projection
is sheared by :func:`flythrough.animation.lens.projections` so the focus plane stays put). The sub-pixel offsets, lens
points and time strata are one pattern (:mod:`flythrough.animation.samples`), the same for every frame.

Moving objects sample at the same sub-frame times (:attr:`Exposure.time`): their poses go in
:attr:`Exposure.objects`, by scene node name, and the accumulator moves the nodes with every sample.
"""

from __future__ import annotations

import dataclasses
import hashlib
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from flythrough.animation.camera import Poses, ortho_heights, poses_at, positive_channel, shot_poses, shot_times
from flythrough.animation.lens import aperture_from_f_stop, equivalent_fov, lens_of
from flythrough.animation.rig import Rig
from flythrough.animation.samples import Pattern, sample_count, sample_pattern
from flythrough.errors import InputError
from flythrough.spec import Camera, Shot


@dataclass(frozen=True)
class Exposure:
    """K samples of each of N frames.

    camera_to_world : (N, K, 4, 4) sample poses, on the aperture; fov : (N, K) vertical, degrees
    lens : (N, K, 2) each camera's offset on the aperture (right, up), scene units; focus : (N, K) focus
    distances along the view axis, scene units (only used with a lens offset); jitter : (K, 2) sub-pixel
    offsets (right, down) in pixels; time : (N, K) seconds of the shot each sample shows; ssaa : the side of
    the sub-pixel grid; objects : scene node name -> (poses (N, K, 4, 4) at the sample times, poses (N, 4, 4)
    at the frames' own times, for the centre sample); ortho_height : (N, K) the height an orthographic camera's
    frame spans at each sample, scene units (None for other projections)
    """

    camera_to_world: np.ndarray
    fov: np.ndarray
    lens: np.ndarray
    focus: np.ndarray
    jitter: np.ndarray
    time: np.ndarray
    ssaa: int = 1
    objects: Mapping[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    ortho_height: np.ndarray | None = None

    @property
    def samples(self) -> int:
        """K, the samples per frame."""
        return self.camera_to_world.shape[1]

    def __len__(self) -> int:
        return len(self.camera_to_world)

    def digest(self) -> str:
        """Hex sha256 of the sample arrays, as float32 (the precision OpenGL receives them in)."""
        digest = hashlib.sha256()
        arrays = [self.camera_to_world, self.fov, self.lens, self.focus, self.jitter]
        for name in sorted(self.objects):
            digest.update(name.encode())
            arrays.extend(self.objects[name])
        if self.ortho_height is not None:
            arrays.append(self.ortho_height)
        for array in arrays:
            digest.update(np.ascontiguousarray(array, dtype="<f4").tobytes())
        return digest.hexdigest()


def still_exposure(camera_to_world: np.ndarray, fov: np.ndarray, *, ssaa: int = 1) -> Exposure:
    """Supersampling only: ``ssaa**2`` samples per frame at each frame's pose, on the sub-pixel grid.

    camera_to_world : (N, 4, 4); fov : (N,) degrees.
    """
    pattern = sample_pattern(ssaa * ssaa, ssaa=ssaa)
    k = len(pattern)
    poses = np.repeat(np.asarray(camera_to_world, dtype=np.float64)[:, None], k, axis=1)
    fovs = np.repeat(np.asarray(fov, dtype=np.float64)[:, None], k, axis=1)
    return _exposure(poses, fovs, np.zeros((*fovs.shape, 2)), np.full(fovs.shape, np.inf), pattern,
                     np.zeros(fovs.shape), ssaa)


def open_shutter(shot: Shot) -> float:
    """The shutter fraction that applies: views sampled around a target (path.sampler) are still, not a motion."""
    return shot.camera.shutter if getattr(shot.path, "sampler", None) is None else 0.0


def samples_per_frame(shot: Shot, *, ssaa: int = 1, draft: bool = False) -> int:
    """K: how many renders a frame of the shot averages."""
    camera = shot.camera
    if draft:
        return 1
    return sample_count(ssaa=ssaa, motion=camera.motion_samples if open_shutter(shot) > 0 else 1,
                        lens=camera.lens_samples if camera.lens_open else 1)


def exposure_summary(shot: Shot) -> dict:
    """What ``flythrough validate`` reports of the shutter and lens (plain JSON data)."""
    camera = shot.camera
    focus = "keys" if shot.path.focus is not None else camera.focus or "look_at"
    return {
        "samples": samples_per_frame(shot),
        "shutter": camera.shutter, "motion_samples": camera.motion_samples if camera.shutter > 0 else None,
        "aperture": camera.aperture, "f_stop": camera.f_stop,
        "focus": focus if camera.lens_open else None, "lens_samples": camera.lens_samples if camera.lens_open else None,
    }


def check_ssaa(ssaa: object) -> int:
    """The supersampling factor, refused unless an integer in [1, 4] (x 16 samples is the most a frame takes)."""
    if isinstance(ssaa, bool) or not isinstance(ssaa, (int, np.integer)) or not 1 <= ssaa <= 4:
        raise InputError(f"ssaa={ssaa!r} must be an integer supersampling factor in [1, 4]")
    return int(ssaa)


def shot_exposure(shot: Shot, *, poses: Poses | None = None, ssaa: int = 1, draft: bool = False) -> Exposure:
    """The samples of every frame of a shot: its shutter and lens (none with `draft`), `ssaa` x `ssaa` grid.

    poses : the frames' poses when already computed (a sampler shot's come from the pipeline's filter)."""
    ssaa = check_ssaa(ssaa)
    camera = shot.camera
    shutter = 0.0 if draft else open_shutter(shot)
    lens_open = camera.lens_open and not draft
    count = samples_per_frame(shot, ssaa=ssaa, draft=draft)
    pattern = sample_pattern(count, ssaa=1 if draft else ssaa)
    duration = shot.output.duration
    times = shot_times(shot)[:, None] + pattern.time[None, :] * (shutter / shot.output.fps)
    times = times % duration if shot.path.closed and duration > 0 else np.clip(times, 0.0, duration)
    if shutter > 0:
        poses = _poses_in_any_order(shot, times.ravel())
    else:
        poses = _repeated(shot_poses(shot) if poses is None else poses, count)
    shape = times.shape
    matrices = poses.camera_to_world.reshape(*shape, 4, 4)
    fov = poses.fov.reshape(shape)
    focus = focus_distances(shot, poses).reshape(shape)
    if lens_open:
        lens = pattern.lens[None, :, :] * (aperture_diameters(camera, fov) / 2.0)[..., None]
        matrices = matrices.copy()
        matrices[..., :3, 3] += np.einsum("nkij,nkj->nki", matrices[..., :3, :2], lens)
    else:
        lens = np.zeros((*shape, 2))
    exposure = _exposure(matrices, fov, lens, focus, pattern, times, 1 if draft else ssaa)
    heights = ortho_heights(shot, times.ravel())
    return exposure if heights is None else dataclasses.replace(exposure, ortho_height=heights.reshape(shape))


def _exposure(poses, fov, lens, focus, pattern: Pattern, times, ssaa: int) -> Exposure:
    return Exposure(camera_to_world=poses, fov=fov, lens=lens, focus=focus, jitter=pattern.jitter, time=times,
                    ssaa=ssaa)


def _repeated(poses: Poses, count: int) -> Poses:
    """Each frame's pose `count` times in a row (no shutter: every sample sees the frame's own instant)."""
    return Poses(**{name: np.repeat(getattr(poses, name), count, axis=0) for name in Poses.__dataclass_fields__})


def _poses_in_any_order(shot: Shot, times: np.ndarray) -> Poses:
    """Poses at unsorted seconds: evaluated in time order (the up is transported along it), then put back."""
    order = np.argsort(times, kind="stable")
    poses = poses_at(shot, times[order])
    back = np.empty_like(order)
    back[order] = np.arange(len(order))
    return Poses(**{name: getattr(poses, name)[back] for name in Poses.__dataclass_fields__})


def aperture_diameters(camera: Camera, fov: np.ndarray) -> np.ndarray:
    """The open lens's aperture diameters (scene units), shaped as ``fov`` (vertical degrees): the spec's
    ``aperture``, or its ``f_stop``'s on a lens whose focal length gives that fov (a fisheye's: its own)."""
    if camera.f_stop is None:
        return np.full(np.shape(fov), float(camera.aperture))
    return aperture_from_f_stop(equivalent_fov(lens_of(camera), fov), camera.f_stop, camera.sensor_height)


def focus_distances(shot: Shot, poses: Poses) -> np.ndarray:
    """Focus distances (N,) along the view axis: [path.focus] keys, a fixed distance, or the look-at point's."""
    if shot.path.focus is not None:
        rig = Rig(shot.path, duration=shot.output.duration, world_up=shot.scene.up)
        return positive_channel(rig, "focus", poses.time, "distance")
    if isinstance(shot.camera.focus, float):
        return np.full(len(poses), shot.camera.focus)
    forward = -poses.camera_to_world[:, :3, 2]
    return np.einsum("ij,ij->i", poses.look_at - poses.position, forward)

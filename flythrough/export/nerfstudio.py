"""nerfstudio camera paths: export for ``ns-render camera-path`` and the viewer's "Load Path" (import:
:mod:`flythrough.capture.nerfstudio`).

Matrices are camera-to-world, OpenGL camera axes (the camera looks along -Z, +Y up), the convention nerfstudio
uses too. The world is nerfstudio's:

- by default the dataset's (``--dataset nerfstudio``): the spec's world turned by the smallest rotation taking
  its up to +Z, that rotation written as ``applied_transform`` (3 x 4, as in the dataset's transforms.json), so
  that ``flythrough import`` maps the file back to the spec's world;
- with a ``dataparser_transforms.json`` (written by ``ns-train`` beside its checkpoints) the trained model's
  normalised frame, the one ``ns-render`` and the viewer use: each pose mapped by its ``transform`` (which
  starts from the data's original world, the spec's, ``applied_transform`` included) and its position scaled by
  its ``scale``.

The viewer's Load Path reads ``keyframes`` (nothing else but ``default_fov`` and ``default_transition_sec``);
its Generate Command samples them at ``int(fps * duration)`` frames, frame i at ``i / num_frames`` of the
duration, the duration the transitions summed in floats. So every frame is a keyframe, one more keyframe
closes the list (past the end of an open shot, the return to frame 0 of a closed one) so that the transitions
add up to the shot's frame count, and the transition is nudged up by a few ulps until the viewer's float sum
still gives every frame: with the panel's FPS at the shot's (its default is 30) and Loop off (its default),
Load Path + Generate Command give back every frame at its pose. ``default_fov`` is the panel's own default 75
unless a frame's fov is that, so that no fov the panel would swallow into its slider is lost.

``camera_type`` is the lens's, as ns-render reads it: "perspective", "fisheye" (equidistant with the focal
length of a pinhole of ``fov``: flythrough's ``fisheye_fov`` F gives ``fov = 2 atan(F / 2)``, F in radians),
"equirectangular" (the fov is not used), and "omnidirectional" for top-bottom stereo, whose
``render_height`` is one eye's (ns-render renders each eye and stacks them, the left on top, as flythrough
does). nerfstudio camera paths hold no distortion nor an orthographic camera: those are refused.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from flythrough.animation.camera import Poses
from flythrough.animation.lens import PINHOLE, Lens, equivalent_fov
from flythrough.errors import InputError
from flythrough.export.axes import rotation_to

if TYPE_CHECKING:
    from flythrough.export.viewer_keys import ViewerKeys

#: The viewer's Default FOV slider's initial value, and how close a keyframe's fov to default_fov is "equal".
PANEL_FOV, FOV_MATCH = 75.0, 1e-3
NERFSTUDIO_UP = (0.0, 0.0, 1.0)


def nerfstudio_world(up: Sequence[float]) -> np.ndarray:
    """(4, 4) the rotation from the spec's world (``up``) to nerfstudio's (+Z up): ``applied_transform``."""
    return rotation_to(np.asarray(up, dtype=np.float64), NERFSTUDIO_UP)


def dataparser_transform(data: object, where: str = "dataparser_transforms.json") -> tuple[np.ndarray, float]:
    """The (4, 4) rigid transform and the scale of a dataparser_transforms.json (as JSON gives it)."""
    if not isinstance(data, dict) or "transform" not in data or "scale" not in data:
        raise InputError(f"{where}: expected ns-train's dataparser_transforms.json, an object with transform "
                         "(3 x 4) and scale")
    try:
        matrix = np.array(data["transform"], dtype=np.float64)
        scale = float(data["scale"])
    except (TypeError, ValueError):
        matrix, scale = np.zeros(0), math.nan
    if matrix.shape not in ((3, 4), (4, 4)) or not np.isfinite(matrix).all() or not (math.isfinite(scale)
                                                                                      and scale > 0):
        raise InputError(f"{where}: expected transform as 3 rows of 4 finite numbers and a scale > 0")
    full = np.eye(4)
    full[:3] = matrix[:3]
    rotation = full[:3, :3]
    if not np.allclose(rotation.T @ rotation, np.eye(3), atol=1e-5) or np.linalg.det(rotation) < 0:
        raise InputError(f"{where}: transform is not a rotation and translation (got {matrix[:3, :3].tolist()})")
    return full, scale


def to_model(camera_to_world: np.ndarray, transform: np.ndarray, scale: float) -> np.ndarray:
    """Camera-to-world (N, 4, 4) mapped by a dataparser transform: rotation R·R_c, position s·(R p + t)."""
    out = transform @ camera_to_world
    out[:, :3, 3] *= scale
    return out


def from_model(camera_to_world: np.ndarray, transform: np.ndarray, scale: float) -> np.ndarray:
    """The inverse of :func:`to_model`: a path in the trained model's frame back in the data's world."""
    scaled = np.array(camera_to_world, dtype=np.float64)
    scaled[:, :3, 3] /= scale
    return np.linalg.inv(transform) @ scaled


def viewer_transition(step: float, count: int, fps: float) -> float:
    """The transition nearest ``step`` (at or above it) whose float sum over ``count`` transitions, added up as
    the viewer adds them, still gives ``int(fps * total) == count`` frames."""
    transition = step
    for _ in range(64):
        total = 0.0
        for _ in range(count):
            total += transition
        if int(fps * total) >= count:
            return transition
        transition = math.nextafter(transition, math.inf)
    return transition


def nerfstudio_path(
    poses: Poses,
    *,
    width: int,
    height: int,
    fps: float,
    duration: float,
    closed: bool,
    up: Sequence[float] = (0.0, 1.0, 0.0),
    dataparser: tuple[np.ndarray, float] | None = None,
    keys: ViewerKeys | None = None,
    lens: Lens = PINHOLE,
) -> dict:
    """A ``camera_path.json`` for ``ns-render camera-path`` and the viewer's "Load Path".

    ``camera_path`` (what ns-render reads): every frame, row-major flattened camera_to_world, vertical fov in
    degrees and the aspect ratio, ``seconds`` the shot's duration. ``keyframes`` (what the viewer reads): every
    frame again and one to close the list (see the module), transitions of one frame, ``is_cycle`` false (the
    keyframe list is open, as the viewer writes it with Loop off); the shot's own closedness is in the
    ``flythrough`` block. dataparser : (transform, scale) of a dataparser_transforms.json, else the dataset's
    world (``applied_transform``). keys : the spec's own keys as the keyframes instead
    (:mod:`flythrough.export.viewer_keys`), ``is_cycle`` and ``smoothness_value`` then the spec's. lens : the
    shot's projection (``camera_type``; a stereo pair's ``render_height`` is one eye's).
    """
    kind = camera_type(lens)
    height = height // lens.eyes
    aspect = width / height
    if dataparser is None:
        world = nerfstudio_world(up)

        def placed(camera_to_world: np.ndarray) -> np.ndarray:
            return world @ camera_to_world
    else:
        def placed(camera_to_world: np.ndarray) -> np.ndarray:
            return to_model(camera_to_world, *dataparser)
    matrices = placed(poses.camera_to_world)
    count = len(matrices)
    fovs = [float(fov) for fov in equivalent_fov(lens, poses.fov)]
    cameras = [{"camera_to_world": matrix.reshape(16).tolist(), "fov": fov, "aspect": aspect}
               for matrix, fov in zip(matrices, fovs, strict=True)]
    if keys is None:
        closing = matrices[0] if closed or count < 2 else _past_the_end(matrices)
        keyed, keyed_fov = [*matrices, closing], [*fovs, fovs[0] if closed else fovs[-1]]
        steps, cycle, tension = None, False, 0.0
        viewer = f"Load Path with the panel's FPS at {fps:g} and Loop off gives back these {count} frames"
    else:
        keyed, keyed_fov = placed(keys.camera_to_world), [float(fov) for fov in equivalent_fov(lens, keys.fov)]
        steps, cycle, tension = [float(step) for step in keys.transitions], closed, keys.tension
        settings = f"FPS {keys.fps:g}, Loop {'on' if closed else 'off'}, Spline tension {tension:g}"
        viewer = (f"the spec's {len(keyed)} keys: Load Path with the panel at {settings} gives back these {count} "
                  "frames" if not keys.differs else
                  f"the spec's {len(keyed)} keys, editable; with the panel at {settings} the viewer's spline "
                  f"through them differs from the spec's path: {'; '.join(keys.differs)} (camera_path holds the "
                  "spec's exact frames for ns-render)")
    keyframes = [{"matrix": matrix.reshape(16).tolist(), "fov": fov, "aspect": aspect,
                  "override_transition_enabled": steps is not None,
                  "override_transition_sec": None if steps is None else steps[i]}
                 for i, (matrix, fov) in enumerate(zip(keyed, keyed_fov, strict=True))]
    default_fov = PANEL_FOV if all(abs(fov - PANEL_FOV) > FOV_MATCH for fov in [*fovs, *keyed_fov]) else \
        min([*fovs, *keyed_fov]) / 2
    data = {
        "default_fov": default_fov,
        "default_transition_sec": viewer_transition(1.0 / fps, count, fps) if steps is None else steps[0],
        "keyframes": keyframes,
        "camera_type": kind,
        "render_height": height,
        "render_width": width,
        "fps": fps,
        "seconds": duration,
        "is_cycle": cycle,
        "smoothness_value": tension,
        "camera_path": cameras,
    }
    notes = {"closed": closed, "frames": count, "keyframes": "frames" if keys is None else "keys",
             "viewer": viewer}
    if dataparser is None:
        data["applied_transform"] = world[:3].tolist()
        notes["world"] = "nerfstudio's (+Z up): the spec's world turned by applied_transform"
    else:
        notes["world"] = "the trained model's (dataparser_transforms.json applied)"
    data["flythrough"] = notes
    return data


def _past_the_end(matrices: np.ndarray) -> np.ndarray:
    """A keyframe one frame past the last: its position stepped on as far as the last step, its rotation kept."""
    extra = matrices[-1].copy()
    extra[:3, 3] = 2 * matrices[-1, :3, 3] - matrices[-2, :3, 3]
    return extra


def camera_type(lens: Lens) -> str:
    """ns-render's ``camera_type`` of a lens; a lens a camera path cannot hold is refused, naming the field."""
    if lens.distortion is not None and any(lens.distortion):
        raise InputError("camera.distortion: a nerfstudio camera path holds no lens distortion; export the shot "
                         "without it")
    if lens.projection == "orthographic":
        raise InputError("camera.projection: a nerfstudio camera path has no orthographic camera")
    if lens.projection == "equirectangular":
        return "omnidirectional" if lens.stereo else "equirectangular"
    return lens.projection

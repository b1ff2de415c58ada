"""The sample accumulator: a frame is the average, in linear light, of its K sample renders.

Each sample is rendered into the one offscreen buffer, read back as sRGB bytes, decoded to linear light (a
256-entry table) and summed in float32 on the CPU; the mean is encoded back to sRGB once per frame. Averaging
the sRGB bytes instead would darken every blurred edge (half white over black would give level 128, not 188).
With alpha, each sample's edge pixels are first un-mixed from the background (straight colour), then colours are
averaged weighted by coverage (premultiplied) and alpha is averaged as it is.

Every step is exact IEEE arithmetic in a fixed order (table look-ups, float32 sums, one multiplication, an
integer table for the encoding), so a frame is byte-identical on every run, shard and machine. One sample is
passed through untouched. Depth maps (and anything else per pixel that cannot be averaged) come from the
centre sample: the pinhole at the frame's own pose and time, no sub-pixel offset.

With a ``[look]`` that tone-maps, exposes, has an environment or eye-dome lighting, each view goes through the
GPU post pass (:mod:`flythrough.gl.post`) and only its 8-bit bytes are read back: a float frame's K samples are
summed on the GPU (float32, additive blending) and the pass, with its tone curve, runs once on their mean; an
8-bit frame's eye-domed views are averaged here like any other.
"""

from __future__ import annotations

import numpy as np

from flythrough.animation.exposure import Exposure
from flythrough.animation.lens import orthographic_projections, projections
from flythrough.errors import RenderError
from flythrough.gl.offscreen import Frame, Offscreen

#: Resolution of the linear-light -> sRGB table (levels of the averaged linear value).
_ENCODE_STEPS = 65535


def _decode_continuous(value: np.ndarray) -> np.ndarray:
    """sRGB (IEC 61966-2-1) in [0, 1] -> linear light, float64."""
    return np.where(value <= 0.04045, value / 12.92, ((value + 0.055) / 1.055) ** 2.4)


#: sRGB byte -> linear light in [0, 1].
DECODE = _decode_continuous(np.arange(256) / 255.0).astype(np.float32)
# linear value quantised to _ENCODE_STEPS -> the sRGB byte nearest its exact encoding: the thresholds between
# bytes are the decoded half-levels, so the table is the rounding of the exact curve, computed in float64.
_THRESHOLDS = _decode_continuous((np.arange(255) + 0.5) / 255.0)
_ENCODE = np.searchsorted(_THRESHOLDS, np.arange(_ENCODE_STEPS + 1) / _ENCODE_STEPS, side="right").astype(np.uint8)


def encode(linear: np.ndarray) -> np.ndarray:
    """Linear light (float32 in [0, 1], any shape) -> sRGB bytes."""
    index = np.clip(linear, 0.0, 1.0) * np.float32(_ENCODE_STEPS) + np.float32(0.5)
    return _ENCODE[index.astype(np.int32)]


def to_linear(color: np.ndarray) -> np.ndarray:
    """sRGB bytes (h, w, 3|4) -> linear light float32, premultiplied by coverage with alpha (then 4 channels)."""
    linear = DECODE[color[..., :3]]
    if color.shape[-1] == 4:
        weight = color[..., 3:].astype(np.float32) * np.float32(1.0 / 255.0)
        linear = np.concatenate([linear * weight, weight], axis=-1)
    return linear


def from_linear(total: np.ndarray, count: int = 1) -> np.ndarray:
    """The sum of ``count`` images in linear light (:func:`to_linear`'s) -> their mean as sRGB bytes, with alpha
    the mean coverage as the fourth byte and the colour un-premultiplied."""
    if total.shape[-1] == 3:
        return encode(total * np.float32(1.0 / count))
    coverage = total[..., 3:]
    colour = total[..., :3] / np.maximum(coverage, np.float32(1e-6))
    alpha = np.rint(np.clip(coverage * np.float32(255.0 / count), 0.0, 255.0)).astype(np.uint8)
    return np.concatenate([encode(colour), alpha], axis=-1)


class LinearAverage:
    """Running sum of (h, w, 3) or (h, w, 4) sRGB uint8 images in linear light; :meth:`mean` encodes it."""

    def __init__(self) -> None:
        self._sum: np.ndarray | None = None
        self._first: np.ndarray | None = None
        self._count = 0

    def add(self, color: np.ndarray) -> None:
        self._count += 1
        if self._count == 1:
            self._first = color
            return
        if self._sum is None:
            self._sum = to_linear(self._first)
            self._first = None
        self._sum += to_linear(color)

    def mean(self) -> np.ndarray:
        """The average as sRGB uint8 of the images' shape (the image itself when there was one)."""
        if self._count == 0:
            raise ValueError("no image was added")
        if self._sum is None:
            return self._first
        return from_linear(self._sum, self._count)


def straight_colour(color: np.ndarray, background: np.ndarray) -> np.ndarray:
    """(h, w, 4) uint8 RGBA drawn over the background colour ``background`` (3+,) floats at alpha 0 -> straight
    (un-premultiplied) colour: where a pixel is partly covered, c' = (c - (1 - a) bg) / a, the covering surfaces'
    own colour. Otherwise an edge carries the background into every composite (a grey halo on white)."""
    alpha = color[..., 3]
    edge = (alpha > 0) & (alpha < 255)
    if not edge.any():
        return color
    a = alpha[edge].astype(np.float32)[:, None] * np.float32(1.0 / 255.0)
    behind = np.asarray(background[:3], dtype=np.float32) * np.float32(255.0)
    out = color.copy()
    out[edge, :3] = np.clip(np.rint((color[edge][:, :3] - (1 - a) * behind) / a), 0, 255).astype(np.uint8)
    return out


def render_exposure(
    gl: Offscreen,
    scene: object,
    exposure: Exposure,
    index: int,
    *,
    centre: tuple[np.ndarray, float],
    near: float,
    far: float,
    alpha: bool,
    depth: bool,
    ortho_height: float | None = None,
) -> Frame:
    """Render frame `index` of `exposure` (its K samples averaged) into a :class:`Frame`.

    scene : a :class:`flythrough.scene.scene.Scene`; centre : the frame's own pose (4, 4) and fov (degrees), whose
    pinhole render gives the depth map (rendered once more when no sample is the centre one). An orthographic
    camera: the exposure's ``ortho_height`` per sample, and ``ortho_height`` the centre's.

    With a look (``gl.finish``, or an HDR context) each view goes through the GPU post pass
    (:mod:`flythrough.gl.post`): an HDR frame's samples are summed on the GPU and finished once (the tone curve
    after the average), an 8-bit one's eye-domed views are averaged here as any frame's.
    """
    width, height = gl.width, gl.height
    aspect = width / height
    k = exposure.samples
    nodes = {name: scene_node(scene.pyrender, name) for name in exposure.objects}
    objects = exposure.objects
    ortho = exposure.ortho_height
    background = np.asarray(scene.pyrender.bg_color, dtype=np.float64)
    post = gl.hdr or gl.finish is not None
    behind = linear_background(scene.pyrender)
    if k == 1 and not exposure.lens[index].any() and not exposure.jitter.any():
        place_nodes(scene.pyrender, nodes, {name: samples[index, 0] for name, (samples, _) in objects.items()})
        scene.set_camera(exposure.camera_to_world[index, 0], fov=exposure.fov[index, 0], near=near, far=far,
                         aspect=aspect, projection=None if ortho is None else orthographic_projections(
                             ortho[index], width=width, height=height, near=near, far=far)[0])
        if post:
            frame = gl.render_finished(scene.pyrender, background=behind, alpha=alpha, depth=depth)
        else:
            frame = gl.render(scene.pyrender, alpha=alpha, depth=depth)
        if alpha and not gl.hdr:  # an HDR frame's bytes are straight colour already
            return Frame(color=straight_colour(frame.color, background), depth=frame.depth)
        return frame
    if ortho is not None:
        matrices = orthographic_projections(ortho[index], width=width, height=height, near=near, far=far,
                                            jitter=exposure.jitter)
    else:
        matrices = projections(exposure.fov[index], width=width, height=height, near=near, far=far,
                               lens=exposure.lens[index], focus=exposure.focus[index], jitter=exposure.jitter)
    average = LinearAverage()
    for sample in range(k):
        place_nodes(scene.pyrender, nodes, {name: poses[index, sample] for name, (poses, _) in objects.items()})
        scene.set_camera(exposure.camera_to_world[index, sample], fov=exposure.fov[index, sample], near=near,
                         far=far, aspect=aspect, projection=matrices[sample])
        if gl.hdr:
            gl.add_sample(scene.pyrender, first=sample == 0)
            continue
        if post:
            color = gl.render_finished(scene.pyrender, background=behind, alpha=alpha).color
        else:
            color = gl.render(scene.pyrender, alpha=alpha).color
        average.add(straight_colour(color, background) if alpha else color)
    depth_image = None
    if depth:
        pose, fov = centre
        place_nodes(scene.pyrender, nodes, {name: centres[index] for name, (_, centres) in objects.items()})
        scene.set_camera(pose, fov=fov, near=near, far=far, aspect=aspect, projection=None if ortho is None else
                         orthographic_projections(ortho_height, width=width, height=height, near=near, far=far)[0])
        depth_image = gl.render(scene.pyrender, alpha=alpha, depth=True).depth
    color = gl.finish_samples(k, scene.pyrender, background=behind, alpha=alpha) if gl.hdr else average.mean()
    return Frame(color=color, depth=depth_image)


def linear_background(scene: object) -> np.ndarray:
    """(3,) float32 linear light of a pyrender scene's background colour, as its sRGB bytes decode."""
    return DECODE[np.rint(np.asarray(scene.bg_color[:3]) * 255.0).astype(np.int64)]


def scene_node(scene: object, name: str) -> object:
    """The one node of a pyrender scene with this name (moving objects are addressed by name)."""
    found = scene.get_nodes(name=name)
    if len(found) != 1:
        raise RenderError(f"the exposure moves node {name!r}, but the scene has {len(found)} nodes of that name")
    return next(iter(found))


def place_nodes(scene: object, nodes: dict[str, object], poses: dict[str, np.ndarray]) -> None:
    """Move each moving object's node to its (4, 4) pose."""
    for name, node in nodes.items():
        scene.set_pose(node, poses[name])

"""Frames of the projections OpenGL cannot draw: pinhole views, resampled per pixel in linear light.

An equirectangular or fisheye frame is rendered as the faces of a cube around the camera (six 90° views of the
same exposure: same pose, time, lens and sub-pixel sample; only the faces the frame sees), a distorted
perspective one as a single oversized pinhole view that holds every pixel the distortion pulls in. A
:class:`Plan` says which views to render and how each pixel of the frame is made of their pixels, as one sparse
linear map: every pixel is the average of an ``s x s`` grid of points of its own area (:data:`SUBSAMPLES`), each
the bilinear blend of the four view pixels around where its direction lands (:func:`flythrough.animation.lens.rays`).

No seams: each face is rendered a few pixels (:data:`MARGIN`) wider than its 90°, so the four pixels of a
bilinear blend always come from the one face the direction falls in, never from across an edge, and the faces
see the same light (the headlight stays with the camera, not with each face). A face of ``N = ceil(w / π)``
pixels (equirectangular; a fisheye's from its focal length) is as fine at its centre as the frame is at the
equator, and twice as fine at its edges, so no detail is lost, and the sub-pixel grid filters what would alias
where a face is finer than the frame.

The views' samples are summed in linear light (each sample's faces decoded from sRGB, with alpha un-mixed from the
background first, as in :mod:`flythrough.render.accumulate`), and the map applied once per frame: a linear map of
an average is the average of the maps. Depth comes from the centre sample, per pixel from the view pixel nearest
its centre (never a blend of two surfaces): a panorama's is the distance along the pixel's ray, a distorted
perspective's the z-depth. Top-bottom stereo renders each eye's faces with the omni-directional stereo displacement
of :mod:`flythrough.gl.offscreen` (the left eye's panorama on top).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from flythrough.animation.exposure import Exposure
from flythrough.animation.lens import (
    CUBE_FACES,
    Lens,
    brown_conrady_jacobian,
    face_size,
    focal_length,
    projections,
    rays,
)
from flythrough.errors import InputError
from flythrough.gl.offscreen import Frame, Offscreen
from flythrough.render.accumulate import (
    from_linear,
    linear_background,
    place_nodes,
    scene_node,
    straight_colour,
    to_linear,
)

#: Pixels each cube face reaches beyond its 90° on every side (a bilinear blend never needs a neighbour face).
MARGIN = 2
#: Points per pixel side whose bilinear blends are averaged: 2 x 2 at +-1/4 pixel.
SUBSAMPLES = 2
#: Largest side of an oversized view of a distorted perspective, pixels.
MAX_VIEW = 8192
_CHUNK = 1 << 18  # output points per block while the map is built (bounds its memory)
# The cube faces as signed permutations: (R^T d)_i = _SIGN[f, i] * d[_AXIS[f, i]].
_AXIS = np.argmax(np.abs(CUBE_FACES), axis=1)
_SIGN = np.take_along_axis(CUBE_FACES, _AXIS[:, None, :], axis=1)[:, 0, :]
# The face a direction falls in by its largest component (axis, positive): the face looking along that axis.
_FACE_OF = np.array([[int(np.argmax(-CUBE_FACES[:, axis, 2] * sign)) for sign in (-1, 1)] for axis in range(3)])


@dataclass(frozen=True, eq=False)
class Plan:
    """The pinhole views of a resampled frame and the map from their pixels to the frame's.

    rotations : (V, 3, 3) view-to-camera rotations; eyes : (V,) -1 left, 0 the camera, +1 right (stereo);
    fov : vertical degrees of every view, aspect its width / height, size (w, h) its pixels;
    weights : (H * W, V * h * w) float32 sparse, the frame's pixels (row-major) from the views' (view-major);
    nearest : (H * W,) the view pixel nearest each pixel's centre (-1: the pixel sees nothing); ray : (H * W,)
    float32, the ray length per unit of that view's z-depth at it (1 for a distorted perspective's z-depth).
    """

    rotations: np.ndarray
    eyes: np.ndarray
    fov: float
    aspect: float
    size: tuple[int, int]
    weights: object
    nearest: np.ndarray
    ray: np.ndarray

    @property
    def views(self) -> int:
        return len(self.rotations)


def _points(width: int, rows: range, subsamples: int) -> np.ndarray:
    """(len(rows) * width, s * s, 2) pixel coordinates (u, v) of the s x s points of each pixel of ``rows``
    (row-major pixels; s = 1: the pixel centres)."""
    offsets = (np.arange(subsamples) + 0.5) / subsamples
    u = np.arange(width)[None, :, None, None] + offsets[None, None, None, :]
    v = np.asarray(rows, dtype=np.float64)[:, None, None, None] + offsets[None, None, :, None]
    u, v = np.broadcast_arrays(u, v)
    return np.stack([u, v], axis=-1).reshape(len(rows) * width, subsamples * subsamples, 2)


def _bilinear(x: np.ndarray, y: np.ndarray, w: int, h: int) -> tuple[np.ndarray, np.ndarray]:
    """(flat indices (P, 4 T) int32, weights (P, 4 T) float32) into an h x w view: the four pixels around each
    of the T points (x, y) (P, T) of every row, in pixel coordinates (centres at +0.5), corners kept inside."""
    fx, fy = x - 0.5, y - 0.5
    x0, y0 = np.floor(fx), np.floor(fy)
    ax, ay = (fx - x0).astype(np.float32), (fy - y0).astype(np.float32)
    base = np.clip(y0, 0, h - 2).astype(np.int32) * np.int32(w) + np.clip(x0, 0, w - 2).astype(np.int32)
    index = np.stack([base, base + 1, base + w, base + w + 1], axis=-1)
    weight = np.stack([(1 - ax) * (1 - ay), ax * (1 - ay), (1 - ax) * ay, ax * ay], axis=-1)
    return index.reshape(len(x), -1), weight.reshape(len(x), -1)


def _nearest(x: np.ndarray, y: np.ndarray, w: int, h: int) -> np.ndarray:
    """Flat indices into an h x w view of the pixels holding the points (x, y)."""
    return np.clip(np.floor(y), 0, h - 1).astype(np.int64) * w + np.clip(np.floor(x), 0, w - 1).astype(np.int64)


def _csr(index: np.ndarray, weight: np.ndarray, columns: int) -> object:
    """The CSR matrix whose row i sums weight[i, :] at columns index[i, :] (duplicates added, zeros dropped)."""
    from scipy import sparse

    rows, taps = index.shape
    matrix = sparse.csr_matrix((weight.ravel(), index.ravel(), np.arange(0, rows * taps + 1, taps)),
                               shape=(rows, columns))
    matrix.sum_duplicates()
    matrix.eliminate_zeros()
    return matrix


def _cube_lookup(directions: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(face, x, y, ray), each of the directions' shape (..., 3) without its last axis: the cube face each
    direction falls in, its pixel coordinates in that face (N + 2 MARGIN pixels across), and the ray length per
    unit of the face's z-depth."""
    components = [np.ascontiguousarray(directions[..., i], dtype=np.float64) for i in range(3)]
    size = [np.abs(c) for c in components]
    major = np.where((size[0] >= size[1]) & (size[0] >= size[2]), 0, np.where(size[1] >= size[2], 1, 2))
    face = _FACE_OF[major, (np.choose(major, components) > 0).astype(np.intp)]
    chosen = [face == f for f in range(6)]
    # R^T d, R a signed permutation: each local axis is one signed component of d, per face
    right, up, back = (np.select(chosen, [_SIGN[f, i] * components[_AXIS[f, i]] for f in range(6)])
                       for i in range(3))
    depth = -back
    side = n + 2 * MARGIN
    x = side / 2.0 + (n / 2.0) * right / depth
    y = side / 2.0 - (n / 2.0) * up / depth
    return face, x, y, 1.0 / depth


def _cube_plan(lens: Lens, width: int, height: int) -> Plan:
    """Six faces per eye (the ones the frame sees): each eye's image its own rows of the frame."""
    from scipy import sparse

    eye_w, eye_h = lens.eye_size(width, height)
    n = face_size(lens, eye_w, eye_h)
    side = n + 2 * MARGIN
    area = side * side
    eyes = [-1, 1] if lens.stereo else [0]
    s = SUBSAMPLES
    rows_per_block = max(1, _CHUNK // (eye_w * s * s))
    blocks, nearest, ray = [], [], []
    used = np.zeros(6 * len(eyes), dtype=bool)
    for e in range(len(eyes)):
        for top in range(0, eye_h, rows_per_block):
            rows = range(top, min(eye_h, top + rows_per_block))
            directions, valid = rays(lens, _points(eye_w, rows, s), width=eye_w, height=eye_h)
            face, x, y, _ = _cube_lookup(directions, n)
            index, weight = _bilinear(x, y, side, side)
            index += np.repeat((e * 6 + face) * area, 4, axis=1).astype(np.int32)
            weight *= np.repeat(valid, 4, axis=1) * np.float32(1.0 / (s * s))
            used[e * 6:e * 6 + 6] |= np.bincount(face[valid], minlength=6) > 0
            blocks.append(_csr(index, weight, 6 * len(eyes) * area))
            centre, seen = rays(lens, _points(eye_w, rows, 1)[:, 0], width=eye_w, height=eye_h)
            face, x, y, factor = _cube_lookup(centre, n)
            used[e * 6:e * 6 + 6] |= np.bincount(face[seen], minlength=6) > 0
            nearest.append(np.where(seen, (e * 6 + face) * area + _nearest(x, y, side, side), -1))
            ray.append(factor.astype(np.float32))
    weights = sparse.vstack(blocks, format="csr")
    slot = np.cumsum(used) - 1  # each rendered (eye, face)'s place among the views
    weights.indices = (slot[weights.indices // area] * area + weights.indices % area).astype(np.int32)
    weights.resize((width * height, int(used.sum()) * area))
    nearest = np.concatenate(nearest)
    seen = nearest >= 0
    nearest[seen] = slot[nearest[seen] // area] * area + nearest[seen] % area
    chosen = np.flatnonzero(used)
    return Plan(rotations=CUBE_FACES[chosen % 6], eyes=np.asarray(eyes)[chosen // 6],
                fov=2.0 * math.degrees(math.atan(side / n)), aspect=1.0, size=(side, side), weights=weights,
                nearest=nearest, ray=np.concatenate(ray))


def _largest_singular(matrix: np.ndarray) -> np.ndarray:
    """(...,) the largest singular value of each 2 x 2 matrix (..., 2, 2), in closed form."""
    a, b, c, d = matrix[..., 0, 0], matrix[..., 0, 1], matrix[..., 1, 0], matrix[..., 1, 1]
    total = a * a + b * b + c * c + d * d
    det = a * d - b * c
    return np.sqrt(0.5 * (total + np.sqrt(np.maximum(total * total - 4.0 * det * det, 0.0))))


def _distorted_plan(lens: Lens, width: int, height: int, fov: float) -> Plan:
    """One oversized pinhole view holding every (undistorted) point the frame's pixels see, at least as fine as
    the frame wherever the distortion magnifies."""
    s = SUBSAMPLES
    points = _points(width, range(height), s)
    focal = focal_length(lens, height, fov)
    directions, valid = rays(lens, points, width=width, height=height, fov=fov)
    if not valid.all():
        bad = points[~valid][0].round(1).tolist()
        raise InputError(f"distortion {list(lens.distortion)}: the model folds back inside the frame (at pixel "
                         f"{bad}), so it cannot be inverted there; use smaller coefficients or a smaller fov")
    tangent = np.stack([directions[..., 0], -directions[..., 1]], axis=-1) / -directions[..., 2:3]
    fine = focal * max(1.0, float(_largest_singular(brown_conrady_jacobian(tangent, lens.distortion)).max()))
    size = np.ceil(2 * (np.abs(tangent).reshape(-1, 2).max(axis=0) * fine + MARGIN)).astype(int)
    if size.max() > MAX_VIEW:
        raise InputError(f"distortion {list(lens.distortion)} at fov {fov:g}: its undistorted view would be "
                         f"{size[0]}x{size[1]} pixels, above {MAX_VIEW}; use a smaller fov or distortion")
    w, h = int(size[0]), int(size[1])
    index, weight = _bilinear(w / 2.0 + fine * tangent[..., 0], h / 2.0 + fine * tangent[..., 1], w, h)
    centres, _ = rays(lens, _points(width, range(height), 1)[:, 0], width=width, height=height, fov=fov)
    nearest = _nearest(w / 2.0 + fine * centres[:, 0] / -centres[:, 2], h / 2.0 - fine * centres[:, 1] / -centres[:, 2],
                       w, h)
    return Plan(rotations=np.eye(3)[None], eyes=np.zeros(1, dtype=int),
                fov=2.0 * math.degrees(math.atan(h / (2.0 * fine))), aspect=w / h, size=(w, h),
                weights=_csr(index, weight * np.float32(1.0 / (s * s)), w * h), nearest=nearest,
                ray=np.ones(width * height, np.float32))


@functools.lru_cache(maxsize=4)
def plan(lens: Lens, width: int, height: int, fov: float | None = None) -> Plan:
    """The :class:`Plan` of frames of ``width`` x ``height`` through ``lens`` (``fov``: a distorted perspective's
    vertical degrees); cached, as every frame of a shot shares it."""
    if not lens.resampled:
        raise ValueError(f"a {lens.projection} camera without distortion is rendered directly, not resampled")
    if lens.projection == "perspective":
        return _distorted_plan(lens, width, height, float(fov))
    return _cube_plan(lens, width, height)


def frame_plan(lens: Lens, width: int, height: int, fov: float) -> Plan:
    """The plan of one frame (a distorted perspective's depends on the frame's fov; a panorama's does not)."""
    return plan(lens, width, height, round(float(fov), 9) if lens.projection == "perspective" else None)


def _view_pose(pose: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    view = pose.copy()
    view[:3, :3] = pose[:3, :3] @ rotation
    return view


def render_resampled(
    gl: Offscreen, scene: object, exposure: Exposure, index: int, *, lens: Lens, width: int, height: int,
    centre: tuple[np.ndarray, float], near: float, far: float, alpha: bool, depth: bool,
) -> Frame:
    """Frame ``index`` of ``exposure`` through ``lens`` (width x height pixels): every sample's views rendered
    into ``gl``, summed in linear light, resampled by the frame's :class:`Plan`; depth from the centre sample."""
    pose_c, fov_c = centre
    frame_plan_ = frame_plan(lens, width, height, fov_c)
    w, h = frame_plan_.size
    gl.resize(w, h)
    k = exposure.samples
    nodes = {name: scene_node(scene.pyrender, name) for name in exposure.objects}
    objects = exposure.objects
    channels = 4 if alpha or gl.hdr else 3  # an HDR view: linear light premultiplied, with its coverage
    background = np.asarray(scene.pyrender.bg_color, dtype=np.float64)
    total = np.zeros((frame_plan_.views, h, w, channels), dtype=np.float32)
    for sample in range(k):
        place_nodes(scene.pyrender, nodes, {name: poses[index, sample] for name, (poses, _) in objects.items()})
        pose = exposure.camera_to_world[index, sample]
        offset = np.array([*exposure.lens[index, sample], 0.0])
        open_lens = bool(offset.any())
        for view, (rotation, eye) in enumerate(zip(frame_plan_.rotations, frame_plan_.eyes, strict=True)):
            matrix = projections(np.array([frame_plan_.fov]), width=w, height=h, near=near, far=far,
                                 aspect=frame_plan_.aspect, jitter=exposure.jitter[sample:sample + 1],
                                 lens=(rotation.T @ offset)[None] if open_lens else None,
                                 focus=exposure.focus[index, sample:sample + 1] if open_lens else None)[0]
            scene.set_camera(_view_pose(pose, rotation), fov=frame_plan_.fov, near=near, far=far,
                             aspect=frame_plan_.aspect, projection=matrix, headlight=pose)
            gl.stereo(_eye(lens, pose, eye))
            color = gl.render(scene.pyrender, alpha=alpha).color
            total[view] += color if gl.hdr else to_linear(straight_colour(color, background) if alpha else color)
    gl.stereo(None)
    mean = frame_plan_.weights @ (total.reshape(-1, channels) * np.float32(1.0 / k))
    mean = mean.reshape(height, width, channels)
    if gl.hdr:  # tone-mapped once, after the resampling, on the GPU
        color = gl.finish_image(mean, background=linear_background(scene.pyrender), alpha=alpha)
    else:
        color = from_linear(mean)
    depth_image = None
    if depth:
        place_nodes(scene.pyrender, nodes, {name: centres[index] for name, (_, centres) in objects.items()})
        depth_image = _centre_depth(gl, scene, frame_plan_, pose_c, near=near, far=far, alpha=alpha,
                                    shape=(height, width), lens=lens)
    return Frame(color=color, depth=depth_image)


def _eye(lens: Lens, pose: np.ndarray, eye: int) -> tuple[np.ndarray, np.ndarray, float] | None:
    """The stereo displacement of one eye's views: (centre, up, signed radius), None for the camera's own."""
    if eye == 0:
        return None
    return pose[:3, 3].copy(), pose[:3, 1].copy(), eye * lens.ipd / 2.0


def _centre_depth(gl: Offscreen, scene: object, plan_: Plan, pose: np.ndarray, *, near: float, far: float,
                  alpha: bool, shape: tuple[int, int], lens: Lens) -> np.ndarray:
    """(h, w) float32 depth of the centre sample: each pixel's nearest view pixel (ray distance for panoramas)."""
    w, h = plan_.size
    depths = np.zeros((plan_.views, h, w), dtype=np.float32)
    matrix = projections(np.array([plan_.fov]), width=w, height=h, near=near, far=far, aspect=plan_.aspect)[0]
    for view, (rotation, eye) in enumerate(zip(plan_.rotations, plan_.eyes, strict=True)):
        scene.set_camera(_view_pose(pose, rotation), fov=plan_.fov, near=near, far=far, aspect=plan_.aspect,
                         projection=matrix, headlight=pose)
        gl.stereo(_eye(lens, pose, eye))
        depths[view] = gl.render(scene.pyrender, alpha=alpha, depth=True).depth
    gl.stereo(None)
    seen = plan_.nearest >= 0
    values = np.where(seen, depths.reshape(-1)[np.where(seen, plan_.nearest, 0)] * plan_.ray, 0.0)
    return values.reshape(shape).astype(np.float32)

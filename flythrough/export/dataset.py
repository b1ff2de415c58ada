"""``transforms.json`` for training sets (nerfstudio's ``nerfstudio-data`` parser, instant-ngp) and the encodings
of the files it points to. Plain data and bytes: the renderer's dataset step writes them.

Conventions, stated in the file too (its ``flythrough`` block):

- Intrinsics from the vertical fov and the frame size, square pixels: ``fl_y = (h / 2) / tan(fov / 2)``,
  ``fl_x = fl_y``, principal point the image centre ``cx = w / 2``, ``cy = h / 2`` with pixel (i, j)'s centre at
  (i + 0.5, j + 0.5) from the top-left corner (nerfstudio's and instant-ngp's convention); ``camera_model``
  ``OPENCV`` with zero distortion. A fov that varies goes into every frame instead.
- ``transform_matrix`` is camera-to-world with OpenGL camera axes (+X right, +Y up, looking along -Z).
- Both tools expect a +Z-up world. A spec whose ``[scene] up`` differs is turned by the smallest rotation taking its
  up to +Z (the default +Y up: (x, y, z) -> (x, -z, y)); nerfstudio gets that rotation as ``applied_transform``
  (so its exports map back to the spec's world) and ``orientation_override = "none"`` (it keeps the orientation
  rather than guessing one). Normals are given in the same turned world.
- Depth is z-depth (along the view axis) unless ``--depth-kind ray`` (along the pixel's ray): nerfstudio's depth
  models read z-depth unless told ``is_euclidean_depth``. nerfstudio multiplies what it loads by its
  ``depth_unit_scale_factor``, which it takes only from its command line (default 1e-3), never from
  transforms.json; so its default files are float32 ``.npy`` in millimetres (scene units / 1e-3), right at
  every range without a flag. 16-bit PNG (instant-ngp's only kind, nerfstudio's on request) counts
  ``depth_unit_scale_factor`` scene units (1e-3: millimetres for scenes in metres; a coarser power-of-two
  multiple when the shot sees farther than 65.535 units, which nerfstudio must then be told), 0 where nothing
  was hit; instant-ngp's ``integer_depth_scale`` is the same number.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from flythrough.errors import InputError
from flythrough.export.axes import rotation_to
from flythrough.export.choices import DATASETS
from flythrough.output.files import encode_npy, encode_png

DATASET_UP = (0.0, 0.0, 1.0)
_COUNTS = 65535  # 16-bit PNG counts; 0 means no depth
#: Scene units per depth unit of the files: millimetres for scenes in metres, nerfstudio's default scale.
DEPTH_UNIT = 1e-3
_GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0


@dataclass(frozen=True)
class DatasetFrame:
    """One frame of the set: its colour file and pass files (relative to transforms.json, or None)."""

    index: int
    file_path: str
    camera_to_world: np.ndarray
    fov: float
    depth: str | None = None
    normal: str | None = None
    mask: str | None = None


def intrinsics(width: int, height: int, fov: float) -> dict[str, float]:
    """fl_x, fl_y, cx, cy (pixels) and camera_angle_x, camera_angle_y (radians) of a vertical fov in degrees."""
    focal = 0.5 * height / math.tan(math.radians(fov) / 2)
    return {"fl_x": focal, "fl_y": focal, "cx": width / 2, "cy": height / 2,
            "camera_angle_x": 2 * math.atan(0.5 * width / focal), "camera_angle_y": math.radians(fov)}


def world_turn(up: Sequence[float]) -> np.ndarray:
    """(4, 4) the rotation applied to the spec's world so that its up is +Z."""
    return rotation_to(np.asarray(up, dtype=np.float64), DATASET_UP)


def split_frames(indices: Sequence[int], fractions: tuple[float, float, float]) -> tuple[list[int], ...]:
    """(train, val, test) frame indices: round(fraction * n) each for val and test, the rest train, spread
    evenly over the shot (ranked by the golden-ratio sequence frac(k * 0.618...)), the same on every run."""
    frames = sorted(int(i) for i in indices)
    n = len(frames)
    val, test = round(fractions[1] * n), round(fractions[2] * n)
    val, test = min(val, n), min(test, n - min(val, n))
    order = sorted(frames, key=lambda k: ((k * _GOLDEN) % 1.0, k))
    train = sorted(order[: n - val - test])
    return train, sorted(order[n - val - test : n - test]), sorted(order[n - test :])


def depth_unit(far: float) -> float:
    """Scene units per 16-bit count: 1e-3 (mm) unless ``far`` needs more range, then 1e-3 * 2**k."""
    if far <= _COUNTS * DEPTH_UNIT:
        return DEPTH_UNIT
    return DEPTH_UNIT * 2.0 ** math.ceil(math.log2(far / (_COUNTS * DEPTH_UNIT)))


def depth_file(depth: np.ndarray, unit: float, kind: str) -> bytes:
    """A depth map's file: float32 .npy of depth / unit (0 where nothing was hit), or :func:`depth_png`."""
    if kind == "npy":
        return encode_npy(np.ascontiguousarray(np.asarray(depth, dtype=np.float32) / np.float32(unit)))
    return depth_png(depth, unit)


def depth_png(depth: np.ndarray, unit: float) -> bytes:
    """16-bit PNG counts of ``unit`` (depth / unit, rounded), 0 where depth is 0 or beyond the range."""
    counts = np.rint(np.asarray(depth, dtype=np.float32) / np.float32(unit))
    counts[~((counts > 0) & (counts <= _COUNTS))] = 0
    return encode_png(counts.astype(np.uint16))


def normals_file(normal: np.ndarray, turn: np.ndarray, kind: str) -> bytes:
    """World normals (h, w, 3), turned like the poses: float32 .npy, or 8-bit RGB PNG of (n + 1) / 2 * 255
    (both 0 where nothing was hit)."""
    normal = np.asarray(normal, dtype=np.float32)
    turned = normal @ turn[:3, :3].T.astype(np.float32)
    if kind == "npy":
        return encode_npy(np.ascontiguousarray(turned))
    turned += 1.0
    turned *= 127.5
    image = np.rint(turned, out=turned).astype(np.uint8)
    image[~normal.any(axis=-1)] = 0
    return encode_png(image)


def mask_png(instance: np.ndarray, count: int) -> bytes:
    """Instance ids per pixel: 8-bit PNG when every id fits (count <= 256), else 16-bit; 0 is the background."""
    if count > _COUNTS + 1:
        raise InputError(f"{count - 1} instances do not fit a 16-bit mask")
    return encode_png(np.asarray(instance, dtype=np.uint8 if count <= 256 else np.uint16))


def legend(names: Sequence[str]) -> str:
    """The mask legend, JSON ``{"0": "background", "1": name, ...}`` (id -> scene node name)."""
    return json.dumps({str(i): name for i, name in enumerate(names)}, indent=1) + "\n"


def transforms(
    dataset: str,
    frames: Sequence[DatasetFrame],
    *,
    width: int,
    height: int,
    up: Sequence[float],
    bounds: np.ndarray,
    depth_kind: str = "z",
    unit: float = 1e-3,
    split: tuple[float, float, float] | None = None,
    mask_legend: str | None = None,
    ply_file_path: str | None = None,
) -> dict:
    """The transforms.json data for ``dataset`` ("nerfstudio" or "instant-ngp").

    bounds : (2, 3) scene bounds in the spec's world (instant-ngp's scale and offset fit them in its unit cube).
    """
    if dataset not in DATASETS:
        raise InputError(f"dataset {dataset!r}: expected one of {DATASETS}")
    turn = world_turn(up)
    fovs = np.array([frame.fov for frame in frames])
    fixed = len(frames) == 0 or np.ptp(fovs) == 0
    data: dict = {"camera_model": "OPENCV", "w": int(width), "h": int(height), "cx": width / 2, "cy": height / 2,
                  "k1": 0.0, "k2": 0.0, "p1": 0.0, "p2": 0.0}
    if fixed and frames:
        data |= {k: v for k, v in intrinsics(width, height, frames[0].fov).items() if k not in ("cx", "cy")}
    depth_key = "depth_file_path" if dataset == "nerfstudio" else "depth_path"
    entries = []
    for frame in frames:
        entry: dict = {"file_path": frame.file_path, "transform_matrix": (turn @ frame.camera_to_world).tolist()}
        if not fixed:
            entry |= {k: v for k, v in intrinsics(width, height, frame.fov).items() if k not in ("cx", "cy")}
        for key, value in ((depth_key, frame.depth), ("normal_path", frame.normal), ("mask_path", frame.mask)):
            if value is not None:
                entry[key] = value
        entries.append(entry)
    data["frames"] = entries
    has_depth = any(frame.depth for frame in frames)
    if dataset == "nerfstudio":
        data["applied_transform"] = turn[:3].tolist()
        data["orientation_override"] = "none"
        if ply_file_path is not None:
            data["ply_file_path"] = ply_file_path
        if has_depth:
            data["depth_unit_scale_factor"] = unit
    else:
        data |= _ngp_box(bounds, turn)
        if has_depth:
            data["integer_depth_scale"] = unit
    if split is not None:
        parts = split_frames([frame.index for frame in frames], split)
        paths = {frame.index: frame.file_path for frame in frames}
        for name, part in zip(("train", "val", "test"), parts, strict=True):
            data[f"{name}_filenames"] = [paths[i] for i in part]
    data["flythrough"] = _notes(dataset, depth_kind=depth_kind, unit=unit, turn=turn, legend=mask_legend)
    return data


def _ngp_box(bounds: np.ndarray, turn: np.ndarray) -> dict:
    """instant-ngp's aabb_scale, scale and offset: the (turned) scene box fills its unit cube, centred at 0.5.

    instant-ngp maps a pose position p to (p_y, p_z, p_x) * scale + offset; the scene has nothing outside its
    bounds (the background is a plain colour), so aabb_scale 1 marches no farther than the cube.
    """
    corners = np.array(np.meshgrid(*np.asarray(bounds, dtype=np.float64).T)).reshape(3, -1).T
    turned = corners @ turn[:3, :3].T
    low, high = turned.min(axis=0), turned.max(axis=0)
    scale = 1.0 / max(float((high - low).max()), 1e-9)
    centre = (low + high) / 2
    offset = 0.5 - scale * centre[[1, 2, 0]]
    return {"aabb_scale": 1, "scale": scale, "offset": offset.tolist()}


def _notes(dataset: str, *, depth_kind: str, unit: float, turn: np.ndarray, legend: str | None) -> dict:
    """What the numbers mean, in the file itself (ignored by the loaders)."""
    notes = {
        "pixel_centres": "pixel (i, j) has its centre at (i + 0.5, j + 0.5) from the top-left image corner",
        "camera_axes": "transform_matrix is camera-to-world, OpenGL axes: +X right, +Y up, looking along -Z",
        "world": "+Z up; the spec's world turned by applied_rotation (4x4) to get here",
        "applied_rotation": turn.tolist(),
        "depth": f"{'z-depth along the view axis' if depth_kind == 'z' else 'distance along the pixel ray'}, "
                 f"in units of {unit:g} scene units (float32 .npy, or 16-bit PNG counts), 0 = nothing hit",
        "normals": "world-space geometric normals in this file's world, facing the camera; 0 = nothing hit",
    }
    if legend is not None:
        notes["mask_legend"] = legend
        notes["masks"] = ("instance ids per pixel, one per scene node, 0 = background; nerfstudio reads mask_path "
                          "as 'train only where non-zero', i.e. the background is left out of training")
    if dataset == "nerfstudio" and unit != 1e-3:
        notes["depth"] += (f" (nerfstudio reads its scale only from its command line: ns-train ... nerfstudio-data "
                           f"--depth-unit-scale-factor {unit:g}; its default is 0.001)")
    if dataset == "nerfstudio" and depth_kind == "ray":
        notes["depth"] += " (nerfstudio: pass --pipeline.model.is-euclidean-depth True)"
    return notes


def point_cloud_ply(meshes: object, count: int, *, up: Sequence[float], seed: int = 0) -> bytes:
    """A binary PLY of ``count`` points on the scene's surfaces with their colours (texture or vertex colour),
    in the file's world (turned like the poses): nerfstudio's ``ply_file_path``, the seed points of splatfacto.

    meshes : the trimesh.Scene; points spread by area over every mesh node, drawn with numpy's PCG64 from seed.
    """
    import trimesh

    turn = world_turn(up)
    parts = []
    for node in meshes.graph.nodes_geometry:
        transform, key = meshes.graph[node]
        mesh = meshes.geometry[key]
        if isinstance(mesh, trimesh.Trimesh) and len(mesh.faces):
            parts.append((mesh, transform))
    if not parts:
        raise InputError("the scene has no triangles to put seed points on")
    areas = np.array([mesh.copy().apply_transform(transform).area for mesh, transform in parts])
    shares = np.random.default_rng(seed).multinomial(count, areas / areas.sum())
    points, colours = [], []
    for (mesh, transform), share in zip(parts, shares, strict=True):
        if share == 0:
            continue
        sampled, colour = _sample(mesh, int(share), seed)
        points.append(trimesh.transform_points(sampled, turn @ transform))
        colours.append(colour)
    cloud = trimesh.PointCloud(np.concatenate(points), colors=np.concatenate(colours))
    return cloud.export(file_type="ply")


def _sample(mesh: object, count: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """``count`` points (count, 3) on one mesh and their RGB colours (count, 3) uint8: its texture at the point,
    its vertex colours, or, for a material without UVs (a glTF part with only a base colour, a truck's windows),
    the material's colour; grey when it has none of them."""
    import trimesh

    visual = mesh.visual
    material = getattr(visual, "material", None)
    if isinstance(visual, trimesh.visual.TextureVisuals) and visual.uv is None:
        sampled, _ = trimesh.sample.sample_surface(mesh, count, seed=seed)
        colour = getattr(material, "main_color", None)
        rgb = np.asarray(colour if colour is not None else (200, 200, 200), dtype=np.uint8)[:3]
        return sampled, np.tile(rgb, (len(sampled), 1))
    if material is not None and hasattr(material, "to_simple"):  # PBR textures: trimesh samples a simple one
        mesh = mesh.copy()
        mesh.visual.material = material.to_simple()
    sampled, _, colour = trimesh.sample.sample_surface(mesh, count, sample_color=True, seed=seed)
    if colour is None:
        return sampled, np.full((len(sampled), 3), 200, dtype=np.uint8)
    return sampled, np.asarray(colour, dtype=np.uint8)[:, :3]

"""Point clouds: files of points without faces (PLY, glTF ``POINTS``, LAS/LAZ) -> discs in the pyrender scene.

Colours are sRGB in and sRGB out, as in every point-cloud viewer: a file's 8-bit colours (or LAS's 16-bit ones,
scaled) are drawn unchanged and unlit, so a point alone on the background has its file's colour. A cloud
without colours is coloured by height along the scene's up axis (LAS without RGB: by intensity, as grey).
Positions are stored relative to the cloud's own centre and the offset is put in the node's pose, so scans
in georeferenced coordinates (millions of units from the origin) keep their precision on the float32 GPU.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

from flythrough.errors import SceneError
from flythrough.gl.scenes import PointStyle, point_mesh

LAS_SUFFIXES = ("las", "laz")
# Height ramp, low to high (viridis' ends and quarter points): readable on dark and light backgrounds.
_RAMP = np.array([[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]], dtype=np.float64)


def is_point_cloud(geometry: object) -> bool:
    """Whether a trimesh geometry is drawn (and collided with) as points: a PointCloud, or vertices without faces."""
    if isinstance(geometry, trimesh.PointCloud):
        return True
    return isinstance(geometry, trimesh.Trimesh) and len(geometry.faces) == 0 and len(geometry.vertices) > 0


def _height_colours(vertices: np.ndarray, up: np.ndarray) -> np.ndarray:
    """(N, 4) uint8 colours from the ramp by height along `up` (N, 3 vertices)."""
    height = vertices @ (up / np.linalg.norm(up))
    span = height.max() - height.min()
    level = (height - height.min()) / span if span > 0 else np.full(len(height), 0.5)
    stops = np.linspace(0.0, 1.0, len(_RAMP))
    rgb = np.stack([np.interp(level, stops, _RAMP[:, c]) for c in range(3)], axis=1)
    return np.column_stack([np.rint(rgb), np.full(len(rgb), 255)]).astype(np.uint8)


def cloud_colours(geometry: object, up: np.ndarray) -> np.ndarray:
    """(N, 4) uint8 sRGB colours of a point cloud: its own per-vertex colours, else by height along `up`."""
    vertices = np.asarray(geometry.vertices, dtype=np.float64)
    visual = getattr(geometry, "visual", None)
    colours = geometry.colors if isinstance(geometry, trimesh.PointCloud) else None
    if colours is None and getattr(visual, "kind", None) == "vertex":
        colours = visual.vertex_colors
    if colours is not None and len(colours) == len(vertices):
        colours = np.asarray(colours, dtype=np.uint8)
        return colours if colours.shape[1] == 4 else np.column_stack([colours, np.full(len(colours), 255, np.uint8)])
    return _height_colours(vertices, np.asarray(up, dtype=np.float64))


def cloud_mesh(geometry: object, style: PointStyle, up: np.ndarray) -> tuple[object, np.ndarray]:
    """(pyrender mesh, (4, 4) offset): draw the mesh with pose ``node_pose @ offset``."""
    vertices = np.asarray(geometry.vertices, dtype=np.float64)
    centre = 0.5 * (vertices.min(axis=0) + vertices.max(axis=0))
    offset = np.eye(4)
    offset[:3, 3] = centre
    return point_mesh((vertices - centre).astype(np.float32), cloud_colours(geometry, up), style), offset


def _las_colours(las: object) -> np.ndarray | None:
    """(N, 3) uint8 from a LAS file's RGB (16-bit, scaled to 8; files that store 8-bit values kept), else intensity."""
    names = set(las.point_format.dimension_names)
    if {"red", "green", "blue"} <= names:
        rgb = np.column_stack([np.asarray(las[c], dtype=np.float64) for c in ("red", "green", "blue")])
        if rgb.size and rgb.max() > 0:
            scale = 1.0 if rgb.max() <= 255 else 255.0 / 65535.0  # many writers put 0-255 in the 16-bit fields
            return np.clip(np.rint(rgb * scale), 0, 255).astype(np.uint8)
    if "intensity" in names:
        intensity = np.asarray(las.intensity, dtype=np.float64)
        top = intensity.max() if intensity.size else 0.0
        if top > 0:
            grey = np.rint(255.0 * intensity / top).astype(np.uint8)
            return np.repeat(grey[:, None], 3, axis=1)
    return None


def read_las(path: Path) -> trimesh.PointCloud:
    """The points of a LAS/LAZ file (scaled coordinates, float64) with their colours."""
    try:
        import laspy
    except ImportError as error:
        raise SceneError(
            f"mesh {str(path)!r}: reading LAS/LAZ needs laspy; install it: pip install 'flythrough[las]'"
        ) from error
    try:
        las = laspy.read(path)
    except (OSError, laspy.LaspyException, ValueError) as error:
        raise SceneError(f"mesh {str(path)!r}: not a readable LAS/LAZ file ({error})") from error
    vertices = np.column_stack([np.asarray(las.x), np.asarray(las.y), np.asarray(las.z)]).astype(np.float64)
    if len(vertices) == 0:
        raise SceneError(f"mesh {str(path)!r}: holds no triangles or points to render")
    return trimesh.PointCloud(vertices, colors=_las_colours(las))

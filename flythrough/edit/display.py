"""The scene as the editor draws it: world-space meshes, decimated to a triangle budget a browser draws smoothly.

Meshes within the budget are handed over whole (textures and colours kept); above it every mesh is simplified
with fast-simplification (quadric edge collapse) to its share of the budget and drawn in its mean colour. The
renderer always uses the full meshes: decimation is only for the editor's display.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Triangles the editor sends to the browser at most (a three.js client draws this fluidly on a laptop).
TRIANGLE_BUDGET = 200_000


@dataclass(frozen=True)
class DisplayMesh:
    """One piece of the scene in world coordinates.

    mesh : a trimesh.Trimesh (whole, with its visuals) or None when decimated
    vertices, faces : (V, 3) float, (F, 3) int of the decimated mesh (None when whole)
    colour : (3,) uint8, its mean colour (for the decimated mesh)
    points : (P, 3) float for a point cloud (mesh, vertices and faces None)
    """

    name: str
    mesh: object | None
    vertices: np.ndarray | None
    faces: np.ndarray | None
    colour: tuple[int, int, int]
    points: np.ndarray | None = None

    @property
    def triangles(self) -> int:
        if self.mesh is not None:
            return len(self.mesh.faces)
        return 0 if self.faces is None else len(self.faces)


def _mean_colour(mesh: object) -> tuple[int, int, int]:
    """The mesh's average colour (textures sampled at the vertices), light grey when it has none."""
    try:
        colours = np.asarray(mesh.visual.to_color().vertex_colors)[:, :3]
    except (AttributeError, ValueError, IndexError):
        colours = np.empty((0, 3))
    if not len(colours) or not mesh.visual.defined:
        return (199, 199, 194)
    return tuple(int(c) for c in colours.mean(axis=0).round())


def display_meshes(loaded: object, *, budget: int = TRIANGLE_BUDGET) -> list[DisplayMesh]:
    """Every geometry of a trimesh.Scene (the static scene: moving objects are drawn on their own) in world
    space, within ``budget`` triangles in all."""
    import trimesh

    pieces = loaded.dump(concatenate=False)
    meshes = [p for p in pieces if isinstance(p, trimesh.Trimesh) and len(p.faces)]
    total = sum(len(m.faces) for m in meshes)
    triangulated = {id(m) for m in meshes}
    shown = []
    for number, piece in enumerate(pieces):
        name = f"mesh_{number}"
        if isinstance(piece, trimesh.PointCloud):
            shown.append(DisplayMesh(name, None, None, None, (199, 199, 194), points=np.asarray(piece.vertices)))
        elif id(piece) in triangulated and total <= budget:
            shown.append(DisplayMesh(name, piece, None, None, _mean_colour(piece)))
        elif id(piece) in triangulated:
            vertices, faces = decimate(piece.vertices, piece.faces, max(4, budget * len(piece.faces) // total))
            shown.append(DisplayMesh(name, None, vertices, faces, _mean_colour(piece)))
    return shown


def decimate(vertices: np.ndarray, faces: np.ndarray, triangles: int) -> tuple[np.ndarray, np.ndarray]:
    """A simplified mesh of about ``triangles`` faces (quadric edge collapse); unchanged when already smaller.

    vertices : (V, 3) float; faces : (F, 3) int.
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    if len(faces) <= triangles:
        return vertices, faces
    import fast_simplification

    simple_vertices, simple_faces = fast_simplification.simplify(vertices, faces.astype(np.int32),
                                                                 target_count=int(triangles))
    return np.asarray(simple_vertices, dtype=np.float64), np.asarray(simple_faces, dtype=np.int64)

"""Scene geometry queries: clearance, surface crossings, inside closed meshes, lines of sight. No OpenGL.

The scene is flattened once into world-space triangles (:class:`Geometry`), each face tagged with its
*component*: a set of faces of one mesh node connected through shared vertices (coincident vertices merged,
so flat-shaded meshes count as connected). A component is **closed** when every directed edge (a, b) of its
faces is matched by exactly one reversed edge (b, a): a watertight, consistently oriented surface, which has
an inside. Closed components are oriented outward (by their signed volume) when the geometry is built. Open
components (scans, single walls, CAD without caps) have no inside; they still give clearance and crossings.

Engine: point-cloud-utils (MIT). Its closest-point query is libigl's AABB tree in float64 (exact to rounding);
its rays are Embree's BVH. See the README for the comparison with the other candidates.

Moving objects or per-frame transforms: build a :class:`Geometry` from the parts posed at that time
(:func:`geometry_of` takes (name, mesh, transform) triples). Point clouds are kept as points with a radius:
they count for clearance (distance to the nearest point minus the radius), not for crossings or inside.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from functools import cached_property

import numpy as np

#: Directions of the inside test's rays (unit, irrational slopes so they rarely run along an edge).
_PROBES = np.array([[0.5773, 0.5774, 0.5773], [-0.2672, 0.8018, -0.5345], [0.7071, -0.3015, -0.6396]])
_PROBES = _PROBES / np.linalg.norm(_PROBES, axis=1)[:, None]


@dataclass(frozen=True, eq=False)
class Geometry:
    """World-space triangles grouped into components, plus point-cloud points.

    vertices : (V, 3) float; faces : (F, 3) int; component : (F,) int, the component of each face;
    names : the mesh (node) name of each component; closed : (C,) bool, whether it has an inside;
    points : (M, 3) float, point-cloud points, with ``point_radius`` (scene units).
    """

    vertices: np.ndarray
    faces: np.ndarray
    component: np.ndarray
    names: tuple[str, ...]
    closed: np.ndarray
    points: np.ndarray
    point_radius: float = 0.0

    @property
    def size(self) -> float:
        """The diagonal of the geometry's bounding box (1 for empty geometry): the scale of tolerances."""
        every = np.concatenate([self.vertices, self.points])
        diagonal = float(np.linalg.norm(np.ptp(every, axis=0))) if len(every) else 0.0
        return diagonal or 1.0


def geometry_of(parts: Iterable[tuple[str, object, np.ndarray]], *, point_radius: float = 0.0) -> Geometry:
    """A :class:`Geometry` of named parts: (name, trimesh.Trimesh or trimesh.PointCloud, (4, 4) transform)."""
    vertices, faces, component, names, closed, points = [], [], [], [], [], []
    offset = 0
    for name, mesh, transform in parts:
        transform = np.asarray(transform, dtype=np.float64)
        faces_of = getattr(mesh, "faces", None)
        world = np.asarray(mesh.vertices, dtype=np.float64) @ transform[:3, :3].T + transform[:3, 3]
        if faces_of is None or len(faces_of) == 0:
            points.append(world)
            continue
        merged, tris = _merge(world, np.asarray(faces_of, dtype=np.int64))
        if np.linalg.det(transform[:3, :3]) < 0:
            tris = tris[:, ::-1]  # a mirroring transform turns the faces inside out
        labels, count = _components(tris, len(merged))
        shut = _closed(tris, labels, count)
        tris = _outward(merged, tris, labels, shut)
        vertices.append(merged)
        faces.append(tris + offset)
        component.append(labels + len(names))
        names.extend([str(name)] * count)
        closed.extend(shut.tolist())
        offset += len(merged)

    def stack(arrays: list[np.ndarray], shape: tuple[int, ...]) -> np.ndarray:
        return np.concatenate(arrays) if arrays else np.zeros(shape)

    return Geometry(
        vertices=stack(vertices, (0, 3)),
        faces=stack(faces, (0, 3)).astype(np.int64),
        component=stack(component, (0,)).astype(np.int64),
        names=tuple(names),
        closed=np.array(closed, dtype=bool),
        points=stack(points, (0, 3)),
        point_radius=float(point_radius),
    )


def scene_geometry(scene: object) -> Geometry:
    """The :class:`Geometry` of a trimesh.Scene: one part per node that holds geometry, named after the node."""
    parts = []
    for node in scene.graph.nodes_geometry:
        transform, key = scene.graph[node]
        parts.append((node, scene.geometry[key], transform))
    return geometry_of(parts)


def _merge(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Coincident vertices merged (exact positions): the vertices kept and the faces re-indexed."""
    unique, inverse = np.unique(vertices, axis=0, return_inverse=True)
    return unique, inverse.reshape(-1)[faces]


def _components(faces: np.ndarray, count: int) -> tuple[np.ndarray, int]:
    """(F,) component label of each face (faces sharing a vertex are connected) and the number of them."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    rows = np.concatenate([faces[:, 0], faces[:, 1]])
    cols = np.concatenate([faces[:, 1], faces[:, 2]])
    graph = coo_matrix((np.ones(len(rows), dtype=np.int8), (rows, cols)), shape=(count, count))
    _, vertex_labels = connected_components(graph, directed=False)
    labels = vertex_labels[faces[:, 0]]
    used, dense = np.unique(labels, return_inverse=True)
    return dense.reshape(-1), len(used)


def _closed(faces: np.ndarray, labels: np.ndarray, count: int) -> np.ndarray:
    """(C,) whether each component is closed: every directed edge met by exactly one reversed edge."""
    a = faces.reshape(-1)
    b = faces[:, [1, 2, 0]].reshape(-1)
    n = int(faces.max()) + 1
    forward, backward = a * n + b, b * n + a
    owner = np.repeat(labels, 3)
    sorted_forward = np.sort(forward)
    twice = sorted_forward[1:] == sorted_forward[:-1]  # a directed edge used twice: inconsistent or non-manifold
    pos = np.searchsorted(sorted_forward, backward)
    matched = sorted_forward[np.minimum(pos, len(sorted_forward) - 1)] == backward
    bad = ~matched
    if twice.any():
        bad |= np.isin(forward, sorted_forward[1:][twice])
    shut = np.ones(count, dtype=bool)
    shut[np.unique(owner[bad])] = False
    return shut


def _outward(vertices: np.ndarray, faces: np.ndarray, labels: np.ndarray, closed: np.ndarray) -> np.ndarray:
    """Faces with every closed component turned so its signed volume is positive (normals point out)."""
    tri = vertices[faces]
    volume = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2]))
    signed = np.bincount(labels, weights=volume, minlength=len(closed))
    flip = closed[labels] & (signed[labels] < 0)
    out = faces.copy()
    out[flip] = out[flip][:, ::-1]
    return out


class Collider:
    """The queries on one :class:`Geometry`; the ray trees are built on first use and kept."""

    def __init__(self, geometry: Geometry) -> None:
        self.geometry = geometry

    @cached_property
    def _rays(self) -> object | None:
        return self._intersector(np.ones(len(self.geometry.faces), dtype=bool))

    @cached_property
    def _closed_rays(self) -> tuple[object | None, np.ndarray]:
        """Embree over the closed components only, and the indices of their faces."""
        mask = self.geometry.closed[self.geometry.component] if len(self.geometry.faces) else np.zeros(0, bool)
        return self._intersector(mask), np.flatnonzero(mask)

    def _intersector(self, mask: np.ndarray) -> object | None:
        if not mask.any():
            return None
        import point_cloud_utils as pcu

        g = self.geometry
        return pcu.RayMeshIntersector(np.ascontiguousarray(g.vertices), np.ascontiguousarray(g.faces[mask]))

    @cached_property
    def _cloud(self) -> object | None:
        from scipy.spatial import cKDTree

        return cKDTree(self.geometry.points) if len(self.geometry.points) else None

    @cached_property
    def _normals(self) -> np.ndarray:
        tri = self.geometry.vertices[self.geometry.faces]
        return np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])

    def clearance(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Distance (N,) from each point to the nearest surface, and that surface's component (-1: a point
        cloud, or nothing at all: distance inf). points : (N, 3) float."""
        points = _points(points)
        distance = np.full(len(points), np.inf)
        nearest = np.full(len(points), -1, dtype=np.int64)
        g = self.geometry
        if len(g.faces) and len(points):
            import point_cloud_utils as pcu

            # point-cloud-utils 0.34 answers a single query point wrongly (a (1, 3) array): ask two
            query = np.repeat(points, 2, axis=0) if len(points) == 1 else points
            distance, face, _ = pcu.closest_points_on_mesh(query, np.ascontiguousarray(g.vertices),
                                                           np.ascontiguousarray(g.faces))
            distance = np.asarray(distance, dtype=np.float64)[: len(points)]
            nearest = g.component[np.asarray(face)[: len(points)]]
        if self._cloud is not None and len(points):
            to_points = np.maximum(self._cloud.query(points)[0] - g.point_radius, 0.0)
            closer = to_points < distance
            distance, nearest = np.where(closer, to_points, distance), np.where(closer, -1, nearest)
        return distance, nearest

    def first_hit(self, start: np.ndarray, end: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Where each segment start -> end (N, 3) first meets a surface: the fraction (N,) along it in [0, 1]
        (nan: no surface) and the component hit (-1 for none)."""
        start, end = _points(start), _points(end)
        fraction = np.full(len(start), np.nan)
        component = np.full(len(start), -1, dtype=np.int64)
        length = np.linalg.norm(end - start, axis=1)
        moving = length > 0
        if self._rays is None or not moving.any():
            return fraction, component
        direction = (end[moving] - start[moving]) / length[moving, None]
        face, _, t = self._rays.intersect_rays(start[moving], direction, 0.0, float(length[moving].max()))
        face, t = np.asarray(face).reshape(-1), np.asarray(t).reshape(-1)
        hit = (face >= 0) & (t <= length[moving])
        index = np.flatnonzero(moving)[hit]
        fraction[index] = t[hit] / length[index]
        component[index] = self.geometry.component[face[hit]]
        return fraction, component

    def inside(self, points: np.ndarray) -> np.ndarray:
        """(N,) the closed component each point is inside of, -1 for none.

        Three probe rays per point against the closed components only: the first surface a ray meets from
        inside is met from its back (closed components face outward), so a back-face hit means inside. Two of
        three probes must agree, which outvotes a probe that grazes an edge.
        """
        points = _points(points)
        rays, faces = self._closed_rays
        result = np.full(len(points), -1, dtype=np.int64)
        if rays is None or not len(points):
            return result
        votes = []
        for probe in _PROBES:
            direction = np.broadcast_to(probe, points.shape)
            face, _, _ = rays.intersect_rays(points, np.ascontiguousarray(direction))
            face = np.asarray(face).reshape(-1)
            hit = face >= 0
            where = np.full(len(points), -1, dtype=np.int64)
            original = faces[face[hit]]
            back = np.einsum("ij,j->i", self._normals[original], probe) > 0
            where[np.flatnonzero(hit)[back]] = self.geometry.component[original[back]]
            votes.append(where)
        votes = np.array(votes)
        for a, b in ((0, 1), (0, 2), (1, 2)):
            agree = (votes[a] == votes[b]) & (votes[a] >= 0) & (result < 0)
            result[agree] = votes[a][agree]
        return result

    @cached_property
    def _boxes(self) -> np.ndarray:
        """(C, 2, 3) the bounding box of each component's mesh (all components of the same name)."""
        g = self.geometry
        names = sorted(set(g.names))
        boxes = np.zeros((len(g.names), 2, 3))
        face_names = np.array([names.index(n) for n in g.names], dtype=np.int64)[g.component]
        for i, mesh in enumerate(names):
            corners = g.vertices[g.faces[face_names == i].reshape(-1)]
            for k in np.flatnonzero(np.array(g.names) == mesh):
                boxes[k] = corners.min(axis=0), corners.max(axis=0)
        return boxes

    def blocked(self, eye: np.ndarray, point: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Whether a surface lies between each eye and the point it looks at (N, 3), and the component (N,)
        that hides it (-1: none).

        The mesh whose bounding box holds the point does not hide it: the point is part of what is looked at
        (an orbit aimed at an object's centre sees the object, not an obstacle); nor does a surface the point
        lies on (within 1e-6 of the scene's size).
        """
        eye, point = _points(eye), _points(point)
        length = np.linalg.norm(point - eye, axis=1)
        tolerance = 1e-6 * self.geometry.size
        fraction, component = self.first_hit(eye, point)
        hit = np.isfinite(fraction) & (fraction * length < length - tolerance)
        if hit.any():
            box = self._boxes[component[hit]]
            own = np.all((point[hit] >= box[:, 0] - tolerance) & (point[hit] <= box[:, 1] + tolerance), axis=1)
            hit[np.flatnonzero(hit)[own]] = False
        return hit, np.where(hit, component, -1)


def _points(points: np.ndarray) -> np.ndarray:
    """(N, 3) float64, C-contiguous (what the engine takes)."""
    return np.ascontiguousarray(np.asarray(points, dtype=np.float64).reshape(-1, 3))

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

    @cached_property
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
        labels, shut = _closed_components(tris, len(merged))
        tris = _outward(merged, tris, labels, shut)
        vertices.append(merged)
        faces.append(tris + offset)
        component.append(labels + len(names))
        names.extend([str(name)] * len(shut))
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


def scene_geometry(scene: object, *, point_radius: float = 0.0) -> Geometry:
    """The :class:`Geometry` of a trimesh.Scene: one part per node that holds geometry, named after the node;
    point-cloud points are spheres of ``point_radius`` (scene units)."""
    parts = []
    for node in scene.graph.nodes_geometry:
        transform, key = scene.graph[node]
        parts.append((node, scene.geometry[key], transform))
    return geometry_of(parts, point_radius=point_radius)


def _merge(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Coincident vertices merged (exact positions): the vertices kept and the faces re-indexed.

    A hash of the coordinates' bits finds first whether any two coincide at all (loaded scans usually come
    merged), which costs a sort of V integers instead of V rows.
    """
    vertices = vertices + 0.0  # -0.0 -> 0.0: equal coordinates, equal bits
    bits = vertices.view(np.uint64)
    mixed = bits ^ (bits >> np.uint64(31))  # the high (sign) bit reaches the low ones
    with np.errstate(over="ignore"):
        key = ((mixed[:, 0] * np.uint64(0x9E3779B97F4A7C15)) ^ mixed[:, 1]) * np.uint64(0xC2B2AE3D27D4EB4F)
        key ^= mixed[:, 2]
    ordered = np.sort(key)
    if not (ordered[1:] == ordered[:-1]).any():
        return vertices, faces
    unique, inverse = np.unique(vertices, axis=0, return_inverse=True)
    return unique, inverse.reshape(-1)[faces]


def _closed_components(faces: np.ndarray, count: int) -> tuple[np.ndarray, np.ndarray]:
    """(F,) the component of each face and (C,) whether each component is closed.

    Each directed edge (a, b) becomes the key 2·(undirected edge) + (a < b); sorted, a closed and consistently
    oriented surface gives exactly one pair (2e, 2e + 1) per edge. When the whole part passes, it is one closed
    component (no labelling needed); otherwise faces are split into components (sharing vertices) and those
    holding an unpaired edge are open.
    """
    a = faces.reshape(-1)
    b = faces[:, [1, 2, 0]].reshape(-1)
    key = (np.minimum(a, b) * count + np.maximum(a, b)) * 2 + (a < b)

    def pairs(ordered: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Whether each run of one undirected edge is one edge each way, and the runs' lengths."""
        edge = ordered >> 1
        starts = np.flatnonzero(np.concatenate([[True], edge[1:] != edge[:-1]]))
        lengths = np.diff(np.append(starts, len(edge)))
        paired = lengths == 2
        paired[paired] = (ordered[starts[paired]] & 1) == 0  # keys sort 2e before 2e + 1
        paired[paired] &= (ordered[starts[paired] + 1] & 1) == 1
        return paired, lengths

    if pairs(np.sort(key))[0].all():
        return np.zeros(len(faces), dtype=np.int64), np.array([True])
    order = np.argsort(key)
    paired, lengths = pairs(key[order])
    labels, n = _components(faces, count)
    bad = order[~np.repeat(paired, lengths)] // 3  # faces holding an unpaired directed edge
    shut = np.ones(n, dtype=bool)
    shut[np.unique(labels[bad])] = False
    return labels, shut


def _components(faces: np.ndarray, count: int) -> tuple[np.ndarray, int]:
    """(F,) component label of each face (faces sharing a vertex are connected) and the number of them."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    rows = np.concatenate([faces[:, 0], faces[:, 1]])
    cols = np.concatenate([faces[:, 1], faces[:, 2]])
    graph = coo_matrix((np.ones(len(rows), dtype=np.int8), (rows, cols)), shape=(count, count))
    _, vertex_labels = connected_components(graph, directed=False)
    used, dense = np.unique(vertex_labels[faces[:, 0]], return_inverse=True)
    return dense.reshape(-1), len(used)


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
        """Embree's BVH over every triangle (built once, for crossings, the inside test and lines of sight)."""
        if not len(self.geometry.faces):
            return None
        import point_cloud_utils as pcu

        g = self.geometry
        return pcu.RayMeshIntersector(np.ascontiguousarray(g.vertices), np.ascontiguousarray(g.faces))


    @cached_property
    def _cloud(self) -> object | None:
        from scipy.spatial import cKDTree

        return cKDTree(self.geometry.points) if len(self.geometry.points) else None

    def _normals(self, faces: np.ndarray) -> np.ndarray:
        """(K, 3) unnormalised normals of the given faces (right-handed: outward on closed components)."""
        tri = self.geometry.vertices[self.geometry.faces[faces]]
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

            faces = self._candidates(points)
            # point-cloud-utils 0.34 answers a single query point wrongly (a (1, 3) array): ask two
            query = np.repeat(points, 2, axis=0) if len(points) == 1 else points
            distance, face, _ = pcu.closest_points_on_mesh(query, np.ascontiguousarray(g.vertices),
                                                           np.ascontiguousarray(g.faces[faces]))
            distance = np.asarray(distance, dtype=np.float64)[: len(points)]
            nearest = g.component[faces[np.asarray(face)[: len(points)]]]
        if self._cloud is not None and len(points):
            to_points = np.maximum(self._cloud.query(points)[0] - g.point_radius, 0.0)
            closer = to_points < distance
            distance, nearest = np.where(closer, to_points, distance), np.where(closer, -1, nearest)
        return distance, nearest

    @cached_property
    def _vertex_tree(self) -> tuple[object, np.ndarray, float]:
        """A k-d tree of the vertices of the ordinary triangles, the (F,) mask of the few large ones (longest
        edge over 8x the median) and the longest edge of the rest."""
        from scipy.spatial import cKDTree

        g = self.geometry
        tri = g.vertices[g.faces]
        longest = np.linalg.norm(tri - tri[:, [1, 2, 0]], axis=2).max(axis=1)
        large = longest > 8.0 * float(np.median(longest))
        return cKDTree(g.vertices), large, float(longest[~large].max()) if (~large).any() else 0.0

    def _candidates(self, points: np.ndarray) -> np.ndarray:
        """Indices of the triangles that can hold the nearest surface point of any of ``points``.

        The nearest vertex bounds the distance d from above; every point of a triangle lies within its longest
        edge L of each of its vertices, so the nearest triangle has a vertex within d + L. Those triangles
        (and the few large ones, always) are all the closest-point tree needs; where the balls would hold most
        of the mesh anyway, every triangle is kept.
        """
        g = self.geometry
        every = np.arange(len(g.faces))
        if len(g.faces) < 20000:
            return every
        tree, large, edge = self._vertex_tree
        bound = tree.query(points)[0] + edge * (1 + 1e-9) + 1e-12 * g.size
        if tree.query_ball_point(points, bound, return_length=True).sum() > 8 * len(g.vertices):
            return every  # listing the balls would cost more than the whole tree
        near = np.zeros(len(g.vertices), dtype=bool)
        near[np.concatenate([np.asarray(i, dtype=np.int64) for i in tree.query_ball_point(points, bound)])] = True
        chosen = np.flatnonzero(near[g.faces].any(axis=1) | large)
        return chosen if len(chosen) < len(g.faces) // 2 else every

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

        Three probe rays per point: the first surface a ray meets from inside a closed component is met from
        its back (closed components face outward), so a back-face hit on a closed component means inside it.
        Two of three probes must agree, which outvotes a probe that grazes an edge. (An open surface inside a
        closed one can hide it from a probe; the other two still decide unless it surrounds the point.)
        """
        points = _points(points)
        result = np.full(len(points), -1, dtype=np.int64)
        g = self.geometry
        if self._rays is None or not len(points) or not g.closed.any():
            return result
        votes = []
        for probe in _PROBES:
            direction = np.ascontiguousarray(np.broadcast_to(probe, points.shape))
            face, _, _ = self._rays.intersect_rays(points, direction)
            face = np.asarray(face).reshape(-1)
            where = np.full(len(points), -1, dtype=np.int64)
            hit = np.flatnonzero(face >= 0)
            component = g.component[face[hit]]
            back = (self._normals(face[hit]) @ probe > 0) & g.closed[component]
            where[hit[back]] = component[back]
            votes.append(where)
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

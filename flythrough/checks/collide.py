"""Scene geometry queries: clearance, surface crossings, inside closed meshes, lines of sight. No OpenGL.

The queries run on one :class:`~flythrough.checks.geometry.Geometry` (world-space triangles in components, closed
ones facing outward, plus point-cloud points with a radius; see :mod:`flythrough.checks.geometry`).

Engine: point-cloud-utils (MIT). Its closest-point query is libigl's AABB tree in float64 (exact to rounding);
its rays are Embree's BVH. See the README for the comparison with the other candidates.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np

from flythrough.checks.geometry import Geometry

#: Directions of the inside test's rays (unit, irrational slopes so they rarely run along an edge).
_PROBES = np.array([[0.5773, 0.5774, 0.5773], [-0.2672, 0.8018, -0.5345], [0.7071, -0.3015, -0.6396]])
_PROBES = _PROBES / np.linalg.norm(_PROBES, axis=1)[:, None]


class Collider:
    """The queries on one :class:`Geometry`. Trees are built on first use and kept: a k-d tree of the vertices
    and Embree BVHs over just the triangles a query's segments can meet (their bounding box)."""

    def __init__(self, geometry: Geometry) -> None:
        self.geometry = geometry
        self._bvhs: dict[bytes, tuple[object | None, np.ndarray]] = {}
        self._near_boxes: dict[tuple, np.ndarray] = {}

    @cached_property
    def _cloud(self) -> object | None:
        from scipy.spatial import cKDTree

        return cKDTree(self.geometry.points) if len(self.geometry.points) else None

    def _bvh(self, faces: np.ndarray | None) -> tuple[object | None, np.ndarray]:
        """Embree's BVH over the given faces (None: all), cached, and the face index of each of its triangles."""
        g = self.geometry
        chosen = np.arange(len(g.faces)) if faces is None else faces
        key = b"all" if faces is None else chosen.tobytes()
        if key not in self._bvhs:
            tree = None
            if len(chosen):
                import point_cloud_utils as pcu

                tree = pcu.RayMeshIntersector(np.ascontiguousarray(g.vertices), np.ascontiguousarray(g.faces[chosen]))
            self._bvhs[key] = (tree, chosen)
        return self._bvhs[key]

    def _within(self, low: np.ndarray, high: np.ndarray, *, exclude: np.ndarray | None = None) -> np.ndarray:
        """Faces that can meet the box [low, high] (every face of a small mesh), less ``exclude``."""
        g = self.geometry
        key = (low.tobytes(), high.tobytes(), None if exclude is None else exclude.tobytes())
        if key in self._near_boxes:
            return self._near_boxes[key]
        keep = np.ones(len(g.faces), dtype=bool)
        if len(g.faces) >= 20000:  # a face meeting the box has every vertex within its longest edge of it
            _, large, edge = self._vertex_tree
            grow = edge * (1 + 1e-9) + 1e-9 * g.size
            near = np.all((g.vertices >= low - grow) & (g.vertices <= high + grow), axis=1)
            keep = near[g.faces].any(axis=1)
            keep[large] = True
        if exclude is not None:
            keep &= ~exclude
        self._near_boxes[key] = np.flatnonzero(keep)
        return self._near_boxes[key]

    def _cast(self, faces: np.ndarray | None, origin: np.ndarray, direction: np.ndarray, far: float
              ) -> tuple[np.ndarray, np.ndarray]:
        """First hit along unit rays within ``far``: (N,) distance (inf: none) and face (-1: none)."""
        tree, chosen = self._bvh(faces)
        distance = np.full(len(origin), np.inf)
        face = np.full(len(origin), -1, dtype=np.int64)
        if tree is None or not len(origin):
            return distance, face
        hit, _, t = tree.intersect_rays(np.ascontiguousarray(origin), np.ascontiguousarray(direction), 0.0, far)
        hit, t = np.asarray(hit).reshape(-1), np.asarray(t, dtype=np.float64).reshape(-1)
        ok = hit >= 0
        distance[ok], face[ok] = t[ok], chosen[hit[ok]]
        return distance, face

    def _normals(self, faces: np.ndarray) -> np.ndarray:
        """(K, 3) unnormalised normals of the given faces (right-handed: outward on closed components)."""
        tri = self.geometry.vertices[self.geometry.faces[faces]]
        return np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])

    def clearance(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Distance (N,) from each point to the nearest surface, and that surface's component (-1: a point
        cloud, or nothing at all: distance inf). points : (N, 3) float."""
        distance, component, _, _ = self._nearest(_points(points))
        return distance, component

    def measure(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`clearance` and :meth:`inside` of the same points with one closest-point query."""
        points = _points(points)
        distance, component, face, weights = self._nearest(points)
        return distance, component, self._inside(points, face, weights)

    def inside(self, points: np.ndarray) -> np.ndarray:
        """(N,) the closed component each point is inside of, -1 for none (see :meth:`_inside`)."""
        points = _points(points)
        _, _, face, weights = self._nearest(points)
        return self._inside(points, face, weights)

    def _nearest(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Distance, component, nearest face (-1: none or a point cloud) and the nearest surface point's
        barycentric weights (N, 3) in that face, for (N, 3) points."""
        g = self.geometry
        distance = np.full(len(points), np.inf)
        face = np.full(len(points), -1, dtype=np.int64)
        weights = np.zeros((len(points), 3))
        if len(g.faces) and len(points):
            import point_cloud_utils as pcu

            faces = self._candidates(points)
            chosen = g.faces if faces is None else g.faces[faces]
            # point-cloud-utils 0.34 answers a single query point wrongly (a (1, 3) array): ask two
            query = np.repeat(points, 2, axis=0) if len(points) == 1 else points
            found, index, bary = pcu.closest_points_on_mesh(query, np.ascontiguousarray(g.vertices),
                                                               np.ascontiguousarray(chosen))
            index = np.asarray(index)[: len(points)]
            distance = np.asarray(found, dtype=np.float64)[: len(points)]
            face = index if faces is None else faces[index]
            weights = np.asarray(bary, dtype=np.float64).reshape(-1, 3)[: len(points)]
        if self._cloud is not None and len(points):
            to_points = np.maximum(self._cloud.query(points)[0] - g.point_radius, 0.0)
            closer = to_points < distance
            distance, face = np.where(closer, to_points, distance), np.where(closer, -1, face)
        component = np.where(face >= 0, g.component[np.maximum(face, 0)], -1) if len(g.faces) else face
        return distance, component, face, weights

    @cached_property
    def _vertex_tree(self) -> tuple[object, np.ndarray, float]:
        """A k-d tree of the vertices, the few large faces (longest edge over 8x the median: always candidates)
        and the longest edge L of the others."""
        from scipy.spatial import cKDTree

        large, edge = self.geometry.edge_extent
        return cKDTree(self.geometry.vertices, balanced_tree=False, compact_nodes=False), large, edge

    def _candidates(self, points: np.ndarray) -> np.ndarray | None:
        """Indices of the faces that can hold the nearest surface point of any of ``points`` (None: all).

        The nearest vertex bounds a point's distance d from above; every point of a triangle lies within its
        longest edge L of each of its vertices, so the nearest triangle has a vertex within d + L of the point.
        Those faces (and the few large ones) are all the closest-point tree needs. Small meshes, many points,
        or balls that hold much of the mesh anyway take every face.
        """
        g = self.geometry
        if len(g.faces) < 20000 or len(points) > 5000:
            return None
        tree, large, edge = self._vertex_tree
        ball = tree.query(points)[0] + edge * (1 + 1e-9) + 1e-9 * g.size
        if tree.query_ball_point(points, ball, return_length=True).sum() > 2 * len(g.vertices):
            return None
        near = np.zeros(len(g.vertices), dtype=bool)
        near[np.concatenate([np.asarray(i, dtype=np.int64) for i in tree.query_ball_point(points, ball)])] = True
        faces = np.union1d(np.flatnonzero(near[g.faces].any(axis=1)), large)
        return faces if len(faces) < len(g.faces) // 2 else None

    def first_hit(self, start: np.ndarray, end: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Where each segment start -> end (N, 3) first meets a surface: the fraction (N,) along it in [0, 1]
        (nan: no surface) and the component hit (-1 for none)."""
        start, end = _points(start), _points(end)
        fraction = np.full(len(start), np.nan)
        component = np.full(len(start), -1, dtype=np.int64)
        length = np.linalg.norm(end - start, axis=1)
        moving = np.flatnonzero(length > 0)
        if not len(self.geometry.faces) or not len(moving):
            return fraction, component
        both = np.concatenate([start[moving], end[moving]])
        faces = self._within(both.min(axis=0), both.max(axis=0))
        direction = (end[moving] - start[moving]) / length[moving, None]
        t, face = self._cast(faces, start[moving], direction, float(length[moving].max()))
        hit = np.isfinite(t) & (t <= length[moving])
        index = moving[hit]
        fraction[index] = t[hit] / length[index]
        component[index] = self.geometry.component[face[hit]]
        return fraction, component

    def _inside(self, points: np.ndarray, face: np.ndarray, weights: np.ndarray) -> np.ndarray:
        """(N,) the closed component each point is inside of, -1 for none.

        Where the nearest surface point c lies on a closed component, the side of its angle-weighted
        pseudo-normal decides, exactly (Bærentzen and Aanæs 2005; closed components face outward): the face's
        normal inside a face, the sum of the two faces' normals on an edge, the incident faces' normals
        weighted by their angles at a vertex. Elsewhere (the nearest surface is open) three probe rays decide:
        the first surface a ray meets from inside a closed component is met from its back, and two of three
        probes must agree, which outvotes one grazing an edge.
        """
        g = self.geometry
        result = np.full(len(points), -1, dtype=np.int64)
        if not len(points) or not len(g.faces) or not g.closed.any():
            return result
        safe = np.maximum(face, 0)
        sided = np.flatnonzero((face >= 0) & g.closed[g.component[safe]])
        corners = weights[sided] > 1e-9  # which of the face's vertices the nearest point depends on
        tri = g.vertices[g.faces[face[sided]]]
        nearest = np.einsum("ij,ijk->ik", weights[sided], tri)
        normal = self._normals(face[sided])
        normal /= np.maximum(np.linalg.norm(normal, axis=1), 1e-300)[:, None]
        on_face = corners.sum(axis=1) == 3
        others = np.flatnonzero(~on_face)
        if len(others):
            normal[others] = self._pseudo_normals(face[sided[others]], corners[others])
        behind = np.einsum("ij,ij->i", points[sided] - nearest, normal) < 0
        result[sided[behind]] = g.component[face[sided[behind]]]
        unsided = np.ones(len(points), dtype=bool)
        unsided[sided] = False
        rest = np.flatnonzero(unsided)  # a mask, not setdiff1d: its sort was 2.2 of 6.0 s of a moving shot's poses
        if len(rest):
            result[rest] = self._probe(points[rest])
        return result

    def _pseudo_normals(self, faces: np.ndarray, corners: np.ndarray) -> np.ndarray:
        """(K, 3) pseudo-normals at the edge (two corners) or vertex (one corner) of the given faces."""
        g = self.geometry
        ends = [g.faces[f][c] for f, c in zip(faces, corners, strict=True)]
        marked = np.zeros(len(g.vertices), dtype=bool)
        marked[np.concatenate(ends)] = True
        around = np.flatnonzero(marked[g.faces].any(axis=1))  # every face touching one of those vertices
        unit = self._normals(around)
        unit /= np.maximum(np.linalg.norm(unit, axis=1), 1e-300)[:, None]
        tri = g.vertices[g.faces[around]]
        a, b = tri[:, [1, 2, 0]] - tri, tri[:, [2, 0, 1]] - tri  # (K, 3, 3): the two edges out of each corner
        angles = np.arctan2(np.linalg.norm(np.cross(a, b), axis=2), np.einsum("ijk,ijk->ij", a, b))
        incident: dict[int, list[tuple[int, float]]] = {}
        for row, k in zip(*np.nonzero(marked[g.faces[around]]), strict=True):
            incident.setdefault(int(g.faces[around[row], k]), []).append((int(row), float(angles[row, k])))
        result = np.zeros((len(faces), 3))
        for i, vertices in enumerate(ends):
            if len(vertices) == 1:  # a vertex: the incident faces weighted by their angles there
                for row, angle in incident[int(vertices[0])]:
                    result[i] += angle * unit[row]
            else:  # an edge: the faces holding both of its vertices
                first, second = ({row for row, _ in incident[int(v)]} for v in vertices)
                holding = first & second
                for row in holding:
                    result[i] += unit[row]
        return result

    def _probe(self, points: np.ndarray) -> np.ndarray:
        """The inside test by three probe rays (against every triangle)."""
        g = self.geometry
        votes = []
        for probe in _PROBES:
            _, face = self._cast(None, points, np.broadcast_to(probe, points.shape), np.inf)
            where = np.full(len(points), -1, dtype=np.int64)
            hit = np.flatnonzero(face >= 0)
            component = g.component[face[hit]]
            back = (self._normals(face[hit]) @ probe > 0) & g.closed[component]
            where[hit[back]] = component[back]
            votes.append(where)
        result = np.full(len(points), -1, dtype=np.int64)
        for a, b in ((0, 1), (0, 2), (1, 2)):
            agree = (votes[a] == votes[b]) & (votes[a] >= 0) & (result < 0)
            result[agree] = votes[a][agree]
        return result

    @cached_property
    def _model_boxes(self) -> np.ndarray:
        """(C, 2, 3) the bounding box of each component's model (all components of the same model; without
        models, of the same mesh name)."""
        g = self.geometry
        names, of_component = np.unique(np.array(g.models or g.names), return_inverse=True)
        of_component = of_component.reshape(-1)
        vertex_name = np.zeros(len(g.vertices), dtype=np.int64)
        vertex_name[g.faces.reshape(-1)] = np.repeat(of_component[g.component], 3)
        used = np.zeros(len(g.vertices), dtype=bool)
        used[g.faces.reshape(-1)] = True
        if len(names) == 1:
            corners = g.vertices[used]
            return np.broadcast_to(np.stack([corners.min(axis=0), corners.max(axis=0)]), (len(g.names), 2, 3))
        order = np.flatnonzero(used)[np.argsort(vertex_name[used], kind="stable")]
        starts = np.searchsorted(vertex_name[order], np.arange(len(names)))  # every name has vertices
        low = np.minimum.reduceat(g.vertices[order], starts, axis=0)
        high = np.maximum.reduceat(g.vertices[order], starts, axis=0)
        return np.stack([low, high], axis=1)[of_component]

    def blocked(self, eye: np.ndarray, point: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Whether a surface lies between each eye and the point it looks at (N, 3), and the component (N,)
        that hides it (-1: none).

        A point belongs to the model whose bounding box holds it (a model: a top-level node of the scene with
        everything below it, so an orbit aimed at a truck's centre sees the truck, not its parts as obstacles):
        that model's surfaces never hide it. A point within the scene's bounds but in no model's box (an
        orbit's centre between a scene's pieces, a point in a street) is the scene's as a whole: nothing in
        it hides that point. Nor does a surface the point lies on (within 1e-6 of the scene's size).
        """
        eye, point = _points(eye), _points(point)
        g = self.geometry
        hidden = np.zeros(len(eye), dtype=bool)
        blocker = np.full(len(eye), -1, dtype=np.int64)
        length = np.linalg.norm(point - eye, axis=1)
        tolerance = 1e-6 * g.size
        rays = np.flatnonzero(length > tolerance)
        if not len(g.faces) or not len(rays):
            return hidden, blocker
        box = self._model_boxes
        holds = np.all((point[rays, None] >= box[None, :, 0] - tolerance)
                       & (point[rays, None] <= box[None, :, 1] + tolerance), axis=2)  # (R, C)
        low, high = g.vertices.min(axis=0) - tolerance, g.vertices.max(axis=0) + tolerance
        of_scene = ~holds.any(axis=1) & np.all((point[rays] >= low) & (point[rays] <= high), axis=1)
        rays, holds = rays[~of_scene], holds[~of_scene]
        if not len(rays):
            return hidden, blocker
        always = holds.all(axis=0)  # components looked into from every frame: never obstacles
        both = np.concatenate([eye[rays], point[rays]])
        faces = self._within(both.min(axis=0), both.max(axis=0), exclude=always[g.component])
        origin, direction = eye[rays], (point[rays] - eye[rays]) / length[rays, None]
        remaining = length[rays] - tolerance
        todo = np.arange(len(rays))
        for _ in range(8):  # step past surfaces of the mesh looked into
            t, face = self._cast(faces, origin[todo], direction[todo], float(remaining[todo].max()))
            hit = np.isfinite(t) & (t < remaining[todo])
            component = g.component[np.maximum(face, 0)]
            own = hit & holds[todo, component]
            stop = hit & ~own
            hidden[rays[todo[stop]]] = True
            blocker[rays[todo[stop]]] = component[stop]
            step = t[own] + 1e-7 * g.size
            origin[todo[own]] += direction[todo[own]] * step[:, None]
            remaining[todo[own]] -= step
            todo = todo[own]
            if not len(todo):
                break
        return hidden, blocker


def _points(points: np.ndarray) -> np.ndarray:
    """(N, 3) float64, C-contiguous (what the engine takes)."""
    return np.ascontiguousarray(np.asarray(points, dtype=np.float64).reshape(-1, 3))

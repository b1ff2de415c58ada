"""Scene geometry for the checks: world-space triangles grouped into components, closed ones facing out. No OpenGL.

The scene is flattened once into world-space triangles (:class:`Geometry`), each face tagged with its
*component*: a set of faces of one mesh node connected through shared vertices (coincident vertices merged,
so flat-shaded meshes count as connected). A component is **closed** when every directed edge (a, b) of its
faces is matched by exactly one reversed edge (b, a): a watertight, consistently oriented surface, which has
an inside. Closed components are oriented outward (by their signed volume) when the geometry is built. Open
components (scans, single walls, CAD without caps) have no inside; they still give clearance and crossings.

Moving objects: :func:`object_geometry_local` builds an object's geometry once, in its own frame; the checks
move the camera (or the scene's vertices) into that frame at every sample instead of moving the triangles
(:mod:`flythrough.checks.moving`). :func:`geometry_of` takes (name, mesh, transform) triples. Point clouds are
kept as points with a radius: they count for clearance (distance to the nearest point minus the radius), not
for crossings or inside.
The queries on it are :class:`flythrough.checks.collide.Collider`'s. A Geometry depends only on the scene's
content, so it is kept in the user's cache (:func:`cached_geometry`) and a second run skips building it.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable, Iterable
from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np

from flythrough.scene.nodes import node_label


@dataclass(frozen=True, eq=False)
class Geometry:
    """World-space triangles grouped into components, plus point-cloud points.

    vertices : (V, 3) float; faces : (F, 3) int; component : (F,) int, the component of each face;
    names : the mesh (node) name of each component; closed : (C,) bool, whether it has an inside;
    points : (M, 3) float, point-cloud points, with ``point_radius`` (scene units);
    models : the model each component belongs to (the top-level node of the scene it hangs under: a truck's
    wheels and body are one model); empty: each mesh name is a model of its own.
    """

    vertices: np.ndarray
    faces: np.ndarray
    component: np.ndarray
    names: tuple[str, ...]
    closed: np.ndarray
    points: np.ndarray
    point_radius: float = 0.0
    models: tuple[str, ...] = ()

    @cached_property
    def vertex_bounds(self) -> np.ndarray:
        """(2, 3) the box of the triangles' vertices (min, max); (inf, -inf) without any."""
        return _box(self.vertices)

    @cached_property
    def bounds(self) -> np.ndarray:
        """(2, 3) the box of the vertices and the point-cloud points; (inf, -inf) without any (measured once:
        the checks, the clip planes and the tolerances all take it)."""
        if not len(self.points):
            return self.vertex_bounds
        low, high = _box(self.points)
        return np.stack([np.minimum(self.vertex_bounds[0], low), np.maximum(self.vertex_bounds[1], high)])

    @cached_property
    def size(self) -> float:
        """The diagonal of the geometry's bounding box (1 for empty geometry): the scale of tolerances."""
        empty = not (len(self.vertices) or len(self.points))
        diagonal = 0.0 if empty else float(np.linalg.norm(self.bounds[1] - self.bounds[0]))
        return diagonal or 1.0

    @cached_property
    def edge_extent(self) -> tuple[np.ndarray, float]:
        """The few large faces (longest edge over 8x the median) and the longest edge of the others: what the
        collider's candidate search needs (:meth:`~flythrough.checks.collide.Collider._candidates`). Kept in the
        user's cache with the geometry, as it costs a pass over every triangle."""
        if not len(self.faces):
            return np.zeros(0, dtype=np.int64), 0.0
        a, b, c = (self.vertices[self.faces[:, k]] for k in range(3))
        squares = [np.einsum("ij,ij->i", e, e) for e in (b - a, c - b, a - c)]
        longest = np.sqrt(np.maximum(np.maximum(squares[0], squares[1]), squares[2]))
        large = longest > 8.0 * float(np.median(longest))
        return np.flatnonzero(large), float(longest[~large].max()) if (~large).any() else 0.0


def _box(points: np.ndarray) -> np.ndarray:
    """(2, 3) min and max of (N, 3) points, (inf, -inf) for none; a column at a time (15x faster than
    ``min(axis=0)`` across the rows of a C-ordered array, the same values)."""
    if not len(points):
        return np.array([np.full(3, np.inf), np.full(3, -np.inf)])
    return np.array([[points[:, k].min() for k in range(3)], [points[:, k].max() for k in range(3)]])


def geometry_of(parts: Iterable[tuple[str, object, np.ndarray]], *, point_radius: float = 0.0) -> Geometry:
    """A :class:`Geometry` of named parts: (name, trimesh.Trimesh or trimesh.PointCloud, (4, 4) transform)."""
    vertices, faces, component, names, closed, points = [], [], [], [], [], []
    offset = 0
    for name, mesh, transform in parts:
        transform = np.asarray(transform, dtype=np.float64)
        faces_of = getattr(mesh, "faces", None)
        world = np.asarray(mesh.vertices, dtype=np.float64)
        if not np.array_equal(transform, np.eye(4)):
            world = world @ transform[:3, :3].T + transform[:3, 3]
        if faces_of is None or len(faces_of) == 0:
            points.append(world)
            continue
        tris = np.asarray(faces_of, dtype=np.int64)
        finite = np.isfinite(world).all(axis=1)
        if not finite.all():  # read without trimesh's clean-up: drop faces on NaN or infinite vertices
            tris = tris[finite[tris].all(axis=1)]
        if not len(tris):
            continue
        merged, tris = _merge(world, tris)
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
        faces=stack(faces, (0, 3)).astype(np.int64, copy=False),
        component=stack(component, (0,)).astype(np.int64, copy=False),
        names=tuple(names),
        closed=np.array(closed, dtype=bool),
        points=stack(points, (0, 3)),
        point_radius=float(point_radius),
    )


def scene_geometry(scene: object, *, point_radius: float = 0.0, file: str | None = None) -> Geometry:
    """The :class:`Geometry` of a trimesh.Scene: one part per node that holds geometry, named after the node
    (a node the file left unnamed after ``file`` and its index, ``truck.glb/3``), each in the model of its
    top-level node; point-cloud points are spheres of ``point_radius`` (scene units)."""
    label = (lambda node: node_label(node, file=file)) if file else str
    parts, model = [], {}
    for node in scene.graph.nodes_geometry:
        transform, key = scene.graph[node]
        parts.append((label(node), scene.geometry[key], transform))
        model[label(node)] = label(_top_node(scene, node))
    geometry = geometry_of(parts, point_radius=point_radius)
    return replace(geometry, models=tuple(model[name] for name in geometry.names))


def _top_node(scene: object, node: str) -> str:
    """The ancestor of ``node`` just below the scene's root frame (the node itself at the top level)."""
    parents, root = scene.graph.transforms.parents, scene.graph.base_frame
    while parents.get(node, root) != root:
        node = parents[node]
    return node


def object_geometry_local(item: object, *, point_radius: float = 0.0) -> Geometry:
    """The :class:`Geometry` of an animated object in its own frame (a
    :class:`~flythrough.scene.nodes.ObjectGeometry`: its parts' local transforms and geometry keys of its
    scene), each part named after its geometry key; the checks place it with the object's transform per sample."""
    return geometry_of([(key, item.scene.geometry[key], local) for local, key in item.parts],
                       point_radius=point_radius)


def component_subset(geometry: Geometry, components: np.ndarray) -> Geometry:
    """The faces of the given components (indices) alone, as a Geometry of their own (no points); its
    component k is ``components[k]`` of ``geometry``."""
    components = np.asarray(components, dtype=np.int64)
    keep = np.isin(geometry.component, components)
    faces = geometry.faces[keep]
    used, inverse = np.unique(faces, return_inverse=True)
    renumber = np.full(len(geometry.names), -1, dtype=np.int64)
    renumber[components] = np.arange(len(components))
    return Geometry(vertices=geometry.vertices[used], faces=inverse.reshape(-1, 3).astype(np.int64),
                    component=renumber[geometry.component[keep]], names=tuple(geometry.names[k] for k in components),
                    closed=geometry.closed[components], points=np.zeros((0, 3)),
                    models=tuple(geometry.models[k] for k in components) if geometry.models else ())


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

    ordered = np.sort(key)
    even, odd = ordered[0::2], ordered[1::2]
    if len(key) % 2 == 0 and (even & 1 == 0).all() and (odd == even + 1).all() and (even[1:] > odd[:-1]).all():
        return np.zeros(len(faces), dtype=np.int64), np.array([True])  # every edge once each way: closed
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
    if not closed.any():
        return faces
    x, y, z = (vertices[:, k][faces] for k in range(3))
    # divergence theorem with the field (0, 0, z): volume = sum of mean z times the signed xy-area, per face
    area = (x[:, 1] - x[:, 0]) * (y[:, 2] - y[:, 0]) - (x[:, 2] - x[:, 0]) * (y[:, 1] - y[:, 0])
    signed = np.bincount(labels, weights=z.sum(axis=1) * area, minlength=len(closed))
    flip = closed[labels] & (signed[labels] < 0)
    if not flip.any():
        return faces
    out = faces.copy()
    out[flip] = out[flip][:, ::-1]
    return out


# ---------------------------------------------------------------------------------------------------------------
# The user's cache (flythrough.output.cache): a Geometry depends only on the scene's content

_CACHE_KIND = "geometry"
_CACHE_VERSION = 1  # of the arrays' layout and of how a Geometry is built: bump to ignore older entries


def geometry_key(content: str, *, static: tuple[str, ...] = (), point_radius: float = 0.0, processed: bool,
                 file: str | None = None) -> str:
    """The cache key of a scene's geometry: its content hash, the animated nodes left out of it, the points'
    radius, whether trimesh's load-time clean-up ran on it and the file name unnamed nodes are named after."""
    text = json.dumps([_CACHE_VERSION, content, sorted(static), float(point_radius), bool(processed), file])
    return hashlib.sha256(text.encode()).hexdigest()[:40]


def cached_geometry(key: str, build: Callable[[], Geometry]) -> Geometry:
    """The geometry stored under ``key`` when a whole, consistent one is there, else ``build()`` (then stored)."""
    from flythrough.output import cache

    stored = cache.load(_CACHE_KIND, key)
    geometry = None if stored is None else _from_arrays(stored)
    if geometry is not None:
        return geometry
    geometry = build()
    cache.store(_CACHE_KIND, key, {
        "vertices": geometry.vertices, "faces": geometry.faces, "component": geometry.component,
        "names": np.array(json.dumps(list(geometry.names))), "closed": geometry.closed, "points": geometry.points,
        "point_radius": np.array(geometry.point_radius), "models": np.array(json.dumps(list(geometry.models))),
        "large": geometry.edge_extent[0], "edge": np.array(geometry.edge_extent[1]),
    })  # fmt: skip
    return geometry


def _from_arrays(arrays: dict[str, np.ndarray]) -> Geometry | None:
    """A Geometry of stored arrays when every one has the type, shape and range a built one has, else None."""
    try:
        vertices, faces, component = arrays["vertices"], arrays["faces"], arrays["component"]
        closed, points, radius = arrays["closed"], arrays["points"], arrays["point_radius"]
        large, edge = arrays["large"], arrays["edge"]
        names, models = json.loads(str(arrays["names"])), json.loads(str(arrays["models"]))
    except (KeyError, ValueError, TypeError):
        return None
    count = len(closed)
    checks = (
        vertices.dtype == np.float64 and vertices.ndim == 2 and vertices.shape[1] == 3,
        faces.dtype == np.int64 and faces.ndim == 2 and faces.shape[1] == 3,
        component.dtype == np.int64 and component.shape == (len(faces),),
        closed.dtype == np.bool_ and closed.ndim == 1,
        points.dtype == np.float64 and points.ndim == 2 and points.shape[1] == 3,
        radius.dtype == np.float64 and radius.shape == () and np.isfinite(radius) and radius >= 0,
        isinstance(names, list) and len(names) == count and all(isinstance(n, str) for n in names),
        isinstance(models, list) and len(models) in (0, count) and all(isinstance(n, str) for n in models),
        large.dtype == np.int64 and large.ndim == 1 and edge.dtype == np.float64 and edge.shape == (),
        np.isfinite(edge) and edge >= 0,
    )
    if not all(checks) or not (np.isfinite(vertices).all() and np.isfinite(points).all()):
        return None
    if len(faces) and not (faces.min() >= 0 and faces.max() < len(vertices)
                           and component.min() >= 0 and component.max() < count):
        return None
    if len(large) and not (large.min() >= 0 and large.max() < len(faces) and (np.diff(large) > 0).all()):
        return None
    geometry = Geometry(vertices=vertices, faces=faces, component=component, names=tuple(names), closed=closed,
                        points=points, point_radius=float(radius), models=tuple(models))
    geometry.__dict__["edge_extent"] = (large, float(edge))  # the cached_property, as stored
    return geometry

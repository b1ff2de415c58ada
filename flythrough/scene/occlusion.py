"""Baked ambient occlusion: how much of each vertex's sky its surroundings hide, found once per scene.

Every vertex of the static triangle meshes casts the same fixed rays (a Fibonacci spiral over the unit disc lifted
onto the hemisphere about its normal: cosine-weighted, so the fraction that hits is the fraction of ambient light
the surroundings take) into all static triangles, with the BVH engine the scene checks use (point-cloud-utils'
Embree). A ray is blocked if it meets a triangle between 1 % and 100 % of ``distance``; the vertex's factor is
``1 - strength * blocked / rays``. Only hit or miss is used, never where, so the result does not depend on how the
BVH was built: the same scene bakes the same bits in every run and process. The factor multiplies the vertex
colours, so it is in every frame identically; what it costs a frame is the triangles it needs.

A vertex factor is only as fine as the mesh: :func:`refine` first splits the triangles with an edge longer than a
fraction of the distance (a floor made of two triangles would otherwise get no contact shadow at all) into strips
of triangles that size. Those are drawn in every frame, so they are as few as the size allows: llvmpipe's cost
grows with the triangles' count and edges (halving every edge of a triangle again and again, as at first, made the
gallery's walls 65 k slivers and its frames 2.9x as slow; the strips, 1.5x).

Bakes are kept in the user's cache (:mod:`flythrough.output.cache`) under the scene's digest; an entry is used
only if it is a float32 array of exactly the vertex count with every value in [0, 1].
"""

from __future__ import annotations

import hashlib
import itertools

import numpy as np

from flythrough.output import cache

#: Rays per vertex: a blocked share resolves to 1/48 (2 %), a level in 255 is 0.4 %.
RAYS = 48
_KIND = "occlusion"
_VERSION = f"2-{RAYS}"  # of the bake and its vertices (2: the strips): a change misses every older entry
_CHUNK = 1 << 16  # vertices per ray batch: 3 M rays, ~150 MB of origins and directions
_NEAR = 0.01  # of the distance: hits closer than this are the vertex's own faces (smooth normals at an edge)
_MAX_FACES = 4_000_000  # refine no further than this many triangles in one mesh


def hemisphere(count: int = RAYS) -> np.ndarray:
    """(count, 3) unit directions about +Z, cosine-weighted: the Fibonacci (Vogel) spiral's points of the unit
    disc, each lifted to the hemisphere (Malley's method). Fixed: the same directions on every run."""
    index = np.arange(count, dtype=np.float64) + 0.5
    radius = np.sqrt(index / count)
    angle = index * np.pi * (3.0 - np.sqrt(5.0))
    return np.column_stack([radius * np.cos(angle), radius * np.sin(angle), np.sqrt(1.0 - radius * radius)])


def refine(positions: np.ndarray, faces: np.ndarray, attributes: dict[str, np.ndarray], max_edge: float
           ) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """Split the triangles with an edge longer than ``max_edge`` into strips of triangles about ``max_edge``
    across (attributes interpolated linearly), with at most a few million triangles in all. Each long edge is
    cut into equal parts, the same for both faces that share it, so no crack opens. attributes : per-vertex
    arrays (uv, colours), None values left out. Returns (positions, faces, attributes); a mesh that needs none
    as it is.

    The split triangles are drawn in every frame, so they are as few as their size allows: a long thin face (a
    wall's side) becomes one strip of them, not the thousands of slivers that halving all its edges again and
    again made (65 k on the gallery's walls, whose frames took 2.9x as long)."""
    positions, faces = np.asarray(positions, dtype=np.float64), np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    corners = positions[faces]
    lengths = np.linalg.norm(corners - np.roll(corners, -1, axis=1), axis=2)  # edge k: corner k to k + 1
    long = np.flatnonzero(lengths.max(axis=1, initial=0.0) > max_edge)
    if not len(long):
        return positions, faces, attributes
    # about 4 area / max_edge^2 triangles each (and a strip along a sliver): a longer max_edge keeps them capped
    area = 0.5 * np.linalg.norm(np.cross(corners[long, 1] - corners[long, 0], corners[long, 2] - corners[long, 0]),
                                axis=1)
    expected = float(np.sum(4.0 * area / max_edge**2 + 2.0 * lengths[long].max(axis=1) / max_edge))
    max_edge *= max(1.0, np.sqrt(expected / max(_MAX_FACES - len(faces), 1)))
    points = _Points(positions, {name: value for name, value in attributes.items() if value is not None})
    made: list[tuple[int, int, int]] = []
    for face in long:
        apex, b, c = np.roll(faces[face], -int(np.argmin(lengths[face])) - 2)  # the apex faces the shortest edge
        made += _strip(points.side(apex, b, max_edge), points.side(apex, c, max_edge), points.side(b, c, max_edge),
                       points, max_edge)
    positions, own = points.arrays()
    faces = np.concatenate([np.delete(faces, long, axis=0), np.array(made, dtype=np.int64).reshape(-1, 3)])
    positions, faces, own = _split_long_edges(positions, faces, own, max_edge)
    kept = {name: np.rint(value).astype(attributes[name].dtype) if np.issubdtype(attributes[name].dtype, np.integer)
            else value.astype(attributes[name].dtype) for name, value in own.items()}  # 8-bit colours stay 8-bit
    return positions, faces, {**attributes, **kept}


def _strip(ab: list[int], ac: list[int], bc: list[int], points: _Points, max_edge: float
           ) -> list[tuple[int, int, int]]:
    """The triangles of the face (a, b, c) (its winding) whose sides' vertices are ``ab``, ``ac`` and ``bc``:
    rungs from side ab to side ac, stepping along both sides in proportion, each rung cut into parts no longer
    than ``max_edge``; between two rungs the triangles zip their vertices in the order of their parameters."""
    made: list[tuple[int, int, int]] = []
    old, n, m = [ab[0]], len(ab) - 1, len(ac) - 1
    steps = max(n, m)
    for step in range(1, steps + 1):  # the longer side a vertex a step, the other one or none
        i, j = (step * n + steps // 2) // steps, (step * m + steps // 2) // steps
        new = bc if step == steps else points.rung(ab[i], ac[j], max_edge)
        p = q = 0
        while p < len(old) - 1 or q < len(new) - 1:
            if q < len(new) - 1 and (p == len(old) - 1 or (q + 1) * (len(old) - 1) <= (p + 1) * (len(new) - 1)):
                triangle, q = (old[p], new[q], new[q + 1]), q + 1
            else:
                triangle, p = (old[p], new[q], old[p + 1]), p + 1
            if len(set(triangle)) == 3:  # rungs that share an end meet in it
                made.append(triangle)
        old = new
    return made


def _split_long_edges(positions: np.ndarray, faces: np.ndarray, own: dict[str, np.ndarray], max_edge: float
                      ) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """The few edges a strip leaves longer than ``max_edge`` (between two rungs): each face's longest, if long,
    halved for both faces that share it until none is; a face with one, two or three halved edges becomes two,
    three or four."""
    for _ in range(32):
        ends = np.sort(np.stack([faces, np.roll(faces, -1, axis=1)], axis=2), axis=2).reshape(-1, 2)
        keys, inverse = np.unique(ends[:, 0] * len(positions) + ends[:, 1], return_inverse=True)
        unique = np.column_stack([keys // len(positions), keys % len(positions)])
        length = np.linalg.norm(positions[unique[:, 0]] - positions[unique[:, 1]], axis=1)
        inverse = inverse.reshape(-1, 3)  # edge k of a face runs from its corner k to k + 1
        longest = np.take_along_axis(inverse, np.argmax(length[inverse], axis=1)[:, None], axis=1)[:, 0]
        long = np.zeros(len(unique), dtype=bool)
        long[longest[length[longest] > max_edge]] = True  # each face's longest edge, if long
        marks = long[inverse]
        if not long.any() or len(faces) + 3 * int(marks.any(axis=1).sum()) > _MAX_FACES:
            break
        middle = np.full(len(unique), -1, dtype=np.int64)
        middle[long] = len(positions) + np.arange(int(long.sum()))
        ends = unique[long]
        positions = np.concatenate([positions, 0.5 * (positions[ends[:, 0]] + positions[ends[:, 1]])])
        own = {name: np.concatenate([value, 0.5 * (value[ends[:, 0]] + value[ends[:, 1]])])
               for name, value in own.items()}
        faces = _split_faces(positions, faces, marks, middle[inverse])
    return positions, faces, own


def _split_faces(positions: np.ndarray, faces: np.ndarray, marks: np.ndarray, middles: np.ndarray) -> np.ndarray:
    """The faces (F, 3) with their marked edges split at ``middles`` (F, 3): vertex indices, edge k from corner
    k to k + 1. Each face is first turned so its marked edges come first; its winding is kept."""
    count = marks.sum(axis=1)
    # the turn that brings the face's pattern to: one mark on edge 0, two on edges 0 and 1, three
    first = np.where(count == 2, np.argmin(marks, axis=1) + 1, np.argmax(marks, axis=1)) % 3
    turn = (first[:, None] + np.arange(3)) % 3
    v = np.take_along_axis(faces, turn, axis=1)
    m = np.take_along_axis(middles, turn, axis=1)
    v0, v1, v2, m0, m1, m2 = v[:, 0], v[:, 1], v[:, 2], m[:, 0], m[:, 1], m[:, 2]
    out = [faces[count == 0]]
    one = count == 1
    out += [np.column_stack([v0, m0, v2])[one], np.column_stack([m0, v1, v2])[one]]
    two = count == 2  # the corner between the split edges cut off; the rest, a quad, cut by its shorter diagonal
    short = (np.linalg.norm(positions[v0] - positions[m1], axis=1)
             <= np.linalg.norm(positions[m0] - positions[v2], axis=1))
    out += [np.column_stack([m0, v1, m1])[two],
            np.where(short[:, None], np.column_stack([v0, m0, m1]), np.column_stack([v0, m0, v2]))[two],
            np.where(short[:, None], np.column_stack([v0, m1, v2]), np.column_stack([m0, m1, v2]))[two]]
    three = count == 3
    out += [np.column_stack(corners)[three] for corners in ((v0, m0, m2), (m0, v1, m1), (m2, m1, v2), (m0, m1, m2))]
    return np.concatenate(out)


class _Points:
    """A mesh's vertices and per-vertex attributes with the points added between them (linearly interpolated)."""

    def __init__(self, positions: np.ndarray, attributes: dict[str, np.ndarray]) -> None:
        self._columns = [positions, *(np.asarray(value, dtype=np.float64).reshape(len(positions), -1)
                                      for value in attributes.values())]
        self._names, self._shapes = list(attributes), [np.shape(value)[1:] for value in attributes.values()]
        self._base = np.concatenate(self._columns, axis=1)
        self._added: list[np.ndarray] = []
        self._sides: dict[tuple[int, int], list[int]] = {}

    def _row(self, index: int) -> np.ndarray:
        return self._base[index] if index < len(self._base) else self._added[index - len(self._base)]

    def between(self, u: int, v: int, t: float) -> int:
        """A new vertex at t of the way from vertex u to vertex v."""
        self._added.append(self._row(u) + t * (self._row(v) - self._row(u)))
        return len(self._base) + len(self._added) - 1

    def rung(self, u: int, v: int, max_edge: float) -> list[int]:
        """Vertices u, v and new ones between them, equally spaced at most ``max_edge`` apart."""
        parts = int(np.ceil(np.linalg.norm(self._row(v)[:3] - self._row(u)[:3]) / max_edge))
        return [u, *(self.between(u, v, k / parts) for k in range(1, parts)), v]

    def side(self, u: int, v: int, max_edge: float) -> list[int]:
        """:meth:`rung` along an edge of the mesh: its vertices made once, from its lower vertex, for both faces."""
        key = (min(u, v), max(u, v))
        if key not in self._sides:
            self._sides[key] = self.rung(*key, max_edge)
        return self._sides[key] if u == key[0] else self._sides[key][::-1]

    def arrays(self) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """(positions (N, 3), the attributes) of all the vertices."""
        rows = np.concatenate([self._base, np.array(self._added).reshape(-1, self._base.shape[1])])
        widths = np.cumsum([0, *(column.shape[1] for column in self._columns)])
        columns = [rows[:, start:end] for start, end in itertools.pairwise(widths)]
        return columns[0], {name: column.reshape(-1, *shape) for name, column, shape
                            in zip(self._names, columns[1:], self._shapes, strict=True)}


def bake(points: np.ndarray, normals: np.ndarray, vertices: np.ndarray, faces: np.ndarray, *, distance: float,
         strength: float) -> np.ndarray:
    """(N,) float32 occlusion factors in [1 - strength, 1] of ``points`` (N, 3) with unit ``normals`` (N, 3)
    among the triangles (``vertices`` (V, 3), ``faces`` (F, 3)); rays reach ``distance`` scene units."""
    import point_cloud_utils as pcu

    points, normals = np.asarray(points, dtype=np.float64), np.asarray(normals, dtype=np.float64)
    blocked = np.zeros(len(points), dtype=np.int64)
    if not len(faces) or not len(points):
        return np.ones(len(points), dtype=np.float32)
    tree = pcu.RayMeshIntersector(np.ascontiguousarray(vertices, dtype=np.float64),
                                  np.ascontiguousarray(faces, dtype=np.int32))
    local = hemisphere()
    for start in range(0, len(points), _CHUNK):
        n = normals[start : start + _CHUNK]
        helper = np.where(np.abs(n[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
        tangent = np.cross(helper, n)
        tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-300)
        bitangent = np.cross(n, tangent)
        directions = (local[None, :, :1] * tangent[:, None] + local[None, :, 1:2] * bitangent[:, None]
                      + local[None, :, 2:] * n[:, None]).reshape(-1, 3)
        origins = np.repeat(points[start : start + _CHUNK], len(local), axis=0)
        hit, _, _ = tree.intersect_rays(np.ascontiguousarray(origins), np.ascontiguousarray(directions),
                                        _NEAR * distance, distance)
        blocked[start : start + _CHUNK] = (np.asarray(hit).reshape(-1, len(local)) >= 0).sum(axis=1)
    factor = 1.0 - strength * blocked / len(local)
    return np.where(np.linalg.norm(normals, axis=1) > 0, factor, 1.0).astype(np.float32)


def cached_bake(digest: str, count: int, compute: object) -> np.ndarray:
    """The (count,) factors kept for the scene ``digest`` if the entry is exactly that (float32, in [0, 1]),
    else ``compute()``'s, then kept."""
    key = hashlib.sha256(f"{digest}:{_VERSION}".encode()).hexdigest()
    stored = cache.load(_KIND, key)
    factor = None if stored is None else stored.get("factor")
    if (factor is not None and factor.dtype == np.float32 and factor.shape == (count,)
            and bool(np.all((factor >= 0.0) & (factor <= 1.0)))):
        return factor
    factor = compute()
    cache.store(_KIND, key, {"factor": factor})
    return factor


def _triangles(mesh: object) -> list[object]:
    """The mesh's primitives occlusion applies to: triangles drawn once (not a point cloud's instanced discs)."""
    from flythrough.gl.platform import load_pyrender

    mode = load_pyrender().constants.GLTF.TRIANGLES
    return [p for p in mesh.primitives if p.mode == mode and p.poses is None and p.indices is not None]


def occlude(scene: object, nodes: list[object], *, distance: float, strength: float, digest: str) -> None:
    """Multiply the vertex colours of the static mesh ``nodes`` of the pyrender ``scene`` by their baked
    occlusion among each other (see the module); a mesh several nodes share gets a copy per node first."""
    from flythrough.gl.platform import load_pyrender

    pyrender = load_pyrender()
    seen: set[int] = set()
    parts, points, normals, vertices, faces, offset = [], [], [], [], [], 0
    for node in nodes:
        if id(node.mesh) in seen:
            node.mesh = pyrender.Mesh(primitives=[_copy(pyrender, p) for p in node.mesh.primitives])
        seen.add(id(node.mesh))
        pose = scene.get_pose(node)
        normal_matrix = np.linalg.inv(pose[:3, :3]).T
        for primitive in _triangles(node.mesh):
            world = np.asarray(primitive.positions, dtype=np.float64) @ pose[:3, :3].T + pose[:3, 3]
            turned = np.asarray(primitive.normals, dtype=np.float64) @ normal_matrix.T
            length = np.linalg.norm(turned, axis=1, keepdims=True)
            parts.append(primitive)
            points.append(world)
            normals.append(turned / np.where(length > 0, length, 1.0))
            vertices.append(world)
            faces.append(np.asarray(primitive.indices, dtype=np.int64).reshape(-1, 3) + offset)
            offset += len(world)
    if not parts:
        return
    points_all, normals_all = np.concatenate(points), np.concatenate(normals)
    factor = cached_bake(digest, len(points_all), lambda: bake(
        points_all, normals_all, points_all, np.concatenate(faces), distance=distance, strength=strength))
    start = 0
    for primitive in parts:
        own = factor[start : start + len(primitive.positions)]
        start += len(own)
        colours = (np.ones((len(own), 4), np.float32) if primitive.color_0 is None
                   else np.array(primitive.color_0, dtype=np.float32))
        colours[:, :3] *= own[:, None]
        primitive.color_0 = colours


def _copy(pyrender: object, primitive: object) -> object:
    copy = pyrender.Primitive(positions=primitive.positions, normals=primitive.normals,
                              texcoord_0=primitive.texcoord_0, color_0=primitive.color_0,
                              material=primitive.material, mode=primitive.mode)
    copy._indices = primitive._indices  # uint32 as flythrough.scene.meshes keeps them
    return copy

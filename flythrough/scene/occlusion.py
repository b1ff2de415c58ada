"""Baked ambient occlusion: how much of each vertex's sky its surroundings hide, found once per scene.

Every vertex of the static triangle meshes casts the same fixed rays (a Fibonacci spiral over the unit disc lifted
onto the hemisphere about its normal: cosine-weighted, so the fraction that hits is the fraction of ambient light
the surroundings take) into all static triangles, with the BVH engine the scene checks use (point-cloud-utils'
Embree). A ray is blocked if it meets a triangle between 1 % and 100 % of ``distance``; the vertex's factor is
``1 - strength * blocked / rays``. Only hit or miss is used, never where, so the result does not depend on how the
BVH was built: the same scene bakes the same bits in every run and process. The factor multiplies the vertex
colours, so it is in every frame identically, at no cost per frame.

A vertex factor is only as fine as the mesh: :func:`refine` first splits triangles longer than a fraction of the
distance (a floor made of two triangles would otherwise get no contact shadow at all).

Bakes are kept in the user's cache (:mod:`flythrough.output.cache`) under the scene's digest; an entry is used
only if it is a float32 array of exactly the vertex count with every value in [0, 1].
"""

from __future__ import annotations

import hashlib

import numpy as np

from flythrough.output import cache

#: Rays per vertex: a blocked share resolves to 1/48 (2 %), a level in 255 is 0.4 %.
RAYS = 48
_KIND = "occlusion"
_VERSION = f"1-{RAYS}"  # of the bake itself: a change to it misses every older entry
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
    """Split (at edge midpoints, attributes interpolated) the triangles whose longest edge exceeds ``max_edge``
    until none does, or the mesh would pass a few million triangles. attributes : per-vertex arrays (uv,
    colours), None values left out. Returns (positions, faces, attributes); a mesh that needs none as it is."""
    import trimesh

    own = {name: value for name, value in attributes.items() if value is not None}
    positions, faces = np.asarray(positions, dtype=np.float64), np.asarray(faces, dtype=np.int64)
    for _ in range(16):
        corners = positions[faces]
        longest = np.max(np.linalg.norm(corners - np.roll(corners, 1, axis=1), axis=2), axis=1)
        long = np.flatnonzero(longest > max_edge)
        if not len(long) or len(faces) + 3 * len(long) > _MAX_FACES:
            break
        if own:
            positions, faces, own = trimesh.remesh.subdivide(positions, faces, face_index=long, vertex_attributes=own)
        else:
            positions, faces = trimesh.remesh.subdivide(positions, faces, face_index=long)
    kept = {name: np.rint(value).astype(attributes[name].dtype) if np.issubdtype(attributes[name].dtype, np.integer)
            else value.astype(attributes[name].dtype) for name, value in own.items()}  # 8-bit colours stay 8-bit
    return positions, faces, {**attributes, **kept}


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

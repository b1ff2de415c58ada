"""Triangle meshes -> pyrender meshes without needless work, so multi-million-triangle scans load fast and lean.

Measured on a 5.2 M-triangle PLY (``tests/benchmarks/bench_scans.py``): pyrender's ``Mesh.from_trimesh`` spent
most of the load in trimesh's vertex normals (float64 triangle arrays of 5.2 M x 3 x 3, face angles, a sparse
sum) and copied vertices, normals and faces before casting them to float32. Here the normals are computed
once, in float32 and in chunks of faces (the same angle-weighted normals as trimesh's), and the pyrender
primitive is built from the arrays as they are.
"""

from __future__ import annotations

import hashlib
import json

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from flythrough.gl.platform import load_pyrender
from flythrough.output import cache
from flythrough.scene.occlusion import refine

_CHUNK = 1 << 20  # faces per pass: bounds the temporary arrays to ~100 MB however large the mesh
_SHADING_KIND = "shading"
_SHADING_VERSION = 1  # of crease_split's numbering and the entry's arrays: bump when they change
#: Meshes with fewer faces are shaded anew each time (milliseconds), not kept in the cache: a scene of thousands
#: of small parts would otherwise write as many entries.
_CACHED_FACES = 20000
#: The crease rule's version, in the scene digest: frames shaded by an older rule are rendered again, not resumed
#: (2: sampled surfaces are left smooth).
CREASE_RULE = 2


def _unit(vectors: np.ndarray) -> np.ndarray:
    """(n, 3) vectors scaled to length 1; zero vectors stay zero."""
    length = np.sqrt(np.einsum("ij,ij->i", vectors, vectors))
    return vectors / np.where(length > 0, length, 1)[:, None]


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(V, 3) float32 unit vertex normals: face normals weighted by the face's angle at the vertex (as trimesh).

    vertices : (V, 3) float; faces : (F, 3) int, counter-clockwise seen from outside. Vertices used by no face
    (or only by degenerate ones) get a zero normal.
    """
    vertices = np.asarray(vertices, dtype=np.float32)
    faces = np.asarray(faces)
    total = np.zeros((len(vertices), 3), dtype=np.float64)
    for start in range(0, len(faces), _CHUNK):
        chunk = faces[start : start + _CHUNK]
        corners = [vertices[chunk[:, k]] for k in range(3)]
        edges = [_unit(corners[(k + 1) % 3] - corners[k]) for k in range(3)]  # k -> k + 1
        normal = _unit(np.cross(corners[1] - corners[0], corners[2] - corners[0]))
        for k in range(3):
            cosine = -np.einsum("ij,ij->i", edges[k], edges[(k + 2) % 3])  # at corner k: to k+1 and to k-1
            weight = np.arccos(np.clip(cosine, -1.0, 1.0))
            for axis in range(3):
                total[:, axis] += np.bincount(chunk[:, k], weights=normal[:, axis] * weight, minlength=len(vertices))
    return _unit(total).astype(np.float32)


def shared_edges(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(pairs, edges): the faces (K, 2), lower index first, that share an edge no other face uses, and that
    edge's vertices (K, 2), lower first; trimesh's ``face_adjacency`` and ``face_adjacency_edges`` (a pair of
    sides of one degenerate face left out as there), from one sort of integer edge keys instead of its row
    hashing: 0.5 s instead of 1.0 s of CPU on a 1.3 M-triangle scan."""
    faces = np.asarray(faces, dtype=np.int64)
    turned = np.roll(faces, -1, axis=1)  # side k of a face runs from its corner k to corner k + 1
    low, high = np.minimum(faces, turned).reshape(-1), np.maximum(faces, turned).reshape(-1)
    key = low * (int(high.max(initial=0)) + 1) + high  # one number per undirected edge
    order = np.argsort(key)
    key = key[order]
    starts = np.flatnonzero(np.r_[True, key[1:] != key[:-1], True])
    twice = starts[:-1][np.diff(starts) == 2]  # edges used by exactly two face sides
    first, second = order[twice], order[twice + 1]
    keep = first // 3 != second // 3
    first, second = first[keep], second[keep]
    pairs = np.sort(np.column_stack([first // 3, second // 3]), axis=1)
    return pairs, np.column_stack([low[first], high[first]])


def _surely_smooth(normals: np.ndarray, faces: np.ndarray, count: int, crease: float) -> bool:
    """Whether no two faces around a vertex meet at more than ``crease`` degrees, by a test without the edge
    search (0.2 s instead of 0.7 s on a 1.3 M-triangle scan): every face's unit normal (F, 3) lies within half
    the crease, less 0.001 degrees, of the mean of its vertex's faces, so any two of them within the crease
    (to far less than that margin, also as trimesh measures the angle). False says nothing (a degenerate face,
    a sharp vertex): the edges are searched then."""
    if not len(faces) or (np.einsum("ij,ij->i", normals, normals) < 0.5).any():  # trimesh's zero normals
        return False
    mean = np.zeros((count, 3))
    for k in range(3):
        for axis in range(3):
            mean[:, axis] += np.bincount(faces[:, k], weights=normals[:, axis], minlength=count)
    length = np.sqrt(np.einsum("ij,ij->i", mean, mean))
    lowest = np.cos(np.radians(crease / 2 - 1e-3))
    for start in range(0, len(faces), _CHUNK):
        chunk, unit = faces[start : start + _CHUNK], normals[start : start + _CHUNK]
        for k in range(3):
            corner = chunk[:, k]
            if not (np.einsum("ij,ij->i", unit, mean[corner]) >= lowest * np.maximum(length[corner], 1e-300)).all():
                return False
    return True


def sampled_surface(angles: np.ndarray, crease: float) -> bool:
    """Whether a mesh's dihedral ``angles`` (radians, one per shared edge) are those of a sampled surface (a scan,
    a sculpt) rather than of faceted CAD: more of its edges lie just under the crease (between half of it and it)
    than over it.

    A CAD part's creases are discontinuities: its angles fall into two groups, its faces' own (0 on a flat face,
    360 / sections on a tessellated curve) and its creases' (90 on a box), with a gap between. On a sampled
    surface a fold is only the tail of one continuous spread of angles, and the band under the crease holds more
    edges than the tail over it (measured at 30 degrees: the Stanford bunny 3272 edges under against 1242 over,
    suzanne 88 / 60, fuze 304 / 54, a sphere with 0.5 % noise 9224 / 2287; a cube, cylinders of 6-48 sections,
    a cone, an annulus 0-0.5 under for every one over)."""
    sharp = np.count_nonzero(angles > np.radians(crease))
    under = np.count_nonzero((angles > np.radians(crease / 2)) & (angles <= np.radians(crease)))
    return under > sharp


def crease_split(geometry: object, crease: float) -> tuple[np.ndarray, np.ndarray]:
    """(source, faces): a mesh's vertices split where faces meet at more than ``crease`` degrees, so normals
    average only across the smooth edges around each vertex. source : (V', ) the original vertex of each new
    one; faces : (F, 3) into the new vertices. Two corners of a vertex stay one vertex when a chain of faces
    around it joins them across edges no sharper than the crease (0: every face on its own, flat shading); a
    mesh with no sharper edge, or a sampled surface (:func:`sampled_surface`: a scan's folds are not creases),
    is returned as it is."""
    from trimesh.geometry import vector_angle

    faces = np.asarray(geometry.faces, dtype=np.int64)
    count = 3 * len(faces)
    if 0 < crease < 180 and _surely_smooth(geometry.face_normals, faces, len(geometry.vertices), crease):
        return np.arange(len(geometry.vertices)), faces
    pairs, edges = shared_edges(faces)
    # the angles as trimesh's face_adjacency_angles computes them, so the same edges count as sharp
    angles = vector_angle(geometry.face_normals[pairs])
    smooth = angles <= np.radians(crease) if crease > 0 else np.zeros(len(pairs), bool)
    if crease > 0 and (smooth.all() or sampled_surface(angles, crease)):  # nothing to split
        return np.arange(len(geometry.vertices)), faces
    pairs, edges = pairs[smooth], edges[smooth]
    links = []
    for end in range(2):  # each shared edge joins the two faces' corners at both of its ends
        vertex = edges[:, end]
        corner = [pairs[:, side] * 3 + np.argmax(faces[pairs[:, side]] == vertex[:, None], axis=1) for side in (0, 1)]
        links.append(np.column_stack(corner))
    links = np.concatenate(links) if links else np.zeros((0, 2), np.int64)
    graph = coo_matrix((np.ones(len(links)), (links[:, 0], links[:, 1])), shape=(count, count))
    _, labels = connected_components(graph, directed=False)
    # number the new vertices in the order of their first corner, so the split is the same on every run
    _, first, inverse = np.unique(labels, return_index=True, return_inverse=True)
    order = np.argsort(first, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    return faces.reshape(-1)[first[order]], rank[inverse].reshape(-1, 3)


def shading(geometry: object, crease: float, key: str | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(source, faces, normals): a mesh's vertices split at the crease (:func:`crease_split`; not at 180) and the
    split mesh's vertex normals (V', 3) float32 (:func:`vertex_normals`), kept in the user's cache under ``key``
    (what the geometry depends on: the scene's content and the mesh's name in it; None, or a mesh of fewer than
    _CACHED_FACES faces: not cached), so a second run of a scene skips the edge search and the normals (2.3 s
    of CPU on a 1.3 M-triangle scan). A mesh left as it is is stored with an empty ``source``; a stored entry
    is used only when its indices lie within the mesh's vertices and faces and its normals are finite, of
    length 1 or 0, one per vertex."""
    faces = np.asarray(geometry.faces, dtype=np.int64)
    count = len(geometry.vertices)

    def computed() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        source, split = crease_split(geometry, crease) if crease < 180.0 else (np.arange(count), faces)
        return source, split, vertex_normals(np.asarray(geometry.vertices)[source], split)

    if key is None or len(faces) < _CACHED_FACES:
        return computed()
    fields = [_SHADING_VERSION, CREASE_RULE, key, crease, count, len(faces)]
    name = hashlib.sha256(json.dumps(fields).encode()).hexdigest()[:40]
    stored = _valid_shading(cache.load(_SHADING_KIND, name), count, faces.shape)
    if stored is not None:
        source, split, normals = stored
        return (np.arange(count), faces, normals) if source is None else (source, split, normals)
    source, split, normals = computed()
    unchanged = len(source) == count and np.array_equal(split, faces)  # nothing split
    cache.store(_SHADING_KIND, name, {
        "source": np.zeros(0, np.uint32) if unchanged else source.astype(np.uint32),
        "faces": np.zeros((0, 3), np.uint32) if unchanged else split.astype(np.uint32), "normals": normals,
    })  # fmt: skip
    return source, split, normals


def _valid_shading(stored: dict | None, vertices: int, shape: tuple[int, int]) -> tuple | None:
    """A stored entry as (source, faces) int64 (None, None for a mesh left as it is) and normals, or None when
    absent or not one of a mesh of ``vertices`` vertices and faces of ``shape``."""
    if stored is None or set(stored) != {"source", "faces", "normals"}:
        return None
    source, faces, normals = stored["source"], stored["faces"], stored["normals"]
    if source.dtype != np.uint32 or faces.dtype != np.uint32 or source.ndim != 1 or faces.ndim != 2:
        return None
    unchanged = not len(source) and faces.shape == (0, 3)
    if not unchanged and (faces.shape != shape or not len(faces) or int(source.max()) >= vertices
                          or int(faces.max()) >= len(source)):
        return None
    if normals.dtype != np.float32 or normals.shape != (vertices if unchanged else len(source), 3):
        return None
    if not (np.isfinite(normals).all() and (np.einsum("ij,ij->i", normals, normals) <= 1 + 1e-5).all()):
        return None
    if unchanged:
        return None, None, normals
    return source.astype(np.int64), faces.astype(np.int64), normals


def surface_mesh(geometry: object, material: object | None, *, crease: float = 180.0,
                 max_edge: float | None = None, cache_key: str | None = None) -> object:
    """A pyrender mesh of a trimesh.Trimesh: smooth-shaded unless it has face colours, its normals split at
    edges sharper than ``crease`` degrees (180: smooth everywhere, 0: flat); `material` overrides its own;
    ``max_edge``: longer triangles split (for the baked occlusion, :func:`~flythrough.scene.occlusion.refine`);
    ``cache_key``: what the mesh depends on, to keep its crease split and normals in the user's cache
    (:func:`shading`)."""
    pyrender = load_pyrender()
    if geometry.visual.kind == "face":  # one colour per face: every face needs its own vertices
        return pyrender.Mesh.from_trimesh(geometry, material=material, smooth=False)
    colours, uv, own = pyrender.Mesh._get_trimesh_props(geometry, smooth=True, material=material)
    positions, faces = geometry.vertices, geometry.faces
    if len(faces):
        source, faces, normals = shading(geometry, crease, cache_key)
        positions = np.asarray(positions)[source]
        colours = None if colours is None else colours[source]
        uv = None if uv is None else uv[source]
    else:
        normals = vertex_normals(positions, faces)
    if max_edge is not None and len(faces):  # the normals interpolated too: split triangles shade as before
        positions, faces, extra = refine(positions, faces, {"uv": uv, "colours": colours, "normals": normals},
                                         max_edge)
        uv, colours, normals = extra["uv"], extra["colours"], _unit(extra["normals"]).astype(np.float32)
    if material is None and own is None:  # pyrender's own default for a mesh that brings nothing
        own = pyrender.MetallicRoughnessMaterial(
            alphaMode="BLEND", baseColorFactor=[0.3, 0.3, 0.3, 1.0], metallicFactor=0.2, roughnessFactor=0.8
        )
    primitive = pyrender.Primitive(
        positions=positions,
        normals=normals,
        texcoord_0=uv,
        color_0=colours,
        material=material if material is not None else own,
        mode=pyrender.constants.GLTF.TRIANGLES,
    )
    # pyrender's setter stores indices as float32, exact only below 2**24 vertices: a 40 M-triangle scan would
    # draw garbage. Its upload casts them to uint32 anyway, so they are kept as uint32 from the start.
    primitive._indices = np.ascontiguousarray(faces, dtype=np.uint32)
    return pyrender.Mesh(primitives=[primitive])


def ply_counts(path: object) -> tuple[int, int] | None:
    """(vertex count, face count) from a PLY file's header, read without parsing the file; None if not a PLY."""
    counts = {"vertex": 0, "face": 0}
    with open(path, "rb") as stream:
        if stream.readline().strip() != b"ply":
            return None
        for _ in range(200):  # a header is a few dozen lines
            words = stream.readline().split()
            if not words or words[0] == b"end_header":
                break
            if words[0] == b"element" and len(words) == 3 and words[1].decode(errors="replace") in counts:
                counts[words[1].decode()] = int(words[2]) if words[2].isdigit() else 0
    return counts["vertex"], counts["face"]

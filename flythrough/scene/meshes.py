"""Triangle meshes -> pyrender meshes without needless work, so multi-million-triangle scans load fast and lean.

Measured on a 5.2 M-triangle PLY (``tests/benchmarks/bench_scans.py``): pyrender's ``Mesh.from_trimesh`` spent
most of the load in trimesh's vertex normals (float64 triangle arrays of 5.2 M x 3 x 3, face angles, a sparse
sum) and copied vertices, normals and faces before casting them to float32. Here the normals are computed
once, in float32 and in chunks of faces (the same angle-weighted normals as trimesh's), and the pyrender
primitive is built from the arrays as they are.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from flythrough.gl.platform import load_pyrender
from flythrough.scene.occlusion import refine

_CHUNK = 1 << 20  # faces per pass: bounds the temporary arrays to ~100 MB however large the mesh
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
    faces = np.asarray(geometry.faces, dtype=np.int64)
    count = 3 * len(faces)
    pairs, edges, angles = geometry.face_adjacency, geometry.face_adjacency_edges, geometry.face_adjacency_angles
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


def surface_mesh(geometry: object, material: object | None, *, crease: float = 180.0,
                 max_edge: float | None = None) -> object:
    """A pyrender mesh of a trimesh.Trimesh: smooth-shaded unless it has face colours, its normals split at
    edges sharper than ``crease`` degrees (180: smooth everywhere, 0: flat); `material` overrides its own;
    ``max_edge``: longer triangles split (for the baked occlusion, :func:`~flythrough.scene.occlusion.refine`)."""
    pyrender = load_pyrender()
    if geometry.visual.kind == "face":  # one colour per face: every face needs its own vertices
        return pyrender.Mesh.from_trimesh(geometry, material=material, smooth=False)
    colours, uv, own = pyrender.Mesh._get_trimesh_props(geometry, smooth=True, material=material)
    positions, faces = geometry.vertices, geometry.faces
    if crease < 180.0 and len(faces):
        source, faces = crease_split(geometry, crease)
        positions = np.asarray(positions)[source]
        colours = None if colours is None else colours[source]
        uv = None if uv is None else uv[source]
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

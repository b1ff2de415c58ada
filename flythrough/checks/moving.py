"""Moving objects in the scene checks: each animated object's geometry and its world transform at every sample.

An object's geometry is built once, in its own frame (:func:`~flythrough.checks.geometry.object_geometry_local`).
At every sample the camera is carried into that frame by the inverse of the object's transform at the sample's
own time, so the static queries (:class:`~flythrough.checks.collide.Collider`: clearance, inside, chords through
surfaces) answer for a moving object as they do for a static mesh: a camera and a car that pass the same point at
different times are apart in the car's frame, and at the same time they meet. The chords between samples are
chords of the camera's path *relative to the object*; the sampling rule covers them too
(:mod:`flythrough.checks.sampling`).

The transforms are plain arrays handed in by the pipeline at every time of
:func:`~flythrough.checks.sampling.fine_times`; the checks take the samples they need of them.

Objects against the static scene (:func:`scene_contacts`): at each sample an object passes through a static mesh
when an edge of either passes through a surface of the other (both its ends off that surface) or has an end
inside a closed part of the other, each by more than :data:`CONTACT` of the scene's size: a car's wheels standing
on the ground touch it, they do not pass through it. (Two triangle meshes that cross share a segment whose ends
are such edges, so a pass through is never missed at a sample.)
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from flythrough.checks.collide import Collider
from flythrough.checks.geometry import Geometry, component_subset

#: Penetrations shallower than this fraction of the scene's size are contact, not a pass through.
CONTACT = 1e-6
#: About this many edges at most per object and static mesh in the object-scene test; more samples than that
#: are thinned evenly (the test then looks at every k-th sample).
CONTACT_BUDGET = 200_000


@dataclass(frozen=True, eq=False)
class MovingObject:
    """One animated object as the checks see it: its ``geometry`` in its own frame and its world ``transform``
    (S, 4, 4) at every time of
    :func:`~flythrough.checks.sampling.fine_times` (one per view for a sampler shot)."""

    name: str
    geometry: Geometry
    transform: np.ndarray

    @cached_property
    def collider(self) -> Collider:
        return Collider(self.geometry)

    @cached_property
    def box(self) -> np.ndarray:
        """(8, 3) the corners of the geometry's bounding box in the object's frame."""
        every = np.concatenate([self.geometry.vertices, self.geometry.points])
        low, high = (every.min(axis=0), every.max(axis=0)) if len(every) else (np.zeros(3), np.zeros(3))
        return np.array([[x, y, z] for x in (low[0], high[0]) for y in (low[1], high[1]) for z in (low[2], high[2])])

    @cached_property
    def edges(self) -> np.ndarray:
        """(E, 2) the geometry's edges, each once."""
        faces = self.geometry.faces
        return np.unique(np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1), axis=0)


def to_local(transform: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Points (S, 3) in the frames of the transforms (S, 4, 4) they go with (the inverse transform of each)."""
    linear, offset = transform[:, :3, :3], transform[:, :3, 3]
    return np.linalg.solve(linear, (points - offset)[..., None])[..., 0]


def stretch(transform: np.ndarray) -> np.ndarray:
    """(S,) the least factor by which each transform's linear part scales a length: a distance in the object's
    frame times this is a lower bound of the distance in the world (equal for rigid and uniform scaling)."""
    return np.linalg.svd(transform[:, :3, :3], compute_uv=False)[:, -1]


def scene_contacts(static: Collider, item: MovingObject, transform: np.ndarray) -> dict[str, np.ndarray]:
    """Where the object at its transforms (S, 4, 4) passes through the static scene: mesh name -> (S,) bool.

    A broad phase keeps the samples at which the object's box (in the world) overlaps the mesh's box by more
    than the contact tolerance, and there the edges of either that can meet the other's box; the narrow phase
    tests those edges (see the module's rule). When more than :data:`CONTACT_BUDGET` edges remain for one mesh,
    every k-th of its samples is tested.
    """
    scene, body = static.geometry, item.geometry
    if not len(scene.faces) or not len(body.faces):
        return {}
    tolerance = CONTACT * max(scene.size, body.size)
    corners = np.einsum("sij,kj->ski", transform[:, :3, :3], item.box) + transform[:, None, :3, 3]
    low, high = corners.min(axis=1), corners.max(axis=1)
    names = np.array(scene.names)
    boxes = _name_boxes(scene)
    found = {}
    for name, box in boxes.items():
        components = np.flatnonzero(names == name)
        near = np.flatnonzero(np.all((low < box[1] - tolerance) & (high > box[0] + tolerance), axis=1))
        if not len(near):
            continue
        mesh = _Mesh(Collider(component_subset(scene, components)))
        work = len(near) * (len(item.edges) + min(len(mesh.edges), len(item.edges)))
        if work > CONTACT_BUDGET:
            near = near[:: -(-work // CONTACT_BUDGET)]
        hit = np.zeros(len(transform), dtype=bool)
        hit[near] = _passes(mesh, item, transform[near], tolerance, low[near], high[near])
        if hit.any():
            found[str(name)] = hit
    return found


def _name_boxes(geometry: Geometry) -> dict[str, np.ndarray]:
    """(2, 3) the bounding box of each mesh name's faces (all its components), by name, in order of the names."""
    index = {name: k for k, name in enumerate(dict.fromkeys(geometry.names))}
    order = list(index)
    of_face = np.array([index[name] for name in geometry.names], dtype=np.int64)[geometry.component]
    corners = geometry.vertices[geometry.faces]  # (F, 3, 3)
    low, high = np.full((len(order), 3), np.inf), np.full((len(order), 3), -np.inf)
    np.minimum.at(low, of_face, corners.min(axis=1))
    np.maximum.at(high, of_face, corners.max(axis=1))
    return {name: np.array([low[k], high[k]]) for k, name in enumerate(order) if np.isfinite(low[k]).all()}


class _Mesh:
    """One static mesh (the faces of one name) with its edges and a k-d tree of their middles."""

    def __init__(self, collider: Collider) -> None:
        from scipy.spatial import cKDTree

        self.collider = collider
        faces = collider.geometry.faces
        self.edges = np.unique(np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1), axis=0)
        ends = collider.geometry.vertices[self.edges]
        self.reach = 0.5 * float(np.linalg.norm(ends[:, 1] - ends[:, 0], axis=1).max())
        self.tree = cKDTree(ends.mean(axis=1))
        self.box = np.array([collider.geometry.vertices.min(axis=0), collider.geometry.vertices.max(axis=0)])


def _passes(mesh: _Mesh, item: MovingObject, transform: np.ndarray, tolerance: float, low: np.ndarray,
            high: np.ndarray) -> np.ndarray:
    """(k,) whether the object at each of k transforms (its world box low, high (k, 3)) passes through the
    static mesh: an edge of either through a surface of the other, or with an end inside a closed part of it."""
    through = np.zeros(len(transform), dtype=bool)
    # the object's edges that can meet the mesh's box, against the mesh (in the world)
    edges = item.edges
    world = np.einsum("sij,vj->svi", transform[:, :3, :3], item.geometry.vertices) + transform[:, None, :3, 3]
    a, b = world[:, edges[:, 0]], world[:, edges[:, 1]]
    grown = mesh.box + np.array([[-2.0], [2.0]]) * tolerance
    sample, edge = np.nonzero(np.all((np.minimum(a, b) <= grown[1]) & (np.maximum(a, b) >= grown[0]), axis=2))
    if len(sample):
        hit = _pierced(mesh.collider, a[sample, edge], b[sample, edge], tolerance)
        through[np.unique(sample[hit])] = True
    # the mesh's edges that can meet the object's box, against the object (in its frame)
    centre, radius = 0.5 * (low + high), 0.5 * np.linalg.norm(high - low, axis=1) + mesh.reach
    near = mesh.tree.query_ball_point(centre, radius)
    sample = np.repeat(np.arange(len(transform)), [len(n) for n in near])
    edge = np.concatenate([np.asarray(n, dtype=np.int64) for n in near])
    ends = mesh.collider.geometry.vertices[mesh.edges[edge]]  # (P, 2, 3)
    meets = np.all((ends.min(axis=1) <= high[sample] + 2 * tolerance)
                   & (ends.max(axis=1) >= low[sample] - 2 * tolerance), axis=1)
    sample, ends = sample[meets], ends[meets]
    if len(sample):
        placed = transform[sample]
        start, end = to_local(placed, ends[:, 0]), to_local(placed, ends[:, 1])
        hit = _pierced(item.collider, start, end, tolerance, scale=stretch(placed))
        through[np.unique(sample[hit])] = True
    return through


def _pierced(collider: Collider, start: np.ndarray, end: np.ndarray, tolerance: float,
             scale: np.ndarray | None = None) -> np.ndarray:
    """(P,) whether each edge start -> end (P, 3) passes through a surface of the collider's geometry with both
    ends off it, or has an end inside a closed component, each by more than ``tolerance`` (distances in the
    collider's frame times ``scale`` (P,), when given)."""
    distance, _, inside = collider.measure(np.concatenate([start, end]))
    if scale is not None:
        distance = distance * np.concatenate([scale, scale])
    off = distance > tolerance  # an end on the surface touches it there
    deep = (inside >= 0) & off
    fraction, _ = collider.first_hit(start, end)
    n = len(start)
    return deep[:n] | deep[n:] | (np.isfinite(fraction) & off[:n] & off[n:])

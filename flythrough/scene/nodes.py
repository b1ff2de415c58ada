"""Scene nodes by name: which geometry an animated object carries, its rest pose and extent (trimesh only).

An ``[[objects]]`` entry animates a node of the loaded scene (a glTF node name) with everything below it, or
adds a mesh file of its own. Here the node is found (an unknown name gets a did-you-mean from the scene's node
names), its geometry is split off from the static scene and expressed in the node's own frame, so the renderer
moves it with one pose per frame, and its box in that frame gives the swept extent for bounds and clip planes.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from difflib import get_close_matches
from pathlib import Path
from typing import Protocol

import numpy as np
import trimesh

from flythrough.errors import SceneError


class ObjectSource(Protocol):
    """What the scene needs of an ``[[objects]]`` entry (the spec's ``SceneObject`` is one)."""

    name: str
    mesh: Path | None

    @property
    def node_name(self) -> str | None: ...


@dataclass(frozen=True)
class ObjectGeometry:
    """An animated object's geometry: ``parts`` (transform in the object's frame (4, 4), geometry key) of
    ``scene``, ``rest`` its rest world transform (4, 4), ``box`` (2, 3) its geometry's bounds in its frame,
    ``digest`` the hash of the mesh file it adds (None for a node of the scene) and ``labels`` the name of each
    part (:func:`part_label`), as the mask legend gives it."""

    name: str
    scene: trimesh.Scene
    parts: tuple[tuple[np.ndarray, str], ...]
    rest: np.ndarray
    box: np.ndarray | None
    digest: str | None
    labels: tuple[str, ...] = ()


# The names trimesh makes up for nodes a file leaves unnamed (a glTF node's index, made unique with "_1", ...).
_UNNAMED = re.compile(r"\d+(_\d+)*")


def node_label(node: str, *, file: str) -> str:
    """A node's name as a person reads it: its own, or ``FILE/INDEX`` when the file gave it none (trimesh
    names an unnamed glTF node by its index)."""
    return f"{file}/{node}" if _UNNAMED.fullmatch(node) else node


def part_label(owner: str, node: str, *, top: str | None, file: str) -> str:
    """The name of one part of the moving object ``owner``: the object's own name for the node it animates
    (``top``; None: a mesh file of its own, whose single part is the object), else ``OWNER/NODE`` (``car/wheel_fl``),
    with a node the file left unnamed after the file and its index (``crate/crate.glb/3``)."""
    return owner if node == top else f"{owner}/{node_label(node, file=file)}"


def node_names(loaded: trimesh.Scene) -> list[str]:
    """The scene's node names (the root frame left out)."""
    return [str(n) for n in loaded.graph.nodes if n != loaded.graph.base_frame]


def descendants(loaded: trimesh.Scene, node: str) -> list[str]:
    """``node`` and every node below it."""
    children = loaded.graph.transforms.children
    found, todo = [], [node]
    while todo:
        current = todo.pop()
        found.append(current)
        todo.extend(children.get(current, []))
    return found


def find_node(loaded: trimesh.Scene, name: str, *, where: str) -> str:
    """The node called ``name``, or a SceneError naming ``where`` it was asked for, with a did-you-mean."""
    names = node_names(loaded)
    if name in names:
        return name
    hint = get_close_matches(name, names, n=1)
    suggestion = f" (did you mean {hint[0]!r}?)" if hint else ""
    listed = ", ".join(repr(n) for n in sorted(names)[:20]) + (", ..." if len(names) > 20 else "")
    raise SceneError(f"{where}: no node {name!r} in the scene{suggestion}; its nodes: {listed}")


def object_geometry(
    loaded: trimesh.Scene, objects: Sequence[ObjectSource], *, read: object, source_name: str = "scene"
) -> tuple[list[ObjectGeometry], set[str]]:
    """The animated objects' geometry, and the geometry nodes of ``loaded`` they take out of the static scene.

    read : ``path -> (trimesh scene, digest)`` for objects that add a mesh file; source_name : the file name of
    ``loaded`` (names the parts it left unnamed)
    """
    taken: dict[str, str] = {}
    result = []
    for index, item in enumerate(objects):
        where = f"objects[{index}] ({item.name!r})"
        if item.node_name is None:
            added, digest = read(Path(item.mesh))
            nodes = added.graph.nodes_geometry
            rest, source = np.eye(4), added
            top, file = (nodes[0] if len(nodes) == 1 else None), Path(item.mesh).name
        else:
            node = find_node(loaded, item.node_name, where=where)
            below = descendants(loaded, node)
            clash = next((n for n in below if n in taken), None)
            if clash is not None:
                raise SceneError(f"{where}: node {node!r} holds {clash!r}, which {taken[clash]} animates; "
                                 "animate one of them (a node moves everything below it)")
            taken.update({n: where for n in below})
            nodes = [n for n in below if n in set(loaded.graph.nodes_geometry)]
            rest, source, digest = np.asarray(loaded.graph.get(node)[0], dtype=np.float64), loaded, None
            top, file = node, source_name
        inverse = np.linalg.inv(rest)
        parts = []
        corners = []
        for geometry_node in nodes:
            transform, key = source.graph[geometry_node]
            local = inverse @ np.asarray(transform, dtype=np.float64)
            parts.append((local, key))
            bounds = getattr(source.geometry[key], "bounds", None)
            if bounds is not None:
                corners.append(trimesh.transform_points(trimesh.bounds.corners(bounds), local))
        box = None if not corners else np.array([np.min(np.vstack(corners), 0), np.max(np.vstack(corners), 0)])
        labels = tuple(part_label(item.name, str(n), top=top, file=file) for n in nodes)
        result.append(ObjectGeometry(name=item.name, scene=source, parts=tuple(parts), rest=rest, box=box,
                                     digest=digest, labels=labels))
    animated = {n for n in taken if n in set(loaded.graph.nodes_geometry)}
    return result, animated


def static_bounds(loaded: trimesh.Scene, animated: set[str]) -> np.ndarray | None:
    """(2, 3) bounds of the geometry that does not move, or None when everything moves."""
    corners = []
    for node in loaded.graph.nodes_geometry:
        if node in animated:
            continue
        transform, key = loaded.graph[node]
        bounds = getattr(loaded.geometry[key], "bounds", None)
        if bounds is not None:
            corners.append(trimesh.transform_points(trimesh.bounds.corners(bounds), transform))
    if not corners:
        return None
    stacked = np.vstack(corners)
    return np.array([stacked.min(axis=0), stacked.max(axis=0)])


def swept_bounds(static: np.ndarray | None, boxes: dict[str, np.ndarray | None],
                 transforms: dict[str, np.ndarray]) -> np.ndarray:
    """(2, 3) bounds of the static geometry and of every object's box at every pose (transforms (N, 4, 4))."""
    corners = [] if static is None else [static]
    for name, transform in transforms.items():
        box = boxes.get(name)
        if box is None:
            continue
        points = trimesh.bounds.corners(box)  # (8, 3)
        moved = np.einsum("nij,kj->nki", transform[:, :3, :3], points) + transform[:, None, :3, 3]
        corners.append(moved.reshape(-1, 3))
    if not corners:
        raise SceneError("the scene holds no geometry to frame")
    stacked = np.vstack(corners)
    return np.array([stacked.min(axis=0), stacked.max(axis=0)])


def static_scene(loaded: trimesh.Scene, animated: set[str]) -> trimesh.Scene:
    """A trimesh scene of the geometry that does not move (the animated nodes left out), for scene queries
    that know nothing of object poses."""
    kept = trimesh.Scene()
    for node in loaded.graph.nodes_geometry:
        if node not in animated:
            transform, key = loaded.graph[node]
            kept.add_geometry(loaded.geometry[key], node_name=node, geom_name=key, transform=transform)
    return kept

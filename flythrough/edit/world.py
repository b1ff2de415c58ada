"""The scene an edit session films, read once: its static geometry, each moving object's geometry in its own
frame, and the object's rest pose. Every edit hands these to the pipeline (:func:`~flythrough.run.pipeline.produce`)
instead of reading the file again, so an edit costs the pipeline's work on the new spec, not a scene load.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np

from flythrough.animation.turning import paced
from flythrough.run.pipeline import Production, produce
from flythrough.spec import Shot


@dataclass(frozen=True)
class EditWorld:
    """source : the mesh path or built-in name; static : a trimesh.Scene of what does not move; moving : each
    animated object's :class:`~flythrough.scene.nodes.ObjectGeometry`; key : what it was read for (source and
    the objects' nodes), so a spec that names other nodes reads the scene anew."""

    source: Path | str
    static: object
    moving: tuple
    key: tuple

    @cached_property
    def collider(self) -> object:
        """The checks' collider of the static scene (built on first use, for ray queries)."""
        from flythrough.checks.collide import Collider
        from flythrough.checks.geometry import scene_geometry

        return Collider(scene_geometry(self.static))

    def surface_point(self, origin: Sequence[float], direction: Sequence[float]) -> list[float] | None:
        """The first surface point on the ray, or None (no surface within the scene's size x 100)."""
        start = np.asarray(origin, dtype=np.float64).reshape(1, 3)
        heading = np.asarray(direction, dtype=np.float64).reshape(1, 3)
        length = float(np.linalg.norm(heading))
        if not np.isfinite(start).all() or not np.isfinite(heading).all() or length == 0:
            return None
        bounds = np.asarray(self.static.bounds, dtype=np.float64) if len(self.static.geometry) else np.zeros((2, 3))
        reach = 100.0 * max(float(np.ptp(bounds, axis=0).max()), 1.0) + float(np.abs(start).max())
        end = start + heading / length * reach
        fraction, _ = self.collider.first_hit(start, end)
        if not np.isfinite(fraction[0]):
            return None
        return [float(c) for c in start[0] + fraction[0] * (end[0] - start[0])]

    @property
    def rests(self) -> dict[str, np.ndarray]:
        """(4, 4) rest world transform of each moving object, by name."""
        return {item.name: item.rest for item in self.moving}

    def production(self, written: Shot, *, size: tuple[int, int] | None = None, draft: bool = False) -> Production:
        """The shot as ``render`` films it (paced as render paces it), with its scene checks; ``draft``: one
        exposure sample a frame, as ``render --draft``."""
        return produce(paced(written), written=written, meshes=self.static, rests=self.rests, size=size, draft=draft)


def world_key(shot: Shot) -> tuple:
    """What decides which geometry a shot's scene holds and which of it moves."""
    source = shot.scene.mesh if shot.scene.mesh is not None else shot.scene.builtin
    return (str(source), tuple((o.name, o.node_name, str(o.mesh)) for o in shot.objects))


def read_world(shot: Shot) -> EditWorld:
    """Read the scene of ``shot`` once (trimesh's clean-up skipped, as the pipeline reads it)."""
    from flythrough.scene.load import read_mesh, source_scene
    from flythrough.scene.nodes import object_geometry, static_scene

    source = shot.scene.mesh if shot.scene.mesh is not None else shot.scene.builtin
    loaded = source_scene(source, process=False)[0]
    moving, animated = object_geometry(loaded, shot.objects, read=read_mesh)
    static = static_scene(loaded, animated) if shot.objects else loaded
    return EditWorld(source=source, static=static, moving=tuple(moving), key=world_key(shot))


def object_parts(world: EditWorld) -> dict[str, list[object]]:
    """Each moving object's meshes in its own frame (trimesh.Trimesh copies with their visuals), by name."""
    parts: dict[str, list[object]] = {}
    for item in world.moving:
        meshes = []
        for local, key in item.parts:
            geometry = item.scene.geometry[key]
            if hasattr(geometry, "faces") and len(geometry.faces):
                mesh = geometry.copy()
                mesh.apply_transform(local)
                meshes.append(mesh)
        parts[item.name] = meshes
    return parts


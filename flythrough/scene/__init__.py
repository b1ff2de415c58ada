"""Scenes: a mesh file or built-in read safely (:mod:`.load`, :mod:`.builtins`), made ready to render
(:mod:`.scene`), its clip planes (:mod:`.clip`), and the parts those use (nodes, meshes, points, decimate)."""

from flythrough.scene.builtins import BUILTIN_SCENES
from flythrough.scene.clip import clip_planes
from flythrough.scene.load import object_rests, scene_bounds, scene_meshes, swept_scene_bounds
from flythrough.scene.scene import Scene, load_scene

__all__ = [
    "BUILTIN_SCENES",
    "Scene",
    "clip_planes",
    "load_scene",
    "object_rests",
    "scene_bounds",
    "scene_meshes",
    "swept_scene_bounds",
]

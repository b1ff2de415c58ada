"""The pyrender scenes, cameras and point meshes the offscreen renderer (:mod:`.offscreen`) draws.

Made through pyrender's own classes on first use (pyrender loads, with its platform, only then), each with the
one thing flythrough needs of it: scenes that keep their nodes in the order they were added, cameras whose
projection can be given outright, point meshes that carry how their points are drawn.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from flythrough.gl.platform import load_pyrender


@dataclass(frozen=True)
class PointStyle:
    """How a point cloud's points are drawn: discs `pixels` wide on the output frame, or `world` scene units."""

    pixels: float = 2.0
    world: float | None = None


def point_mesh(positions: np.ndarray, colours: np.ndarray, style: PointStyle) -> object:
    """A pyrender mesh of points drawn by flythrough's point shader.

    positions : (N, 3) float, in the node's frame (keep them small: they are uploaded as float32);
    colours : (N, 4) uint8 sRGB, drawn as they are.
    """
    pyrender = load_pyrender()

    class _PointPrimitive(pyrender.Primitive):
        point_style = style

    primitive = _PointPrimitive(positions=positions, color_0=colours, mode=pyrender.constants.GLTF.POINTS)
    return pyrender.Mesh(primitives=[primitive])


def new_scene(*, bg_color: np.ndarray, ambient_light: np.ndarray) -> object:
    """An empty pyrender scene that draws and lights its nodes in the order they were added.

    pyrender keeps nodes in sets, whose order follows memory addresses: light contributions would be summed in
    a different order in every process, so a frame rendered again (a resumed render, a shard, a golden image)
    could differ by one level in a few pixels.
    """
    return _ordered_scene_class()(bg_color=bg_color, ambient_light=ambient_light)


@functools.cache
def _ordered_scene_class() -> type:
    """pyrender.Scene with insertion-ordered node lists; made on first use (pyrender loads only then)."""
    pyrender = load_pyrender()

    class _OrderedScene(pyrender.Scene):
        def add_node(self, node: object, parent_node: object = None) -> None:
            self.__dict__.setdefault("_sequence", {})[node] = len(self.__dict__.get("_sequence", {}))
            super().add_node(node, parent_node=parent_node)

        def _ordered(self, nodes: set) -> list:
            return sorted(nodes, key=self.__dict__.get("_sequence", {}).__getitem__)

        mesh_nodes = property(lambda self: self._ordered(self._mesh_nodes))
        light_nodes = property(lambda self: self._ordered(self._point_light_nodes | self._spot_light_nodes
                                                          | self._directional_light_nodes))
        point_light_nodes = property(lambda self: self._ordered(self._point_light_nodes))
        spot_light_nodes = property(lambda self: self._ordered(self._spot_light_nodes))
        directional_light_nodes = property(lambda self: self._ordered(self._directional_light_nodes))

    _OrderedScene.__module__, _OrderedScene.__qualname__ = __name__, "_OrderedScene"
    return _OrderedScene


def __getattr__(name: str) -> object:
    """``flythrough.gl.scenes._OrderedScene`` for pickle: a scene loaded once is shipped whole to other processes
    (Ray actors), which load pyrender, with their own platform, when they unpickle it."""
    if name == "_OrderedScene":
        return _ordered_scene_class()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def new_camera(*, yfov: float, znear: float, zfar: float) -> object:
    """A pyrender perspective camera whose projection matrix can also be given outright (``camera.projection``,
    (4, 4), e.g. a thin-lens sample's off-axis frustum); None keeps pyrender's symmetric one."""
    pyrender = load_pyrender()

    class _Camera(pyrender.PerspectiveCamera):
        projection: np.ndarray | None = None

        def get_projection_matrix(self, width: int | None = None, height: int | None = None) -> np.ndarray:
            if self.projection is None:
                return super().get_projection_matrix(width, height)
            return self.projection

    return _Camera(yfov=yfov, znear=znear, zfar=zfar)

"""Extra render passes for training datasets: depth, world-space normals and instance ids, per pixel centre.

The colour frames come from the renderer as usual; these come from a second, exact pass: every triangle of the
scene, drawn flat (no lighting, no multisampling) in a colour that encodes its id (24 bits), so each pixel holds
the one triangle seen at its centre and the depth there. From the triangle id follow the instance (one id per
scene node: a mesh or a glTF node, or a part of a moving object, background 0) and the geometric normal (the
triangle's, in world space, turned to face the camera). Depth is z-depth (along the view axis) or the distance
along the pixel's ray. Point clouds get instance ids but no normals (zero vectors). Moving objects are drawn where
the frame has them: :meth:`PassScene.render` takes their transforms (those of the frame's centre sample, the
pose its colour frame's depth map records).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from flythrough.errors import InputError, SceneError
from flythrough.gl.offscreen import Offscreen
from flythrough.gl.platform import load_pyrender
from flythrough.gl.scenes import new_scene
from flythrough.pattern import DEPTH_KINDS

_ID_LIMIT = 1 << 24  # triangle ids are 24-bit colours


@dataclass(frozen=True)
class PassFrame:
    """One frame's passes, each (h, w) rows top to bottom.

    depth : float32, scene units (z-depth or along the ray, as asked), 0 where nothing was hit
    instance : int32, the node id (1 ...; 0 background)
    normal : float32 (h, w, 3), unit world-space normals facing the camera, 0 where nothing (or a point) was hit
    """

    depth: np.ndarray
    instance: np.ndarray
    normal: np.ndarray


class PassScene:
    """The scene's triangles as id-coloured flat geometry, and the tables that decode an id.

    One pass node per mesh node of the scene (in the order the scene was built, so every process numbers them
    alike), holding its geometry in the node's own frame: :meth:`render` gives each the pose its scene node has
    at that moment, or, for the parts of a moving object, the object's transform given for the frame, so objects
    are drawn, and their normals turned, where the colour frame drew them.
    names : the node name of each instance id (index 0 is "background"; a moving object's parts are named after
    it, ``car``, ``car/wheel_fl``)
    """

    def __init__(self, scene: object) -> None:
        pyrender = load_pyrender()
        self.pyrender = new_scene(bg_color=np.zeros(4), ambient_light=np.zeros(3))
        self._source = scene.pyrender
        self._pairs: list[tuple[object, object, int]] = []  # scene node, pass node, instance id
        self._parts = _object_parts(scene)  # scene node -> (object name, its pose in the object's frame)
        self.names = instance_names(scene)
        node_of, normals, anchors = [np.zeros(1, dtype=np.int32)], [np.zeros((1, 3))], [np.zeros((1, 3))]
        first = 1
        for instance, node in enumerate(scene.pyrender.mesh_nodes, start=1):
            primitives = []
            for primitive in node.mesh.primitives:
                if primitive.mode not in (0, 4):  # only points and triangles are drawn
                    continue
                corners, normal = _local_triangles(primitive)
                count = len(corners) // (1 if primitive.mode == 0 else 3)
                ids = np.arange(first, first + count)
                if ids.size and ids[-1] >= _ID_LIMIT:
                    raise SceneError(f"the scene has more than {_ID_LIMIT - 1} triangles; the id pass cannot draw it")
                colours = np.column_stack([ids & 255, (ids >> 8) & 255, (ids >> 16) & 255, np.full(count, 255)])
                material = pyrender.MetallicRoughnessMaterial(
                    baseColorFactor=np.ones(4), doubleSided=bool(getattr(primitive.material, "doubleSided", False)))
                primitives.append(pyrender.Primitive(
                    positions=corners, color_0=np.repeat(colours, 1 if primitive.mode == 0 else 3, axis=0)
                    .astype(np.uint8), mode=0 if primitive.mode == 0 else 4, material=material))
                node_of.append(np.full(count, instance, dtype=np.int32))
                normals.append(normal)
                anchors.append(corners[:: 1 if primitive.mode == 0 else 3])
                first += count
            if primitives:
                pass_node = self.pyrender.add(pyrender.Mesh(primitives=primitives), pose=scene.pyrender.get_pose(node))
                self._pairs.append((node, pass_node, instance))
        self.node_of = np.concatenate(node_of)
        self._normals = np.concatenate(normals)  # in each node's own frame
        self._anchors = np.concatenate(anchors)  # a corner of each triangle, in its node's frame
        self._camera = self.pyrender.add(pyrender.PerspectiveCamera(yfov=1.0, znear=0.05, zfar=100.0))
        self._owners = sorted(getattr(scene, "objects", {}))

    def _world_normals(self, eye: np.ndarray, objects: Mapping[str, np.ndarray]) -> np.ndarray:
        """(F + 1, 3) float32 unit world normals of every id at the nodes' poses (inverse transpose: scaled
        nodes too), each turned to face ``eye``: a flat triangle faces a camera or not as a whole. The pass
        nodes are put there too: a moving object's part at its transform in ``objects``, the static ones where
        their scene nodes are."""
        linear = np.zeros((len(self.names), 3, 3))
        inverse_t = np.zeros((len(self.names), 3, 3))
        shift = np.zeros((len(self.names), 3))
        for source, target, instance in self._pairs:
            owner, local = self._parts.get(source, (None, None))
            if owner is None:
                pose = self._source.get_pose(source)
            else:
                pose = np.asarray(objects[owner], dtype=np.float64) @ local
            self.pyrender.set_pose(target, pose)
            linear[instance], shift[instance] = pose[:3, :3], pose[:3, 3]
            inverse_t[instance] = np.linalg.inv(pose[:3, :3]).T
        normal = np.einsum("fij,fj->fi", inverse_t[self.node_of], self._normals)
        length = np.linalg.norm(normal, axis=1, keepdims=True)
        normal = np.divide(normal, length, out=np.zeros_like(normal), where=length > 0)
        corner = np.einsum("fij,fj->fi", linear[self.node_of], self._anchors) + shift[self.node_of]
        back = np.einsum("fi,fi->f", normal, eye - corner) < 0
        return np.where(back[:, None], -normal, normal).astype(np.float32)

    def render(self, gl: Offscreen, camera_to_world: np.ndarray, *, fov: float, near: float, far: float,
               depth_kind: str = "z", objects: Mapping[str, np.ndarray] | None = None) -> PassFrame:
        """The passes of one view (gl: an Offscreen of the output size with msaa=0). fov vertical, degrees.

        objects : every moving object's name -> its (4, 4) world transform in this view (the frame's centre
        sample); required, as its scene node holds whatever pose the last colour render left there.
        """
        if depth_kind not in DEPTH_KINDS:
            raise InputError(f"depth_kind={depth_kind!r}: expected one of {DEPTH_KINDS}")
        given = sorted(objects or {})
        if given != self._owners:
            raise InputError(f"objects {given}: expected the transforms of the scene's moving objects, "
                             f"{self._owners}")
        pyrender = load_pyrender()
        normals = self._world_normals(np.asarray(camera_to_world, dtype=np.float64)[:3, 3], objects or {})
        camera = self._camera.camera
        camera.yfov, camera.znear, camera.zfar = math.radians(fov), near, far
        camera.aspectRatio = gl.width / gl.height
        self.pyrender.set_pose(self._camera, camera_to_world)
        frame = gl.render(self.pyrender, alpha=True, depth=True, flags=pyrender.RenderFlags.FLAT)
        packed = np.ascontiguousarray(frame.color).view("<u4")[..., 0]  # r | g << 8 | b << 16 | alpha << 24
        ids = np.where(packed >> 24 > 0, packed & 0xFFFFFF, 0)
        ids = np.minimum(ids, len(self.node_of) - 1)
        depth = frame.depth
        if depth_kind == "ray":
            depth = depth * ray_lengths(gl.width, gl.height, fov)
        return PassFrame(depth=depth.astype(np.float32), instance=self.node_of[ids], normal=normals[ids])


def instance_names(scene: object) -> list[str]:
    """The name of each instance id of a scene's passes: "background", then every mesh node's, in the order the
    scene was built (a node without a name: the scene's name and its id)."""
    nodes = scene.pyrender.mesh_nodes
    return ["background", *(node.name or f"{scene.name}/{i}" for i, node in enumerate(nodes, start=1))]


def _object_parts(scene: object) -> dict[object, tuple[str, np.ndarray]]:
    """The mesh nodes below each moving object's node (``scene.objects``: name -> pyrender node), each with its
    pose (4, 4) in the object's frame (the product of the node matrices below the object's, as pyrender takes
    it), so a part's world pose is the object's transform times that."""
    parts = {}
    for name, group in getattr(scene, "objects", {}).items():
        todo = [(child, np.asarray(child.matrix, dtype=np.float64)) for child in group.children]
        while todo:
            node, local = todo.pop()
            if node.mesh is not None:
                parts[node] = (name, local)
            todo.extend((child, local @ child.matrix) for child in node.children)
    return parts


def ray_lengths(width: int, height: int, fov: float) -> np.ndarray:
    """(h, w) ray distance / z-depth at each pixel centre: the length of the ray direction with z = -1.

    Pixel (i, j) (column, row from the top) has its centre at (i + 0.5, j + 0.5); the principal point is the
    image centre (w / 2, h / 2) and the focal length (h / 2) / tan(fov / 2) pixels, square pixels.
    """
    focal = 0.5 * height / math.tan(math.radians(fov) / 2)
    u = (np.arange(width) + 0.5 - width / 2) / focal
    v = (np.arange(height) + 0.5 - height / 2) / focal
    return np.sqrt(1.0 + u[None, :] ** 2 + v[:, None] ** 2)


def _local_triangles(primitive: object) -> tuple[np.ndarray, np.ndarray]:
    """A primitive's corners in its node's frame, three per triangle ((3T, 3); points: one per point), and the
    unit normal of each triangle ((T, 3); points: zeros). Instanced primitives repeat for every instance pose."""
    positions = np.asarray(primitive.positions, dtype=np.float64)
    instances = [np.eye(4)] if primitive.poses is None else list(primitive.poses)
    corners, normals = [], []
    for matrix in instances:
        local = positions @ matrix[:3, :3].T + matrix[:3, 3]
        if primitive.mode == 0:  # points
            corners.append(local)
            normals.append(np.zeros((len(local), 3)))
            continue
        indices = np.arange(len(local)) if primitive.indices is None else np.asarray(primitive.indices, dtype=np.int64)
        triangles = local[indices.reshape(-1, 3)]
        normal = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
        length = np.linalg.norm(normal, axis=1, keepdims=True)
        normals.append(np.divide(normal, length, out=np.zeros_like(normal), where=length > 0))
        corners.append(triangles.reshape(-1, 3))
    return np.concatenate(corners), np.concatenate(normals)

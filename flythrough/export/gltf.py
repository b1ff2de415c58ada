"""glTF 2.0 (``.glb`` or ``.gltf``) of the shot's camera: one camera node, one animation with a LINEAR key per
frame at the frame times, written with pygltflib; optionally with the scene's meshes (trimesh's exporter).

- Frame k is keyed at k / fps seconds, its time in the rendered video: an importer running at the shot's fps
  (Blender: set the scene's frame rate first) shows flythrough's frame k on its frame k. (A closed path's
  frames are at k / fps on the shot's clock too; an open path's shot clock runs N / (N - 1) faster, so its last
  frame shows the path's end.)

- The camera is ``perspective``: ``yfov`` the first frame's vertical fov in radians, ``aspectRatio`` the frames'
  width / height, ``znear``/``zfar`` the nearest and farthest clip planes of the shot. An orthographic one is
  ``orthographic``: ``ymag`` half its ``ortho_height``, ``xmag`` half its width (keyed heights animate both).
  glTF has no panoramic or distorted camera: an equirectangular or fisheye shot's is written as the perspective
  camera looking along the frame's centre (a cube face's 90 degrees; a fisheye's pinhole of the same focal
  length), and its ``extras.flythrough`` holds the real projection and a note saying so.
- The animation's samplers are ``translation`` and ``rotation`` (unit quaternions, signs continuous); a fov that
  varies is animated through ``KHR_animation_pointer`` (``/cameras/0/perspective/yfov``), listed in
  ``extensionsUsed`` only, so viewers without it still play the motion.
- glTF's world is +Y up. A spec whose ``[scene] up`` is another axis is turned by the smallest rotation taking its
  up to +Y (for up = +Z: (x, y, z) -> (x, z, -y)), camera and meshes alike, so the shot looks the same.
- Values are float32 (the only float glTF accessors hold): about 7 significant digits.
"""

from __future__ import annotations

import base64
from collections.abc import Mapping

import numpy as np
from scipy.spatial.transform import Rotation

from flythrough.animation.camera import Poses
from flythrough.animation.lens import PINHOLE, Lens, equivalent_fov
from flythrough.errors import FlythroughError, InputError
from flythrough.export.axes import continuous_quaternions, rotation_to

GLTF_UP = (0.0, 1.0, 0.0)
_FLOAT = 5126  # GL_FLOAT, the component type of every accessor written here
_POINTER = "KHR_animation_pointer"
_PANORAMA_NOTE = ("glTF has no camera of this projection: this perspective camera looks along the frame's centre; "
                  "render through flythrough for the real one")


def gltf_bytes(
    poses: Poses,
    *,
    width: int,
    height: int,
    fps: float,
    near: float,
    far: float,
    up: tuple[float, float, float] = GLTF_UP,
    binary: bool = True,
    scene: object | None = None,
    objects: Mapping[str, np.ndarray] | None = None,
    name: str = "flythrough camera",
    lens: Lens = PINHOLE,
    ortho_height: np.ndarray | None = None,
) -> bytes:
    """The glTF file (GLB bytes, or glTF JSON with its buffer embedded as a data URI when ``binary`` is False).

    poses : the shot's poses; fps : frames per second (frame k at k / fps); near, far : clip planes (scene
    units); up : the spec's world up;
    scene : a trimesh.Scene to include (its meshes), or None for the camera alone;
    objects : node name -> (N, 4, 4) world transforms (the spec's world) per frame: those nodes of ``scene`` are
    animated too (translation, rotation, scale samplers on the same keys);
    lens : the shot's projection; ortho_height : (N,) an orthographic camera's frame height per frame.
    """
    try:
        import pygltflib
    except ImportError:
        raise FlythroughError("glTF export needs pygltflib: pip install 'flythrough[export]'") from None

    world = rotation_to(up, GLTF_UP)
    matrices = world @ poses.camera_to_world
    gltf = _base(pygltflib, scene, world)
    blob = bytearray(gltf.binary_blob() or b"")

    def accessor(values: np.ndarray, kind: str) -> int:
        data = np.ascontiguousarray(values, dtype="<f4")
        while len(blob) % 4:
            blob.append(0)
        gltf.bufferViews.append(pygltflib.BufferView(buffer=0, byteOffset=len(blob), byteLength=data.nbytes))
        blob.extend(data.tobytes())
        flat = data.reshape(len(data), -1)
        gltf.accessors.append(pygltflib.Accessor(
            bufferView=len(gltf.bufferViews) - 1, componentType=_FLOAT, count=len(data), type=kind,
            min=flat.min(axis=0).tolist(), max=flat.max(axis=0).tolist(),
        ))
        return len(gltf.accessors) - 1

    quats = continuous_quaternions(matrices[:, :3, :3])
    aspect = width / height
    if lens.projection == "orthographic":
        if ortho_height is None:
            raise InputError("an orthographic camera's glTF export needs its ortho_height per frame")
        animated = {"ymag": np.asarray(ortho_height, dtype=np.float64) / 2}
        animated["xmag"] = animated["ymag"] * aspect
        camera = pygltflib.Camera(type="orthographic", name=name, orthographic=pygltflib.Orthographic(
            xmag=float(animated["xmag"][0]), ymag=float(animated["ymag"][0]), znear=float(near), zfar=float(far)))
    else:
        animated = {"yfov": np.radians(equivalent_fov(lens, poses.fov))}
        camera = pygltflib.Camera(type="perspective", name=name, perspective=pygltflib.Perspective(
            yfov=float(animated["yfov"][0]), aspectRatio=aspect, znear=float(near), zfar=float(far)))
    if lens.resampled:
        camera.extras = {"flythrough": {**lens.describe(), "note": _PANORAMA_NOTE}}
    gltf.cameras.append(camera)
    node = pygltflib.Node(name=name, camera=len(gltf.cameras) - 1,
                          translation=matrices[0, :3, 3].tolist(), rotation=quats[0].tolist())
    gltf.nodes.append(node)
    node_index = len(gltf.nodes) - 1
    gltf.scenes[gltf.scene or 0].nodes.append(node_index)

    times = accessor(np.arange(len(poses)) / fps, "SCALAR")
    channels, samplers = [], []
    for path, values, kind in (("translation", matrices[:, :3, 3], "VEC3"), ("rotation", quats, "VEC4")):
        samplers.append(pygltflib.AnimationSampler(input=times, output=accessor(values, kind), interpolation="LINEAR"))
        channels.append(pygltflib.AnimationChannel(
            sampler=len(samplers) - 1, target=pygltflib.AnimationChannelTarget(node=node_index, path=path)))
    for field, values in animated.items():
        if not np.ptp(values) > 0:
            continue
        samplers.append(pygltflib.AnimationSampler(input=times, output=accessor(values, "SCALAR"),
                                                   interpolation="LINEAR"))
        pointer = {_POINTER: {"pointer": f"/cameras/{len(gltf.cameras) - 1}/{camera.type}/{field}"}}
        channels.append(pygltflib.AnimationChannel(
            sampler=len(samplers) - 1, target=pygltflib.AnimationChannelTarget(path="pointer", extensions=pointer)))
        gltf.extensionsUsed = sorted({*gltf.extensionsUsed, _POINTER})
    for node_name, transforms in (objects or {}).items():
        target = _node_named(gltf, node_name)
        local = np.linalg.inv(_parent_world(gltf, target)) @ world @ np.asarray(transforms, dtype=np.float64)
        translation, rotation, scale = _decompose(local)
        gltf.nodes[target].matrix = None
        gltf.nodes[target].translation, gltf.nodes[target].rotation, gltf.nodes[target].scale = (
            translation[0].tolist(), rotation[0].tolist(), scale[0].tolist())
        for path, values, kind in (("translation", translation, "VEC3"), ("rotation", rotation, "VEC4"),
                                   ("scale", scale, "VEC3")):
            samplers.append(pygltflib.AnimationSampler(input=times, output=accessor(values, kind),
                                                       interpolation="LINEAR"))
            channels.append(pygltflib.AnimationChannel(
                sampler=len(samplers) - 1, target=pygltflib.AnimationChannelTarget(node=target, path=path)))
    gltf.animations.append(pygltflib.Animation(name=name, channels=channels, samplers=samplers))

    gltf.buffers = [pygltflib.Buffer(byteLength=len(blob))]
    if binary:
        gltf.set_binary_blob(bytes(blob))
        return b"".join(gltf.save_to_bytes())
    gltf.buffers[0].uri = "data:application/octet-stream;base64," + base64.b64encode(bytes(blob)).decode("ascii")
    return gltf.to_json().encode("utf-8")


def _node_named(gltf: object, name: str) -> int:
    """The index of the scene node called ``name`` (an object of the spec)."""
    found = [i for i, node in enumerate(gltf.nodes) if node.name == name]
    if not found:
        names = sorted({node.name for node in gltf.nodes if node.name and node.mesh is not None})
        raise InputError(f"object {name!r} is not a node of the scene ({', '.join(names) or 'no named nodes'})")
    return found[0]


def _local(node: object) -> np.ndarray:
    """(4, 4) a node's transform relative to its parent (its matrix, column-major, or its TRS)."""
    if node.matrix is not None:
        return np.asarray(node.matrix, dtype=np.float64).reshape(4, 4).T
    matrix = np.eye(4)
    if node.rotation is not None:
        matrix[:3, :3] = Rotation.from_quat(node.rotation).as_matrix()
    if node.scale is not None:
        matrix[:3, :3] = matrix[:3, :3] * np.asarray(node.scale)
    if node.translation is not None:
        matrix[:3, 3] = node.translation
    return matrix


def _parent_world(gltf: object, index: int) -> np.ndarray:
    """(4, 4) the world transform of a node's parent (identity for a root node)."""
    parent = {child: i for i, node in enumerate(gltf.nodes) for child in (node.children or [])}
    world = np.eye(4)
    while index in parent:
        index = parent[index]
        world = _local(gltf.nodes[index]) @ world
    return world


def _decompose(matrices: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Translation (N, 3), continuous unit quaternions (N, 4) and scale (N, 3) of (N, 4, 4) transforms without
    shear (a mirrored one keeps its mirror in a negative x scale)."""
    linear = matrices[:, :3, :3]
    scale = np.linalg.norm(linear, axis=1)
    scale[:, 0] *= np.sign(np.linalg.det(linear))
    return matrices[:, :3, 3], continuous_quaternions(linear / scale[:, None, :]), scale


def _base(pygltflib: object, scene: object | None, world: np.ndarray) -> object:
    """An empty glTF with one scene, or the scene's meshes exported by trimesh, turned to +Y up."""
    if scene is None:
        return pygltflib.GLTF2(asset=pygltflib.Asset(generator="flythrough", version="2.0"),
                               scenes=[pygltflib.Scene(nodes=[])], scene=0)
    turned = scene.copy()
    if not np.allclose(world, np.eye(4)):
        turned.apply_transform(world)
    gltf = pygltflib.GLTF2.load_from_bytes(turned.export(file_type="glb"))
    gltf.asset.generator = f"flythrough (scene: {gltf.asset.generator})"
    for mesh in gltf.meshes:  # trimesh leaves the vertex and index views untyped (a validator hint)
        for primitive in mesh.primitives:
            for index in (v for v in vars(primitive.attributes).values() if isinstance(v, int)):
                gltf.bufferViews[gltf.accessors[index].bufferView].target = pygltflib.ARRAY_BUFFER
            if primitive.indices is not None:
                gltf.bufferViews[gltf.accessors[primitive.indices].bufferView].target = pygltflib.ELEMENT_ARRAY_BUFFER
    return gltf

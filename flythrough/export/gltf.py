"""glTF 2.0 (``.glb`` or ``.gltf``) of the shot's camera: one camera node, one animation with a LINEAR key per
frame at the frame times, written with pygltflib; optionally with the scene as flythrough draws it
(:mod:`flythrough.export.gltf_scene`), its moving objects animated on the same keys, and its lights.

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
- Each moving object's node gets translation, rotation and scale samplers on the camera's key times (its
  transform relative to its parent node); the animation is one, so every player plays camera and objects
  together.
- Lights (KHR_lights_punctual) are flythrough's default rig, directional, with pyrender's intensities (a
  radiance factor, as the Khronos sample viewer reads it; Blender's importer: lighting mode "Unitless"); the
  headlight is a child of the camera. glTF has no background or ambient light: they go in the scene's extras.
- Values are float32 (the only float glTF accessors hold): about 7 significant digits.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from scipy.spatial.transform import Rotation

from flythrough.animation.camera import Poses
from flythrough.animation.lens import PINHOLE, Lens, equivalent_fov
from flythrough.errors import FlythroughError, InputError
from flythrough.export.axes import continuous_quaternions, rotation_to
from flythrough.export.gltf_scene import GltfWriter, add_scene

GLTF_UP = (0.0, 1.0, 0.0)
_POINTER = "KHR_animation_pointer"
_PANORAMA_NOTE = ("glTF has no camera of this projection: this perspective camera looks along the frame's centre; "
                  "render through flythrough for the real one")
_LIGHTS = "KHR_lights_punctual"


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
    lights: bool = False,
    look_rig: bool = False,
    shadow_softness: float | None = None,
    background: tuple[float, float, float] | None = None,
    ambient: float | None = None,
    name: str = "flythrough camera",
    lens: Lens = PINHOLE,
    ortho_height: np.ndarray | None = None,
    crease: float = 180.0,
) -> bytes:
    """The glTF file (GLB bytes, or glTF JSON with its buffer embedded as a data URI when ``binary`` is False).

    poses : the shot's poses; fps : frames per second (frame k at k / fps); near, far : clip planes (scene
    units); up : the spec's world up;
    scene : a trimesh.Scene to include, as drawn (:mod:`flythrough.export.gltf_scene`), or None for the camera;
    objects : node name -> (N, 4, 4) world transforms (the spec's world) per frame: those nodes of ``scene`` are
    animated too (translation, rotation, scale samplers on the camera's keys);
    lights : add flythrough's default lights (KHR_lights_punctual): the three world-fixed directional lights
    and the headlight, a child of the camera (``look_rig``: the rig as a [look] rebalances it);
    background, ambient : the scene's, kept in the scene's extras; shadow_softness : degrees, when the [look]
    casts the key light's shadow (glTF's lights say nothing of shadows: a note in the key light's extras).
    lens : the shot's projection; ortho_height : (N,) an orthographic camera's frame height per frame;
    crease : the spec's crease angle (degrees): the scene's normals split where the renderer splits them.
    """
    try:
        import pygltflib
    except ImportError:
        raise FlythroughError("glTF export needs pygltflib: pip install 'flythrough[export]'") from None

    world = rotation_to(up, GLTF_UP)
    matrices = world @ poses.camera_to_world
    writer = GltfWriter(pygltflib)
    gltf = writer.gltf
    if scene is not None:
        gltf.asset.generator = "flythrough (the scene as flythrough draws it)"
        add_scene(writer, scene, world=world, up=np.asarray(up, dtype=np.float64), keep=set(objects or ()),
                  crease=crease)
    headlight = _lights(writer, world, up, look_rig, shadow_softness) if lights else None
    looks = {"background": None if background is None else [float(c) for c in background],
             "ambient": None if ambient is None else float(ambient)}
    if any(value is not None for value in looks.values()):
        gltf.scenes[gltf.scene].extras = {key: value for key, value in looks.items() if value is not None}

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
    node = pygltflib.Node(name=name, camera=len(gltf.cameras) - 1, children=[] if headlight is None else [headlight],
                          translation=matrices[0, :3, 3].tolist(), rotation=quats[0].tolist())
    gltf.nodes.append(node)
    node_index = len(gltf.nodes) - 1
    gltf.scenes[gltf.scene].nodes.append(node_index)

    times = writer.accessor(np.arange(len(poses)) / fps, "SCALAR")
    channels, samplers = [], []

    def animate(target: int | None, path: str, values: np.ndarray, kind: str, **extensions: object) -> None:
        samplers.append(pygltflib.AnimationSampler(input=times, output=writer.accessor(values, kind),
                                                   interpolation="LINEAR"))
        channels.append(pygltflib.AnimationChannel(sampler=len(samplers) - 1, target=pygltflib.AnimationChannelTarget(
            node=target, path=path, extensions=extensions or None)))

    animate(node_index, "translation", matrices[:, :3, 3], "VEC3")
    animate(node_index, "rotation", quats, "VEC4")
    for field, values in animated.items():
        if np.ptp(values) > 0:
            pointer = {"pointer": f"/cameras/{len(gltf.cameras) - 1}/{camera.type}/{field}"}
            animate(None, "pointer", values, "SCALAR", **{_POINTER: pointer})
            writer.uses(_POINTER)
    for node_name, transforms in (objects or {}).items():
        target = _node_named(gltf, node_name)
        local = np.linalg.inv(_parent_world(gltf, target)) @ world @ np.asarray(transforms, dtype=np.float64)
        translation, rotation, scale = _decompose(local)
        gltf.nodes[target].matrix = None
        gltf.nodes[target].translation, gltf.nodes[target].rotation, gltf.nodes[target].scale = (
            translation[0].tolist(), rotation[0].tolist(), scale[0].tolist())
        for path, values, kind in (("translation", translation, "VEC3"), ("rotation", rotation, "VEC4"),
                                   ("scale", scale, "VEC3")):
            animate(target, path, values, kind)
    gltf.animations.append(pygltflib.Animation(name=name, channels=channels, samplers=samplers))
    return writer.to_bytes(binary=binary)


def _lights(writer: GltfWriter, world: np.ndarray, up: tuple[float, float, float], look_rig: bool,
            shadow_softness: float | None) -> int:
    """flythrough's default rig as KHR_lights_punctual directional lights (white, the renderer's intensities,
    each shining along its node's -Z like pyrender's): the world-fixed ones as root nodes, the headlight as a
    node to put under the camera. Returns the headlight's node index."""
    from flythrough.scene.scene import rig_lights, rig_poses

    p = writer.pygltflib
    rig = rig_poses(np.asarray(up, dtype=np.float64), look_rig)
    headlight = rig_lights(look_rig)[0]
    names = ("key", "fill", "back")
    lights = [{"type": "directional", "name": f"flythrough {n} light", "color": [1.0, 1.0, 1.0],
               "intensity": float(intensity)} for n, (_, intensity) in zip(names, rig, strict=True)]
    lights.append({"type": "directional", "name": "flythrough headlight", "color": [1.0, 1.0, 1.0],
                   "intensity": float(headlight)})
    if shadow_softness is not None:  # the key light, the only one that casts in flythrough's render
        lights[0]["extras"] = {"casts_shadow": True, "shadow_softness_degrees": float(shadow_softness)}
    writer.gltf.extensions = {**(writer.gltf.extensions or {}), _LIGHTS: {"lights": lights}}
    writer.uses(_LIGHTS)
    for index, ((pose, _), label) in enumerate(zip(rig, names, strict=True)):
        writer.gltf.nodes.append(p.Node(name=f"flythrough {label} light", matrix=(world @ pose).T.reshape(-1).tolist(),
                                        extensions={_LIGHTS: {"light": index}}))
        writer.gltf.scenes[writer.gltf.scene].nodes.append(len(writer.gltf.nodes) - 1)
    writer.gltf.nodes.append(p.Node(name="flythrough headlight", extensions={_LIGHTS: {"light": len(rig)}}))
    return len(writer.gltf.nodes) - 1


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

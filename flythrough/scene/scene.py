"""The scene ready to render: a source read into a pyrender scene with lights, a camera, bounds and a digest.

A scene that brings no lights gets a default rig of directional lights fixed in the world (key, fill, back)
plus a headlight that follows the camera, so any mesh is lit from any side. The digest hashes everything in
the scene that changes pixels (the file and every asset it resolved, or the built-in geometry; background,
ambient, lights), for the renderer's resume manifest. Reading the source is :mod:`flythrough.scene.load`'s.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh

from flythrough.errors import SceneError
from flythrough.gl.platform import load_pyrender
from flythrough.gl.scenes import PointStyle, new_camera, new_scene
from flythrough.scene.builtins import BUILTIN_SCENES
from flythrough.scene.decimate import decimate
from flythrough.scene.environment import Environment, load_environment
from flythrough.scene.load import read_mesh, source_scene
from flythrough.scene.meshes import CREASE_RULE, surface_mesh
from flythrough.scene.nodes import (
    ObjectGeometry,
    ObjectSource,
    node_label,
    object_geometry,
    static_bounds,
    static_scene,
    swept_bounds,
)
from flythrough.scene.occlusion import occlude
from flythrough.scene.points import cloud_mesh, is_point_cloud
from flythrough.spec.look import Look

# Directional rig in the frame (right, up, front) of the world up: direction the light comes from, intensity.
# Three world-fixed lights plus the headlight: pyrender draws at most 4 directional lights
# (pyrender.constants.MAX_N_LIGHTS) and silently drops the farthest from each mesh beyond that, so a fifth light
# would vanish or pop as the camera moves. Undersides get the headlight whenever the camera sees them.
# Intensities keep a plain light-grey mesh (a scan without colours) below white: at 1.4x these, half the
# Stanford bunny's pixels were clipped at 255.
_RIG = (
    ((0.6, 1.0, 0.8), 1.8),  # key: above, front right
    ((-1.0, 0.5, 0.4), 0.85),  # fill: left
    ((0.0, 0.6, -1.0), 1.0),  # back
)
HEADLIGHT = 0.85
# With a [look] the key light dominates (it alone casts the rig's shadow) and the others only lift what it
# leaves dark, so a shadow reads as one: the fill, back and headlight together give less than the key. The two
# lights that fall on whatever the camera sees, the headlight and [scene] ambient (0.4 of it), are kept low: light
# from the camera's side lights a surface evenly and flattens its form (the Stanford bunny under the studio look
# read as an almost uniformly white shape with key 2.4, fill 0.45, back 0.55, headlight 0.4 and all the ambient).
# The directions are the plain rig's (a key from higher and more to the side modelled the bunny a little more but
# put the demo's objects facing the camera in shadow).
_LOOK_RIG = tuple((direction, intensity) for (direction, _), intensity in zip(_RIG, (3.0, 0.5, 0.6), strict=True))
_LOOK_HEADLIGHT = 0.15
_LOOK_AMBIENT = 0.4
# The baked occlusion reaches 5 % of the scene's diagonal unless [look] ao_distance says; triangles longer than
# half the reach are split first, so contact shadows have vertices to fall on.
_DEFAULT_REACH = 0.05
_REFINE = 0.5
# Material for meshes that carry neither colours nor a material: a light matte grey.
#: The look's environment fields, left out of a digest when it has none.
_ENVIRONMENT_FIELDS = ("environment", "environment_intensity", "environment_rotation", "background")
PLAIN_MATERIAL = {"baseColorFactor": (0.78, 0.78, 0.76, 1.0), "metallicFactor": 0.0, "roughnessFactor": 0.65}


@dataclass(eq=False)
class Scene:
    """A loaded scene ready to render: meshes, lights and one camera node (moved by :meth:`set_camera`).

    pyrender : the pyrender.Scene
    bounds : (2, 3) float, axis-aligned bounds of the geometry
    digest : str, hex hash of everything in the scene that changes pixels
    name : str, the mesh file's stem or the built-in's name
    objects : the animated objects' pyrender nodes by name (named ``object:NAME``; the accumulator moves
    them to each sample's pose, :mod:`flythrough.render.accumulate`); moving : their geometry (for the checks)
    look : the spec's ``[look]`` (tone mapping, exposure, shadows), None: frames as they always were
    content : hex hash of the source alone (the file and its assets): the key of what the user's cache keeps
    of it
    environment : the look's environment (:mod:`flythrough.scene.environment`), None: none
    """

    pyrender: object
    bounds: np.ndarray
    digest: str
    name: str
    _camera: object = field(repr=False)
    _headlight: object | None = field(repr=False)
    meshes: object = field(default=None, repr=False)  # the trimesh.Scene it was made from (for collide)
    objects: dict[str, object] = field(default_factory=dict, repr=False)
    rests: dict[str, np.ndarray] = field(default_factory=dict, repr=False)
    _static: np.ndarray | None = field(default=None, repr=False)
    _boxes: dict[str, np.ndarray | None] = field(default_factory=dict, repr=False)
    moving: tuple[ObjectGeometry, ...] = field(default=(), repr=False)
    look: Look | None = None
    content: str = ""
    environment: Environment | None = field(default=None, repr=False)

    def swept_bounds(self, transforms: Mapping[str, np.ndarray] | None) -> np.ndarray:
        """(2, 3) bounds of the scene with every object at each of its transforms (N, 4, 4): what a shot sees."""
        if not transforms:
            return self.bounds
        return swept_bounds(self._static, self._boxes, dict(transforms))

    def set_camera(
        self, camera_to_world: np.ndarray, *, fov: float, near: float, far: float, aspect: float,
        projection: np.ndarray | None = None, headlight: np.ndarray | None = None,
    ) -> None:
        """Place the camera (pose (4, 4), vertical fov in degrees, clip planes) and the headlight with it;
        `projection` (4, 4) replaces the symmetric frustum (a lens or sub-pixel sample's, same clip planes);
        `headlight` (4, 4) places the headlight elsewhere (a cube face's camera: the headlight stays the frame's)."""
        camera = self._camera.camera
        camera.yfov, camera.znear, camera.zfar, camera.aspectRatio = np.radians(fov), near, far, aspect
        camera.projection = projection
        self.pyrender.set_pose(self._camera, camera_to_world)
        if self._headlight is not None:
            self.pyrender.set_pose(self._headlight, camera_to_world if headlight is None else headlight)

    def set_orthographic(self, camera_to_world: np.ndarray, *, xmag: float, ymag: float, near: float,
                         far: float) -> None:
        """Look through an orthographic camera from now on (the previews' top, front and side views), half
        extents xmag, ymag in scene units; the headlight moves with it."""
        self._camera.camera = load_pyrender().OrthographicCamera(xmag=xmag, ymag=ymag, znear=near, zfar=far)
        self.pyrender.set_pose(self._camera, camera_to_world)
        if self._headlight is not None:
            self.pyrender.set_pose(self._headlight, camera_to_world)


def decorated(mesh: trimesh.Trimesh) -> bool:
    """Whether a mesh brings colours or a material of its own (not trimesh's placeholder for bare UVs)."""
    if not mesh.visual.defined:
        return False
    image = getattr(getattr(mesh.visual, "material", None), "image", None)
    if image is None:
        return True
    placeholder = trimesh.visual.material.empty_material().image
    return image.size != placeholder.size or image.tobytes() != placeholder.tobytes()


def _pyrender_mesh(
    pyrender: object, geometry: object, points: PointStyle, up: np.ndarray, crease: float,
    max_edge: float | None = None, cache_key: str | None = None,
) -> tuple[object, np.ndarray] | None:
    """(pyrender mesh, (4, 4) pose offset) of one trimesh geometry; None for kinds pyrender cannot draw (paths);
    ``max_edge``: longer triangles split (the baked occlusion's vertices); ``cache_key``: what the geometry
    depends on, for the user's cache of its crease split (None: not cached)."""
    if is_point_cloud(geometry):
        return cloud_mesh(geometry, points, up)
    if not isinstance(geometry, trimesh.Trimesh):
        return None
    material = None if decorated(geometry) else pyrender.MetallicRoughnessMaterial(**PLAIN_MATERIAL)
    return surface_mesh(geometry, material, crease=crease, max_edge=max_edge, cache_key=cache_key), np.eye(4)


def _occlusion_distance(look: Look | None, bounds: np.ndarray) -> float | None:
    """The baked occlusion's reach in scene units (None: none baked)."""
    if look is None or look.ambient_occlusion != "baked":
        return None
    return occlusion_reach(look, bounds)


def occlusion_reach(look: Look, bounds: np.ndarray) -> float:
    """The ambient occlusion's reach (baked or screen) in scene units: the look's, else 5 % of the bounds'
    diagonal."""
    if look.ao_distance is not None:
        return float(look.ao_distance)
    return max(_DEFAULT_REACH * float(np.linalg.norm(bounds[1] - bounds[0])), 1e-9)


def up_frame(up: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(up, right, front) unit vectors of the world up's frame, the one the rig and the environment turn with."""
    up = np.asarray(up, dtype=np.float64) / np.linalg.norm(up)
    helper = np.array([0.0, 0.0, 1.0]) if abs(up[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    right = np.cross(up, helper)
    right /= np.linalg.norm(right)
    return up, right, np.cross(right, up)


def _look_settings(look: Look) -> dict:
    """What of the look changes pixels, for the digest: without an environment its fields are left out (the
    digests of looks from before environments stay as they were); with a file, its bytes' hash too."""
    settings = look.model_dump(mode="json")
    if look.environment is None:
        return {key: value for key, value in settings.items() if key not in _ENVIRONMENT_FIELDS}
    if look.environment != "studio":
        settings["environment_content"] = hashlib.sha256(Path(look.environment).read_bytes()).hexdigest()
    return settings


def rig_lights(look: bool) -> tuple[float, float]:
    """(headlight intensity, share of [scene] ambient) of the default rig, plain or rebalanced for a [look]."""
    return (_LOOK_HEADLIGHT, _LOOK_AMBIENT) if look else (HEADLIGHT, 1.0)


def rig_poses(up: np.ndarray, look: bool = False) -> list[tuple[np.ndarray, float]]:
    """Light-to-world poses (a directional light shines along its -Z) and intensities of the fixed rig
    (``look``: rebalanced for the [look], the key light first)."""
    up, right, front = up_frame(up)
    rig = []
    for (r, u, f), intensity in _LOOK_RIG if look else _RIG:
        z = r * right + u * up + f * front  # the light's +Z points back towards where it comes from
        z /= np.linalg.norm(z)
        x = np.cross(up if abs(z @ up) < 0.99 else front, z)
        x /= np.linalg.norm(x)
        pose = np.eye(4)
        pose[:3, :3] = np.column_stack([x, np.cross(z, x), z])
        rig.append((pose, intensity))
    return rig


def _colour(value: object, name: str, size: int) -> np.ndarray:
    array = np.asarray(value, dtype=np.float64).reshape(-1)
    if array.shape != (size,) or not np.all((array >= 0) & (array <= 1)):
        raise SceneError(f"{name}={value!r} must be {size} numbers in [0, 1]")
    return array


def load_scene(
    mesh: Path | None,
    builtin: str | None,
    *,
    background: tuple[float, float, float] = (0.08, 0.09, 0.11),
    ambient: float = 0.25,
    lights: bool = True,
    up: tuple[float, float, float] = (0.0, 1.0, 0.0),
    objects: Sequence[ObjectSource] = (),
    point_size: float = 2.0,
    point_size_world: float | None = None,
    report: Callable[[str], None] | None = None,
    max_triangles: int | None = None,
    cache_dir: Path | None = None,
    look: Look | None = None,
    crease_angle: float = 180.0,
) -> Scene:
    """Load a mesh file or build a built-in scene (exactly one of `mesh`, `builtin`) into a :class:`Scene`.

    background : (3,) floats in [0, 1]; ambient : float in [0, 1], light level everywhere;
    lights : add the default rig (world-fixed directional lights oriented by `up`, plus a headlight);
    up : (3,) world up; objects : the shot's animated objects (their nodes, or mesh files they add), each
    put under a node of its own, ``object:NAME``, that the accumulator moves (each part named after the object,
    :func:`~flythrough.scene.nodes.part_label`: ``car``, ``car/wheel_fl``); point_size : diameter of a point cloud's
    points in output pixels, or point_size_world : in scene units (then point_size is unused); report : called
    with a progress message while a large file loads (e.g. ``print`` to stderr), None: silent; max_triangles :
    simplify meshes to about this many triangles in all (drafts; see :mod:`flythrough.scene.decimate`), cached in
    `cache_dir` when given; look : the spec's [look] (it rebalances the rig and the ambient: only the key light
    casts shadows);
    crease_angle : degrees, surface normals split at edges sharper than this (0: flat, 180: smooth everywhere).
    """
    if (mesh is None) == (builtin is None):
        raise SceneError(f"give exactly one of mesh={mesh!r} and builtin={builtin!r}")
    if builtin is not None and builtin not in BUILTIN_SCENES:
        raise SceneError(f"builtin={builtin!r} is not a built-in scene; expected one of {BUILTIN_SCENES}")
    if not 0.0 <= crease_angle <= 180.0:
        raise SceneError(f"crease_angle={crease_angle!r} must be between 0 and 180 degrees")
    crease = float(crease_angle)
    background = _colour(background, "background", 3)
    ambient_level = float(_colour([ambient], "ambient", 1)[0]) * rig_lights(look is not None)[1]
    up_vector = np.asarray(up, dtype=np.float64).reshape(-1)
    if up_vector.shape != (3,) or not np.linalg.norm(up_vector) > 0:
        raise SceneError(f"up={up!r} must be a non-zero 3-vector")
    for size_name, size in (("point_size", point_size), ("point_size_world", point_size_world or 1.0)):
        if not (np.isfinite(size) and size > 0):
            raise SceneError(f"{size_name}={size!r} must be a positive number")
    points = PointStyle(pixels=float(point_size), world=None if point_size_world is None else float(point_size_world))
    loaded, content, name = source_scene(builtin if builtin is not None else Path(mesh), report=report)
    simplified = {} if max_triangles is None else decimate(
        loaded, max_triangles=max_triangles, content=content, cache_dir=cache_dir, name=name, report=report
    )

    pyrender = load_pyrender()
    scene = new_scene(bg_color=np.array([*background, 1.0]), ambient_light=np.full(3, ambient_level))
    file = builtin if builtin is not None else Path(mesh).name
    moving, animated = object_geometry(loaded, objects, read=read_mesh, source_name=file)
    occlusion = _occlusion_distance(look, np.asarray(loaded.bounds, dtype=np.float64))
    meshes = {key: _pyrender_mesh(pyrender, simplified.get(key, g), points, up_vector, crease,
                                  None if occlusion is None else occlusion * _REFINE,
                                  json.dumps([content, key, max_triangles if key in simplified else None]))
              for key, g in loaded.geometry.items()}
    static = []
    for node in loaded.graph.nodes_geometry:
        transform, key = loaded.graph[node]
        if meshes[key] is not None and node not in animated:
            mesh, offset = meshes[key]
            static.append(scene.add(mesh, pose=transform @ offset, name=node_label(str(node), file=file)))
    groups = {}
    for item in moving:
        own = meshes
        if item.digest is not None:
            own = {key: _pyrender_mesh(pyrender, g, points, up_vector, crease)
                   for key, g in item.scene.geometry.items()}
        groups[item.name] = pyrender.Node(name=f"object:{item.name}", matrix=item.rest)
        scene.add_node(groups[item.name])
        for (local, key), label in zip(item.parts, item.labels, strict=True):
            if own[key] is not None:
                mesh, offset = own[key]
                scene.add_node(pyrender.Node(name=label, mesh=mesh, matrix=local @ offset),
                               parent_node=groups[item.name])
    headlight = None
    rig = rig_poses(up_vector, look is not None) if lights and not scene.light_nodes else []
    for number, (pose, intensity) in enumerate(rig):
        light = pyrender.DirectionalLight(color=np.ones(3), intensity=intensity)
        light.casts_shadow = number == 0  # the key light (flythrough.gl.offscreen: the leading casters)
        scene.add(light, pose=pose)
    head = rig_lights(look is not None)[0]
    if rig:
        headlight = scene.add(pyrender.DirectionalLight(color=np.ones(3), intensity=head))
        headlight.light.casts_shadow = False
    camera = scene.add(new_camera(yfov=np.radians(50.0), znear=0.05, zfar=100.0))

    settings = {
        "content": content,
        "background": background.tolist(),
        "ambient": ambient_level,
        "rig": [[pose.round(12).tolist(), intensity] for pose, intensity in rig],
        "headlight": head if rig else None,
        "plain": PLAIN_MATERIAL,
        "objects": [[o.name, o.rest.round(12).tolist(), o.digest] for o in moving],
        "points": [points.pixels, points.world] if any(map(is_point_cloud, loaded.geometry.values())) else None,
        "decimated": max_triangles if simplified else None,
    }
    if crease < 180.0:  # left out when smooth (as before the crease angle): those digests stay as they were
        settings["crease"] = [crease, CREASE_RULE]
    if look is not None:  # left out without one: the digests of scenes without a look stay as they were
        settings["look"] = _look_settings(look)
    digest = hashlib.sha256(json.dumps(settings, sort_keys=True).encode()).hexdigest()
    if occlusion is not None:
        occlude(scene, static, distance=occlusion, strength=float(look.ao_strength), digest=digest)
    bounds = np.asarray(loaded.bounds, dtype=np.float64)  # of the full scene: a draft frames the same shot
    return Scene(pyrender=scene, bounds=bounds, digest=digest, name=name, _camera=camera, _headlight=headlight,
                 content=content,
                 meshes=static_scene(loaded, animated) if animated else loaded, objects=groups,
                 _static=static_bounds(loaded, animated) if objects else bounds,
                 rests={item.name: item.rest for item in moving}, _boxes={item.name: item.box for item in moving},
                 moving=tuple(moving), look=look, environment=_environment(look, up_vector))


def _environment(look: Look | None, up: np.ndarray) -> Environment | None:
    """The look's environment in the world of ``up`` (None: it has none)."""
    if look is None or look.environment is None:
        return None
    up, right, _ = up_frame(up)
    return load_environment(look.environment, intensity=float(look.environment_intensity),
                            rotation=float(look.environment_rotation), up=up, right=right)

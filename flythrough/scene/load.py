"""Scenes: mesh files and built-in procedural scenes -> a pyrender scene with lights, bounds and a digest.

trimesh reads the files (glTF/GLB with node transforms, materials and textures; OBJ with MTL and textures; PLY
with vertex colours; STL; OFF; ...); pyrender draws them. A scene that brings no lights gets a default rig of
directional lights fixed in the world (key, fill, back) plus a headlight that follows the camera, so any
mesh is lit from any side. The digest hashes everything in the scene that changes pixels (the file and every
asset it resolved, or the built-in geometry; background, ambient, lights), for the renderer's resume manifest.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import urllib.parse
import warnings
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh
from trimesh.resolvers import FilePathResolver

from flythrough.errors import SceneError, SceneWarning, quoted
from flythrough.gl.offscreen import PointStyle
from flythrough.safeio import confine
from flythrough.scene.decimate import decimate
from flythrough.scene.meshes import ply_counts, surface_mesh
from flythrough.scene.nodes import ObjectSource, object_geometry, static_bounds, static_scene, swept_bounds
from flythrough.scene.points import LAS_SUFFIXES, cloud_mesh, is_point_cloud, read_las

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
_HEADLIGHT = 0.85
# Material for meshes that carry neither colours nor a material: a light matte grey.
_PLAIN = {"baseColorFactor": (0.78, 0.78, 0.76, 1.0), "metallicFactor": 0.0, "roughnessFactor": 0.65}
# A scene this large gets a progress line while it loads (bytes of the file).
_LARGE_FILE = 32 << 20
# The near plane never comes closer than far / _DEPTH_RANGE (24-bit depth: no z-fighting at this ratio).
_DEPTH_RANGE = 2000.0
# With the measured clearance the near plane may come as close as far / _CLOSE_RANGE.
_CLOSE_RANGE = 20000.0


@dataclass(eq=False)
class Scene:
    """A loaded scene ready to render: meshes, lights and one camera node (moved by :meth:`set_camera`).

    pyrender : the pyrender.Scene
    bounds : (2, 3) float, axis-aligned bounds of the geometry
    digest : str, hex hash of everything in the scene that changes pixels
    name : str, the mesh file's stem or the built-in's name
    objects : the animated objects' pyrender nodes by name (named ``object:NAME``; the accumulator moves
    them to each sample's pose, :mod:`flythrough.render.accumulate`)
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

    def swept_bounds(self, transforms: Mapping[str, np.ndarray] | None) -> np.ndarray:
        """(2, 3) bounds of the scene with every object at each of its transforms (N, 4, 4): what a shot sees."""
        if not transforms:
            return self.bounds
        return swept_bounds(self._static, self._boxes, dict(transforms))

    def object_clearance(self, positions: np.ndarray, transforms: Mapping[str, np.ndarray]) -> np.ndarray:
        """(N,) a lower bound of each camera's distance (positions (N, 3)) to the moving objects' geometry at
        their transforms (N, 4, 4): the distance to each box's bounding sphere, so automatic near planes that
        come as close as the measured clearance never cut a passing object."""
        nearest = np.full(len(positions), np.inf)
        for name, transform in transforms.items():
            box = self._boxes.get(name)
            if box is None:
                continue
            centre = np.einsum("nij,j->ni", transform[:, :3, :3], box.mean(axis=0)) + transform[:, :3, 3]
            stretch = np.linalg.norm(transform[:, :3, :3], axis=1).max(axis=1)
            reach = 0.5 * float(np.linalg.norm(box[1] - box[0])) * stretch
            nearest = np.minimum(nearest, np.maximum(np.linalg.norm(positions - centre, axis=1) - reach, 0.0))
        return nearest

    def set_camera(
        self, camera_to_world: np.ndarray, *, fov: float, near: float, far: float, aspect: float,
        projection: np.ndarray | None = None,
    ) -> None:
        """Place the camera (pose (4, 4), vertical fov in degrees, clip planes) and the headlight with it;
        `projection` (4, 4) replaces the symmetric frustum (a lens or sub-pixel sample's, same clip planes)."""
        camera = self._camera.camera
        camera.yfov, camera.znear, camera.zfar, camera.aspectRatio = np.radians(fov), near, far, aspect
        camera.projection = projection
        self.pyrender.set_pose(self._camera, camera_to_world)
        if self._headlight is not None:
            self.pyrender.set_pose(self._headlight, camera_to_world)

    def set_orthographic(self, camera_to_world: np.ndarray, *, xmag: float, ymag: float, near: float,
                         far: float) -> None:
        """Look through an orthographic camera from now on (the previews' top, front and side views), half
        extents xmag, ymag in scene units; the headlight moves with it."""
        from flythrough.gl.offscreen import load_pyrender

        self._camera.camera = load_pyrender().OrthographicCamera(xmag=xmag, ymag=ymag, znear=near, zfar=far)
        self.pyrender.set_pose(self._camera, camera_to_world)
        if self._headlight is not None:
            self.pyrender.set_pose(self._headlight, camera_to_world)


# ---------------------------------------------------------------------------------------------------------------
# Built-in scenes


def _piece(
    mesh: trimesh.Trimesh,
    at: tuple[float, float, float],
    rgb: tuple[int, int, int],
    *,
    spin: float = 0.0,
    upright: bool = False,
    flat: bool = False,
) -> trimesh.Trimesh:
    """A primitive in one colour, moved to `at`.

    upright turns trimesh's z axis (of cylinders, cones, capsules, tori) to y; spin (degrees) is about y;
    flat gives every face its own vertices, so it is shaded with the face's normal.
    """
    if upright:
        mesh.apply_transform(trimesh.transformations.rotation_matrix(-np.pi / 2, [1, 0, 0]))
    transform = trimesh.transformations.rotation_matrix(np.radians(spin), [0, 1, 0])
    transform[:3, 3] = at
    mesh.apply_transform(transform)
    if flat:
        mesh.unmerge_vertices()
    mesh.visual.vertex_colors = np.array([*rgb, 255], dtype=np.uint8)
    return mesh


def _checker_ground(size: tuple[float, float], *, cell: float, colours: tuple) -> trimesh.Trimesh:
    """A textured quad on y = 0 centred at the origin: (x, z) extent `size`, checker squares of `cell` units."""
    from PIL import Image

    sx, sz = size
    nx, nz = round(sx / cell), round(sz / cell)
    pixels = 16
    ix, iz = np.meshgrid(np.arange(nx * pixels) // pixels, np.arange(nz * pixels) // pixels)
    image = np.asarray(colours, dtype=np.uint8)[(ix + iz) % 2]
    vertices = np.array([[-sx / 2, 0, -sz / 2], [sx / 2, 0, -sz / 2], [sx / 2, 0, sz / 2], [-sx / 2, 0, sz / 2]])
    uv = np.array([[0, 1], [1, 1], [1, 0], [0, 0]], dtype=np.float64)
    faces = np.array([[0, 2, 1], [0, 3, 2]])
    material = trimesh.visual.material.PBRMaterial(
        baseColorTexture=Image.fromarray(image), metallicFactor=0.0, roughnessFactor=0.9
    )
    visual = trimesh.visual.TextureVisuals(uv=uv, material=material)
    return trimesh.Trimesh(vertices=vertices, faces=faces, visual=visual, process=False)


def _gallery() -> trimesh.Scene:
    """A little street along x (x in [-10, 10]) between two rows of varied objects, y up, ground at y = 0."""
    c = trimesh.creation
    ground = _checker_ground((24.0, 10.0), cell=1.0, colours=((196, 190, 178), (122, 118, 112)))
    walls = [_piece(c.box((24.0, 1.2, 0.3)), (0, 0.6, side * 4.6), (170, 150, 130), flat=True) for side in (-1, 1)]
    objects = [
        _piece(c.box((1.2, 1.2, 1.2)), (-8.5, 0.6, -2.4), (200, 60, 50), spin=20, flat=True),
        _piece(c.icosphere(subdivisions=3, radius=0.8), (-7.0, 0.8, 2.5), (60, 120, 210)),
        _piece(c.cylinder(radius=0.5, height=2.4, sections=48), (-5.2, 1.2, -2.6), (230, 180, 40), upright=True),
        _piece(c.cone(radius=0.8, height=2.0, sections=48), (-3.4, 0.0, 2.3), (80, 170, 90), upright=True),
        _piece(c.torus(major_radius=0.8, minor_radius=0.25), (-1.5, 1.4, -2.5), (180, 70, 170), spin=35),
        _piece(c.box((0.8, 3.0, 0.8)), (0.3, 1.5, 2.6), (240, 240, 235), spin=45, flat=True),
        _piece(c.capsule(height=1.2, radius=0.45), (2.0, 1.05, -2.3), (240, 120, 40), upright=True),
        _piece(c.icosphere(subdivisions=1, radius=0.9), (3.8, 0.9, 2.4), (40, 180, 190), flat=True),
        _piece(c.box((2.0, 0.6, 1.0)), (5.6, 0.3, -2.5), (110, 80, 60), spin=-15, flat=True),
        _piece(c.icosphere(subdivisions=3, radius=0.5), (5.6, 1.1, -2.5), (220, 40, 90)),
        _piece(c.cylinder(radius=0.9, height=0.5, sections=6), (7.4, 0.25, 2.4), (90, 90, 200), upright=True),
        _piece(c.cone(radius=0.6, height=1.8, sections=5), (7.4, 0.5, 2.4), (250, 210, 60), upright=True, flat=True),
        _piece(c.torus(major_radius=1.6, minor_radius=0.2), (10.5, 1.8, 0.0), (210, 170, 60), spin=90),
    ]
    names = ["ground", "wall -z", "wall +z", "red cube", "blue sphere", "yellow cylinder", "green cone",
             "purple torus", "white pillar", "orange capsule", "teal icosahedron", "brown block", "pink sphere",
             "blue hexagon", "yellow pyramid", "ring"]
    return _named([ground, *walls, *objects], names)


def _named(meshes: list[trimesh.Trimesh], names: list[str]) -> trimesh.Scene:
    """A scene whose nodes carry the given names (collision reports name them)."""
    for mesh, name in zip(meshes, names, strict=True):
        mesh.metadata["name"] = name
    return trimesh.Scene(meshes)


def _shapes() -> trimesh.Scene:
    """Four flat-shaded solid-coloured primitives on a grey plane: pixels that do not depend on smoothing."""
    c = trimesh.creation
    return _named(
        [
            _piece(c.box((6.0, 0.1, 6.0)), (0, -0.05, 0), (128, 128, 128), flat=True),
            _piece(c.box((1.0, 1.0, 1.0)), (-1.5, 0.5, 0), (220, 30, 30), flat=True),
            _piece(c.icosphere(subdivisions=1, radius=0.6), (0, 0.6, -1.2), (30, 200, 40), flat=True),
            _piece(
                c.cylinder(radius=0.5, height=1.2, sections=8), (1.5, 0.6, 0), (30, 60, 220), upright=True, flat=True
            ),
            _piece(c.cone(radius=0.5, height=1.0, sections=6), (0, 0, 1.4), (240, 220, 20), upright=True, flat=True),
        ],
        ["ground", "red cube", "green sphere", "blue cylinder", "yellow cone"],
    )


def _traffic() -> trimesh.Scene:
    """The gallery's street with a little car parked at its west end: node "car" (facing +x, origin on the
    ground between its wheels) holding "car_body", "car_cabin" and four wheels "wheel_fl", "wheel_fr", ...,
    so a spec can animate it by name."""
    c = trimesh.creation
    scene = _gallery()
    car = trimesh.transformations.translation_matrix([-9.0, 0.0, 0.0])
    scene.graph.update(frame_to="car", frame_from=scene.graph.base_frame, matrix=car)
    parts = {
        "car_body": _piece(c.box((1.7, 0.45, 0.9)), (0.0, 0.45, 0.0), (240, 200, 30), flat=True),
        "car_cabin": _piece(c.box((0.85, 0.4, 0.8)), (-0.15, 0.875, 0.0), (60, 70, 90), flat=True),
    }
    for name, x, z in (("wheel_fl", 0.55, 0.42), ("wheel_fr", 0.55, -0.42), ("wheel_rl", -0.55, 0.42),
                       ("wheel_rr", -0.55, -0.42)):
        parts[name] = _piece(c.cylinder(radius=0.24, height=0.16, sections=16), (x, 0.24, z), (30, 30, 30),
                             flat=True)
    for name, mesh in parts.items():
        scene.add_geometry(mesh, node_name=name, geom_name=name, parent_node_name="car")
    return scene


_BUILDERS: dict[str, Callable[[], trimesh.Scene]] = {"gallery": _gallery, "shapes": _shapes, "traffic": _traffic}
BUILTIN_SCENES = tuple(_BUILDERS)


# ---------------------------------------------------------------------------------------------------------------
# Loading


class _RecordingResolver(FilePathResolver):
    """trimesh's file resolver, keeping the bytes of every asset (MTL, textures, .bin) a mesh file pulls in."""

    def __init__(self, source: Path) -> None:
        super().__init__(str(source))
        self.assets: dict[str, bytes] = {}

    def get(self, name: str) -> bytes:
        data = super().get(name)
        self.assets[name] = data
        return data


def _announce(path: Path, suffix: str, report: Callable[[str], None] | None) -> None:
    """Say what a large file holds before the long part of loading it (`report` takes the message)."""
    size = path.stat().st_size
    if report is None or size < _LARGE_FILE:
        return
    counts = ply_counts(path) if suffix == "ply" else None
    if counts is not None and counts[1]:
        report(f"loading {path.name}: {counts[1] / 1e6:.1f} M triangles ...")
    elif counts is not None:
        report(f"loading {path.name}: {counts[0] / 1e6:.1f} M points ...")
    else:
        report(f"loading {path.name}: {size / 2**20:.0f} MB ...")


def _indexed(path: Path, suffix: str) -> bool:
    """Whether a file is a PLY whose faces share vertices (a scan) or a point cloud: trimesh's processing
    (merging coincident vertices, seconds on millions) has nothing to do there. A triangle soup (three vertices
    of its own per face) is still merged, so it is shaded smooth as before."""
    counts = ply_counts(path) if suffix == "ply" else None
    return counts is not None and (counts[1] == 0 or counts[0] < 3 * counts[1])


def _read_mesh(
    path: Path, *, process: bool = True, report: Callable[[str], None] | None = None
) -> tuple[trimesh.Scene, str]:
    """The trimesh scene of a mesh file and the hash of the file with every asset it resolved."""
    path = Path(path)
    if not path.is_file():
        raise SceneError(f"mesh {str(path)!r}: no such file")
    suffix = path.suffix.lower().lstrip(".")
    readable = (*trimesh.available_formats(), *LAS_SUFFIXES)
    if suffix not in readable:
        raise SceneError(
            f"mesh {str(path)!r}: format {suffix!r} is not readable; expected one of {', '.join(sorted(readable))}"
        )
    resolver = _RecordingResolver(path)
    try:
        _announce(path, suffix, report)
        digest = hashlib.sha256()
        with path.open("rb") as stream:  # streamed: no second copy of a large file in memory
            for block in iter(lambda: stream.read(1 << 20), b""):
                digest.update(block)
        if suffix == "gltf":
            _check_gltf(path, path.read_bytes())
        with _trimesh_problems() as problems:
            if suffix in LAS_SUFFIXES:
                loaded = trimesh.Scene(read_las(path))
            else:
                loaded = trimesh.load(path, force="scene", resolver=resolver, process=False)
                _process(loaded, path, clean=process, merge=not _indexed(path, suffix))
    except OSError as error:
        raise SceneError(f"mesh {quoted(str(path))}: cannot read it ({error.strerror or error})") from error
    except SceneError:
        raise
    except Exception as error:  # trimesh's loaders raise anything from KeyError to struct.error
        reason = str(error)[:200] or f"{type(error).__name__}: truncated or malformed data"
        raise SceneError(f"mesh {quoted(str(path))}: not a readable {suffix} file ({reason})") from error
    for problem in problems:
        warnings.warn(f"mesh {quoted(str(path))}: {problem}; it renders without it", SceneWarning, stacklevel=2)
    drawable = (trimesh.Trimesh, trimesh.PointCloud)
    if not any(isinstance(g, drawable) and len(getattr(g, "faces", g.vertices)) for g in loaded.geometry.values()):
        raise SceneError(f"mesh {quoted(str(path))}: holds no triangles or points to render")
    for name in sorted(resolver.assets):
        digest.update(name.encode() + b"\0" + resolver.assets[name])
    return loaded, digest.hexdigest()


def _check_gltf(path: Path, data: bytes) -> None:
    """A .gltf must be a JSON object whose external buffers hold the bytes it declares (trimesh reads other
    files of the folder for a non-JSON one, and fails with an empty message on a short buffer)."""
    try:
        gltf = json.loads(data)
    except (ValueError, RecursionError) as error:
        raise SceneError(f"mesh {quoted(str(path))}: not a glTF file, it is not valid JSON "
                         f"({str(error)[:200] or 'nested too deeply'})") from None
    if not isinstance(gltf, dict):
        raise SceneError(f"mesh {quoted(str(path))}: not a glTF file (expected a JSON object)")
    buffers = gltf.get("buffers", [])
    for number, buffer in enumerate(buffers if isinstance(buffers, list) else []):
        uri = buffer.get("uri") if isinstance(buffer, dict) else None
        if not isinstance(uri, str) or uri.startswith("data:"):
            continue
        file = confine(path.parent, urllib.parse.unquote(uri), f"glTF buffer {number} uri")
        size = file.stat().st_size if file.is_file() else None
        declared = buffer.get("byteLength")
        if size is None:
            raise SceneError(f"mesh {quoted(str(path))}: buffer {number} {quoted(uri)} is missing")
        if isinstance(declared, int) and size < declared:
            raise SceneError(f"mesh {quoted(str(path))}: buffer {number} {quoted(uri)} holds {size} bytes but "
                             f"the file declares {declared} (truncated?)")


@contextlib.contextmanager
def _trimesh_problems() -> Iterator[list[str]]:
    """The problems trimesh logs and recovers from while loading (a texture it cannot load, dropped at
    debug level), collected so they can be reported naming the file."""
    problems: list[str] = []

    class Collect(logging.Handler):
        def emit(self, record: logging.LogRecord) -> None:
            if record.levelno >= logging.WARNING or record.exc_info:
                error = record.exc_info[1] if record.exc_info else None
                detail = f" ({type(error).__name__}: {str(error)[:200]})" if error is not None else ""
                problems.append(f"{record.getMessage()[:200]}{detail}")

    logger = logging.getLogger("trimesh")
    handler, level, propagate = Collect(), logger.level, logger.propagate
    logger.addHandler(handler)
    logger.setLevel(logging.DEBUG)
    logger.propagate = False
    try:
        yield problems
    finally:
        logger.removeHandler(handler)
        logger.setLevel(level)
        logger.propagate = propagate


def _process(loaded: trimesh.Scene, path: Path, *, clean: bool, merge: bool = True) -> None:
    """trimesh's load-time processing (``clean``: drop non-finite vertices, and with ``merge`` merge
    duplicates), done here so the faces with NaN or infinite vertices can be reported: they are not drawn (all
    of them: blank frames). A scan that shares its vertices already skips the merge (seconds on millions)."""
    total = bad = 0
    for geometry in loaded.geometry.values():
        if isinstance(geometry, trimesh.Trimesh):
            kept = None
            if len(geometry.faces):
                kept = np.isfinite(geometry.vertices).all(axis=1)[geometry.faces].all(axis=1)
                total += len(geometry.faces)
                bad += int((~kept).sum())
            if clean and merge:
                geometry.process()
            elif clean and kept is not None and not kept.all():
                geometry.update_faces(kept)
    if bad:
        what = "every face" if bad == total else f"{bad} of {total} faces"
        warnings.warn(f"mesh {quoted(str(path))}: {what} has NaN or infinite vertex coordinates and is not "
                      f"drawn", SceneWarning, stacklevel=2)


def _trimesh_scene(
    source: Path | str, *, process: bool = True, report: Callable[[str], None] | None = None
) -> tuple[trimesh.Scene, str, str]:
    """(trimesh scene, content hash, name) of a built-in name or a mesh path."""
    if isinstance(source, str) and source in _BUILDERS:
        built = _BUILDERS[source]()
        return built, hashlib.sha256(built.export(file_type="glb")).hexdigest(), source
    loaded, digest = _read_mesh(Path(source), process=process, report=report)
    return loaded, digest, Path(source).stem


def object_rests(source: Path | str, objects: Sequence[ObjectSource]) -> dict[str, np.ndarray]:
    """The rest world transforms (4, 4) of the objects' nodes by name (no OpenGL needed; checks the names)."""
    moving, _ = object_geometry(_trimesh_scene(source)[0], objects, read=_read_mesh)
    return {item.name: item.rest for item in moving}


def swept_scene_bounds(
    source: Path | str, objects: Sequence[ObjectSource], transforms: Callable[[dict[str, np.ndarray]], dict]
) -> np.ndarray:
    """(2, 3) bounds of a scene whose objects move (no OpenGL needed): the static geometry and every object's
    box at each transform ``transforms(rests)`` gives (name -> (N, 4, 4), from the objects' rest poses)."""
    loaded = _trimesh_scene(source)[0]
    moving, animated = object_geometry(loaded, objects, read=_read_mesh)
    placed = transforms({item.name: item.rest for item in moving})
    return swept_bounds(static_bounds(loaded, animated), {item.name: item.box for item in moving}, placed)


def scene_bounds(source: Path | str) -> np.ndarray:
    """(2, 3) axis-aligned bounds of a mesh file or built-in scene (no OpenGL needed)."""
    return np.asarray(_trimesh_scene(source)[0].bounds, dtype=np.float64)


def scene_meshes(
    source: Path | str, objects: Sequence[ObjectSource] = (), *, process: bool = True
) -> trimesh.Scene:
    """The trimesh scene of a mesh file or built-in scene, read in full (no OpenGL needed); a file that is
    not a readable mesh is a :class:`SceneError`. ``process=False`` skips trimesh's clean-up (merging
    vertices, which takes 97 % of reading a 1.3 M-triangle PLY): the geometry queries do their own.
    With ``objects``, only what they do not animate."""
    loaded = _trimesh_scene(source, process=process)[0]
    if not objects:
        return loaded
    _, animated = object_geometry(loaded, objects, read=_read_mesh)
    return static_scene(loaded, animated)


def _decorated(mesh: trimesh.Trimesh) -> bool:
    """Whether a mesh brings colours or a material of its own (not trimesh's placeholder for bare UVs)."""
    if not mesh.visual.defined:
        return False
    image = getattr(getattr(mesh.visual, "material", None), "image", None)
    if image is None:
        return True
    placeholder = trimesh.visual.material.empty_material().image
    return image.size != placeholder.size or image.tobytes() != placeholder.tobytes()


def _pyrender_mesh(
    pyrender: object, geometry: object, points: PointStyle, up: np.ndarray
) -> tuple[object, np.ndarray] | None:
    """(pyrender mesh, (4, 4) pose offset) of one trimesh geometry; None for kinds pyrender cannot draw (paths)."""
    if is_point_cloud(geometry):
        return cloud_mesh(geometry, points, up)
    if not isinstance(geometry, trimesh.Trimesh):
        return None
    material = None if _decorated(geometry) else pyrender.MetallicRoughnessMaterial(**_PLAIN)
    return surface_mesh(geometry, material), np.eye(4)


def _rig_poses(up: np.ndarray) -> list[tuple[np.ndarray, float]]:
    """Light-to-world poses (a directional light shines along its -Z) and intensities of the fixed rig."""
    up = up / np.linalg.norm(up)
    helper = np.array([0.0, 0.0, 1.0]) if abs(up[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    right = np.cross(up, helper)
    right /= np.linalg.norm(right)
    front = np.cross(right, up)
    rig = []
    for (r, u, f), intensity in _RIG:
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
) -> Scene:
    """Load a mesh file or build a built-in scene (exactly one of `mesh`, `builtin`) into a :class:`Scene`.

    background : (3,) floats in [0, 1]; ambient : float in [0, 1], light level everywhere;
    lights : add the default rig (world-fixed directional lights oriented by `up`, plus a headlight);
    up : (3,) world up; objects : the shot's animated objects (their nodes, or mesh files they add), each
    put under a node of its own, ``object:NAME``, that the accumulator moves; point_size : diameter of a point cloud's
    points in output pixels, or point_size_world : in scene units (then point_size is unused); report : called
    with a progress message while a large file loads (e.g. ``print`` to stderr), None: silent; max_triangles :
    simplify meshes to about this many triangles in all (drafts; see :mod:`flythrough.scene.decimate`), cached in
    `cache_dir` when given.
    """
    from flythrough.gl.offscreen import load_pyrender, new_camera, new_scene

    if (mesh is None) == (builtin is None):
        raise SceneError(f"give exactly one of mesh={mesh!r} and builtin={builtin!r}")
    if builtin is not None and builtin not in _BUILDERS:
        raise SceneError(f"builtin={builtin!r} is not a built-in scene; expected one of {BUILTIN_SCENES}")
    background = _colour(background, "background", 3)
    ambient_level = float(_colour([ambient], "ambient", 1)[0])
    up_vector = np.asarray(up, dtype=np.float64).reshape(-1)
    if up_vector.shape != (3,) or not np.linalg.norm(up_vector) > 0:
        raise SceneError(f"up={up!r} must be a non-zero 3-vector")
    for size_name, size in (("point_size", point_size), ("point_size_world", point_size_world or 1.0)):
        if not (np.isfinite(size) and size > 0):
            raise SceneError(f"{size_name}={size!r} must be a positive number")
    points = PointStyle(pixels=float(point_size), world=None if point_size_world is None else float(point_size_world))
    loaded, content, name = _trimesh_scene(builtin if builtin is not None else Path(mesh), report=report)
    simplified = {} if max_triangles is None else decimate(
        loaded, max_triangles=max_triangles, content=content, cache_dir=cache_dir, name=name, report=report
    )

    pyrender = load_pyrender()
    scene = new_scene(bg_color=np.array([*background, 1.0]), ambient_light=np.full(3, ambient_level))
    moving, animated = object_geometry(loaded, objects, read=_read_mesh)
    meshes = {key: _pyrender_mesh(pyrender, simplified.get(key, g), points, up_vector)
              for key, g in loaded.geometry.items()}
    for node in loaded.graph.nodes_geometry:
        transform, key = loaded.graph[node]
        if meshes[key] is not None and node not in animated:
            mesh, offset = meshes[key]
            scene.add(mesh, pose=transform @ offset, name=str(node))
    groups = {}
    for item in moving:
        own = meshes
        if item.digest is not None:
            own = {key: _pyrender_mesh(pyrender, g, points, up_vector) for key, g in item.scene.geometry.items()}
        groups[item.name] = pyrender.Node(name=f"object:{item.name}", matrix=item.rest)
        scene.add_node(groups[item.name])
        for local, key in item.parts:
            if own[key] is not None:
                mesh, offset = own[key]
                scene.add_node(pyrender.Node(mesh=mesh, matrix=local @ offset), parent_node=groups[item.name])
    headlight = None
    rig = _rig_poses(up_vector) if lights and not scene.light_nodes else []
    for pose, intensity in rig:
        scene.add(pyrender.DirectionalLight(color=np.ones(3), intensity=intensity), pose=pose)
    if rig:
        headlight = scene.add(pyrender.DirectionalLight(color=np.ones(3), intensity=_HEADLIGHT))
    camera = scene.add(new_camera(yfov=np.radians(50.0), znear=0.05, zfar=100.0))

    settings = {
        "content": content,
        "background": background.tolist(),
        "ambient": ambient_level,
        "rig": [[pose.round(12).tolist(), intensity] for pose, intensity in rig],
        "headlight": _HEADLIGHT if rig else None,
        "plain": _PLAIN,
        "objects": [[o.name, o.rest.round(12).tolist(), o.digest] for o in moving],
        "points": [points.pixels, points.world] if any(map(is_point_cloud, loaded.geometry.values())) else None,
        "decimated": max_triangles if simplified else None,
    }
    digest = hashlib.sha256(json.dumps(settings, sort_keys=True).encode()).hexdigest()
    bounds = np.asarray(loaded.bounds, dtype=np.float64)  # of the full scene: a draft frames the same shot
    return Scene(pyrender=scene, bounds=bounds, digest=digest, name=name, _camera=camera, _headlight=headlight,
                 meshes=static_scene(loaded, animated) if animated else loaded, objects=groups,
                 _static=static_bounds(loaded, animated) if objects else bounds,
                 rests={item.name: item.rest for item in moving}, _boxes={item.name: item.box for item in moving})


def clip_planes(
    bounds: np.ndarray,
    positions: np.ndarray,
    *,
    near: float | None = None,
    far: float | None = None,
    clearance: np.ndarray | None = None,
    fov: np.ndarray | float = 50.0,
    aspect: float = 16 / 9,
) -> tuple[np.ndarray, np.ndarray]:
    """Near and far plane distances per camera, from the scene's bounding sphere, so nothing clips.

    bounds : (2, 3) float; positions : (N, 3) float camera positions; near, far : fixed values (None: automatic).
    Returns near (N,), far (N,): far reaches beyond the sphere's far side; near is half the distance to the
    sphere (a point seen 60 degrees off the view axis has half its distance as depth) but never closer than
    far / 2000 (cameras inside the scene), which keeps 24-bit depth free of z-fighting.
    With ``clearance`` (N,), each camera's measured distance to the nearest surface (fov (N,) vertical
    degrees, aspect width / height), near is 0.9 of the depth that distance has at the frustum's corner, so
    no visible surface is cut; it stays above far / 20000 (24-bit depth then still resolves far / 800 at
    the far plane), below which :func:`flythrough.checks.scene_checks.check_shot` reports the cut.
    """
    bounds = np.asarray(bounds, dtype=np.float64)
    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    centre = bounds.mean(axis=0)
    radius = max(0.5 * float(np.linalg.norm(bounds[1] - bounds[0])), 1e-9)
    distance = np.linalg.norm(positions - centre, axis=1)
    auto_far = 1.02 * (distance + radius)
    far_planes = np.full(len(positions), float(far)) if far is not None else auto_far
    auto_near = np.maximum(0.5 * (distance - radius), far_planes / _DEPTH_RANGE)
    if clearance is not None:
        clearance = np.asarray(clearance, dtype=np.float64).reshape(-1)
        half = np.tan(np.radians(np.broadcast_to(np.asarray(fov, dtype=np.float64), distance.shape)) / 2)
        corner = 1.0 / np.sqrt(1.0 + half**2 * (1.0 + aspect**2))  # cos of the corner ray's angle to the axis
        measured = np.where(np.isfinite(clearance), 0.9 * clearance * corner, auto_near)
        auto_near = np.maximum(np.maximum(0.5 * (distance - radius), measured), far_planes / _CLOSE_RANGE)
    near_planes = np.full(len(positions), float(near)) if near is not None else auto_near
    if np.any(near_planes <= 0) or np.any(near_planes >= far_planes):
        raise SceneError(f"near={near!r}, far={far!r}: need 0 < near < far for every frame")
    return near_planes, far_planes

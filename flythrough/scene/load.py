"""Reading a scene source (a mesh file or a built-in's name) into a trimesh scene, safely; no OpenGL needed.

trimesh reads the files (glTF/GLB with node transforms, materials and textures; OBJ with MTL and textures; PLY
with vertex colours; STL; OFF; LAS/LAZ point clouds; ...). Reading checks what trimesh does not (a glTF's
JSON and its external buffers, buffers confined to the file's folder), turns any loader failure into a
:class:`SceneError` naming the file, reports the problems trimesh recovers from and the faces it cannot draw,
skips trimesh's vertex merging where there is nothing to merge (indexed PLY scans, point clouds), and hashes
the file with every asset it pulled in. The queries here (bounds, swept bounds, the objects' rest poses, the
static meshes) answer from the trimesh scene alone.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import os
import urllib.parse
import warnings
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

import numpy as np
import trimesh
from trimesh.resolvers import FilePathResolver

from flythrough import stops
from flythrough.errors import InputError, SceneError, SceneWarning, quoted
from flythrough.limits import MAX_ASSET_BYTES, MAX_MESH_COORDINATE, MAX_TEXTURE_PIXELS
from flythrough.safeio import confine, open_regular, read_regular
from flythrough.scene.builtins import BUILTIN_SCENES, builtin_scene
from flythrough.scene.headers import check_header
from flythrough.scene.meshes import ply_counts
from flythrough.scene.nodes import ObjectSource, object_geometry, static_bounds, static_scene, swept_bounds
from flythrough.scene.points import LAS_SUFFIXES, read_las

# A scene this large gets a progress line while it loads (bytes of the file).
_LARGE_FILE = 32 << 20


class _RecordingResolver(FilePathResolver):
    """trimesh's file resolver, keeping the bytes of every asset (MTL, textures, .bin) a mesh file pulls in."""

    def __init__(self, source: Path) -> None:
        super().__init__(str(source))
        self.assets: dict[str, bytes] = {}

    def get(self, name: str) -> bytes:
        """The bytes of asset ``name`` (as trimesh's resolver finds it, inside the mesh's folder), read as an
        untrusted file: a FIFO, device or directory is refused without blocking, a file over
        :data:`MAX_ASSET_BYTES` too (trimesh then skips a texture with a warning, or fails on a buffer)."""
        for candidate in (name.strip(), name.strip().lstrip("/"), os.path.split(name)[-1]):
            try:
                path = Path(self.absolute(candidate))
            except ValueError:
                continue
            if os.path.lexists(path):
                try:
                    data = read_regular(path, "mesh asset", limit=MAX_ASSET_BYTES, follow=True)
                except (InputError, FileNotFoundError) as error:
                    raise OSError(str(error)) from None
                self.assets[name] = data
                return data
        self.absolute(name)  # a name that leaves the folder raises trimesh's own error
        raise FileNotFoundError(name)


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


def read_mesh(
    path: Path, *, process: bool = True, report: Callable[[str], None] | None = None
) -> tuple[trimesh.Scene, str]:
    """The trimesh scene of a mesh file and the hash of the file with every asset it resolved."""
    path = Path(path)
    if not path.is_file():
        kind = "not a regular file" if os.path.exists(path) else "no such file"
        raise SceneError(f"mesh {str(path)!r}: {kind}")
    suffix = path.suffix.lower().lstrip(".")
    readable = (*trimesh.available_formats(), *LAS_SUFFIXES)
    if suffix not in readable:
        raise SceneError(
            f"mesh {str(path)!r}: format {suffix!r} is not readable; expected one of {', '.join(sorted(readable))}"
        )
    resolver = _RecordingResolver(path)
    try:
        _announce(path, suffix, report)
        digest = _file_hash(path)
        check_header(path, suffix)
        if suffix == "gltf":
            _check_gltf(path, read_regular(path, "mesh", limit=MAX_ASSET_BYTES, follow=True))
        with _trimesh_problems() as problems, _texture_guard():
            if suffix in LAS_SUFFIXES:
                loaded = trimesh.Scene(read_las(path))
            else:
                loaded = trimesh.load(path, force="scene", resolver=resolver, process=False)
            _validate(loaded, path)
            _skip_large_textures(loaded, problems)
            _process(loaded, path, clean=process, merge=not _indexed(path, suffix))
    except SceneError:
        raise
    except InputError as error:
        raise SceneError(f"mesh {quoted(str(path))}: {error}") from None
    except OSError as error:
        raise SceneError(f"mesh {quoted(str(path))}: cannot read it ({error.strerror or error})") from error
    except Exception as error:  # trimesh's loaders raise anything from KeyError to struct.error
        reason = str(error)[:200] or f"{type(error).__name__}: truncated or malformed data"
        raise SceneError(f"mesh {quoted(str(path))}: not a readable {suffix} file ({reason})") from error
    stops.check()  # trimesh's `except BaseException` may have swallowed a stop
    for problem in problems:
        warnings.warn(f"mesh {quoted(str(path))}: {problem}; it renders without it", SceneWarning, stacklevel=2)
    drawable = (trimesh.Trimesh, trimesh.PointCloud)
    if not any(isinstance(g, drawable) and len(getattr(g, "faces", g.vertices)) for g in loaded.geometry.values()):
        raise SceneError(f"mesh {quoted(str(path))}: holds no triangles or points to render")
    _check_bounds(loaded, path)
    for name in sorted(resolver.assets):
        digest.update(name.encode() + b"\0" + resolver.assets[name])
    return loaded, digest.hexdigest()


def _file_hash(path: Path) -> hashlib._Hash:
    """The sha256 of a file's bytes, streamed: no second copy of a large file in memory."""
    digest = hashlib.sha256()
    with open_regular(path, "mesh", limit=2**63, follow=True) as stream:  # never blocks on a FIFO
        for block in iter(lambda: stream.read(1 << 20), b""):
            digest.update(block)
    return digest


def file_content(source: Path | str) -> str | None:
    """The content hash of a mesh file whose geometry is all in its own bytes (PLY, STL, OFF), read without
    loading it; None for a built-in scene and for formats that pull geometry from other files (glTF buffers,
    OBJ's materials, which split it), whose hash is known only once loaded (:func:`read_mesh`)."""
    if isinstance(source, str) and source in BUILTIN_SCENES:
        return None
    path = Path(source)
    if path.suffix.lower() not in (".ply", ".stl", ".off") or not path.is_file():
        return None
    try:
        return _file_hash(path).hexdigest()
    except (OSError, InputError):
        return None  # read_mesh says why, with the file's name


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
    """trimesh's load-time processing (``clean`` and ``merge``: merge duplicate vertices); the vertices and
    faces it cannot draw were dropped by :func:`_validate` already, for every command alike. A scan that shares
    its vertices already skips the merge (seconds on millions)."""
    if not (clean and merge):
        return
    for geometry in loaded.geometry.values():
        if isinstance(geometry, trimesh.Trimesh):
            geometry.process()


def _validate(loaded: trimesh.Scene, path: Path) -> None:
    """Check every geometry before any native code (the renderer, the collision engine) sees it, the same for
    every command: a coordinate beyond :data:`MAX_MESH_COORDINATE` or a face index outside the vertices is a
    SceneError; NaN or infinite vertices, the faces that use them and degenerate faces (a vertex repeated) are
    dropped, with one warning saying how many."""
    bad_faces = total = bad_points = degenerate = 0
    for name, geometry in loaded.geometry.items():
        if not isinstance(geometry, trimesh.Trimesh | trimesh.PointCloud):
            continue
        vertices = np.asarray(geometry.vertices)
        if vertices.ndim != 2 or (vertices.size and vertices.shape[1] != 3) or vertices.dtype.kind not in "fiu":
            raise SceneError(f"mesh {quoted(str(path))}: geometry {quoted(name)} has vertices of shape "
                             f"{vertices.shape}, expected (n, 3) numbers")
        finite = np.isfinite(vertices).all(axis=1)
        with np.errstate(invalid="ignore"):
            huge = finite & (np.abs(vertices) > MAX_MESH_COORDINATE).any(axis=1)
        if huge.any():
            first = int(np.flatnonzero(huge)[0])
            raise SceneError(f"mesh {quoted(str(path))}: vertex {first} of {quoted(name)} is at "
                             f"{np.array2string(vertices[first], precision=3)}; mesh coordinates must lie within "
                             f"+-{MAX_MESH_COORDINATE:g} (the bound of spec coordinates)")
        if isinstance(geometry, trimesh.PointCloud):
            if not finite.all():
                bad_points += int((~finite).sum())
                colours = geometry.colors if len(geometry.colors) == len(vertices) else None
                geometry.vertices = vertices[finite]
                if colours is not None:
                    geometry.colors = np.asarray(colours)[finite]
            continue
        faces = np.asarray(geometry.faces)
        if faces.size:
            if faces.ndim != 2 or faces.shape[1] != 3 or faces.dtype.kind not in "iu":
                raise SceneError(f"mesh {quoted(str(path))}: geometry {quoted(name)} has faces of shape "
                                 f"{faces.shape}, expected (n, 3) vertex indices")
            if faces.min() < 0 or faces.max() >= len(vertices):
                raise SceneError(f"mesh {quoted(str(path))}: geometry {quoted(name)} has face indices in "
                                 f"[{faces.min()}, {faces.max()}] but {len(vertices)} vertices")
        total += len(faces)
        kept = finite[faces].all(axis=1) if len(faces) else np.ones(0, dtype=bool)
        repeated = (faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2]) | (faces[:, 0] == faces[:, 2]) \
            if len(faces) else np.zeros(0, dtype=bool)
        bad_faces += int((~kept).sum())
        degenerate += int((repeated & kept).sum())
        if not (kept & ~repeated).all():
            geometry.update_faces(kept & ~repeated)
        if not finite.all():
            if len(faces) == 0:  # a cloud of vertices without faces
                bad_points += int((~finite).sum())
            geometry.update_vertices(finite)
    if bad_faces:
        what = "every face" if bad_faces == total else f"{bad_faces} of {total} faces"
        warnings.warn(f"mesh {quoted(str(path))}: {what} has NaN or infinite vertex coordinates; dropped, for "
                      f"every command", SceneWarning, stacklevel=3)
    if degenerate:
        warnings.warn(f"mesh {quoted(str(path))}: {degenerate} degenerate face(s) (a vertex repeated) dropped",
                      SceneWarning, stacklevel=3)
    if bad_points:
        warnings.warn(f"mesh {quoted(str(path))}: {bad_points} point(s) with NaN or infinite coordinates dropped",
                      SceneWarning, stacklevel=3)


def _check_bounds(loaded: trimesh.Scene, path: Path) -> None:
    """The scene's world bounds (its node transforms applied) finite and within :data:`MAX_MESH_COORDINATE`."""
    try:
        bounds = loaded.bounds
    except (ValueError, IndexError):  # trimesh on a graph it cannot place
        bounds = np.full((2, 3), np.nan)
    if bounds is None:
        return
    bounds = np.asarray(bounds, dtype=np.float64)
    if not np.isfinite(bounds).all() or np.abs(bounds).max() > MAX_MESH_COORDINATE:
        raise SceneError(f"mesh {quoted(str(path))}: its node transforms place geometry at "
                         f"{np.array2string(bounds, precision=3)}; world coordinates must be finite and within "
                         f"+-{MAX_MESH_COORDINATE:g}")


@contextlib.contextmanager
def _texture_guard() -> Iterator[None]:
    """While trimesh loads: Pillow's decompression-bomb warning silenced (a texture over the limit is reported
    by :func:`_skip_large_textures`, naming the mesh, and a bomb over Pillow's own error limit fails to load
    with a warning)."""
    from PIL import Image

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", Image.DecompressionBombWarning)
        yield


def _skip_large_textures(loaded: trimesh.Scene, problems: list[str]) -> None:
    """Drop every texture of more than :data:`MAX_TEXTURE_PIXELS` (read from its header; decoding it would
    take GBs), noting each in ``problems``."""
    for name, geometry in loaded.geometry.items():
        material = getattr(getattr(geometry, "visual", None), "material", None)
        if material is None:
            continue
        for attribute in ("image", "baseColorTexture", "emissiveTexture", "normalTexture",
                          "metallicRoughnessTexture", "occlusionTexture"):
            image = getattr(material, attribute, None)
            size = getattr(image, "size", None)
            if isinstance(size, tuple) and len(size) == 2 and size[0] * size[1] > MAX_TEXTURE_PIXELS:
                with contextlib.suppress(AttributeError, TypeError, ValueError):
                    setattr(material, attribute, None)
                problems.append(f"texture {attribute} of {quoted(name)} is {size[0]}x{size[1]} pixels, more than "
                                f"{MAX_TEXTURE_PIXELS} (skipped)")


def source_scene(
    source: Path | str, *, process: bool = True, report: Callable[[str], None] | None = None
) -> tuple[trimesh.Scene, str, str]:
    """(trimesh scene, content hash, name) of a built-in name or a mesh path."""
    if isinstance(source, str) and source in BUILTIN_SCENES:
        built = builtin_scene(source)
        return built, hashlib.sha256(built.export(file_type="glb")).hexdigest(), source
    loaded, digest = read_mesh(Path(source), process=process, report=report)
    return loaded, digest, Path(source).stem


def object_rests(source: Path | str, objects: Sequence[ObjectSource]) -> dict[str, np.ndarray]:
    """The rest world transforms (4, 4) of the objects' nodes by name (no OpenGL needed; checks the names)."""
    moving, _ = object_geometry(source_scene(source)[0], objects, read=read_mesh)
    return {item.name: item.rest for item in moving}


def swept_scene_bounds(
    source: Path | str, objects: Sequence[ObjectSource], transforms: Callable[[dict[str, np.ndarray]], dict]
) -> np.ndarray:
    """(2, 3) bounds of a scene whose objects move (no OpenGL needed): the static geometry and every object's
    box at each transform ``transforms(rests)`` gives (name -> (N, 4, 4), from the objects' rest poses)."""
    loaded = source_scene(source)[0]
    moving, animated = object_geometry(loaded, objects, read=read_mesh)
    placed = transforms({item.name: item.rest for item in moving})
    return swept_bounds(static_bounds(loaded, animated), {item.name: item.box for item in moving}, placed)


def scene_bounds(source: Path | str) -> np.ndarray:
    """(2, 3) axis-aligned bounds of a mesh file or built-in scene (no OpenGL needed)."""
    return np.asarray(source_scene(source)[0].bounds, dtype=np.float64)


def scene_meshes(
    source: Path | str, objects: Sequence[ObjectSource] = (), *, process: bool = True
) -> trimesh.Scene:
    """The trimesh scene of a mesh file or built-in scene, read in full (no OpenGL needed); a file that is
    not a readable mesh is a :class:`SceneError`. ``process=False`` skips trimesh's clean-up (merging
    vertices, which takes 97 % of reading a 1.3 M-triangle PLY): the geometry queries do their own.
    With ``objects``, only what they do not animate."""
    loaded = source_scene(source, process=process)[0]
    if not objects:
        return loaded
    _, animated = object_geometry(loaded, objects, read=read_mesh)
    return static_scene(loaded, animated)

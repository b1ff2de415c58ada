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
import urllib.parse
import warnings
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

import numpy as np
import trimesh
from trimesh.resolvers import FilePathResolver

from flythrough.errors import SceneError, SceneWarning, quoted
from flythrough.safeio import confine
from flythrough.scene.builtins import BUILTIN_SCENES, builtin_scene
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


def read_mesh(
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
        digest = _file_hash(path)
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


def _file_hash(path: Path) -> hashlib._Hash:
    """The sha256 of a file's bytes, streamed: no second copy of a large file in memory."""
    digest = hashlib.sha256()
    with path.open("rb") as stream:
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
    except OSError:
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

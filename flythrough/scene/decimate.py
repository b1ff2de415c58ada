"""Draft decimation: meshes above a triangle budget simplified (fast-simplification), cached on disk.

A draft render of a 5 M-triangle scan spends its time in the rasteriser, not in what it shows at preview
quality; quadric edge collapse to the budget keeps the silhouette (the tests compare masks) and costs seconds,
once: the result is kept in the output directory's state folder under a hash of the scene's content and the
budget, so the next draft starts fast, and a changed file (or budget) gets a new one (the stale one is removed).

The budget is shared water-fill fashion: small meshes keep every triangle, the large ones are cut to one
common cap so that the scene's total meets the budget. Vertex colours and texture coordinates follow each
simplified vertex from the nearest original vertex.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import os
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np
import trimesh

from flythrough.errors import SceneError, SceneWarning, quoted

_VERSION = 2  # of the cache's layout and the simplification settings: bump to invalidate every cache
_PREFIX = "decimated-"


def _caps(counts: list[int], budget: int) -> int:
    """The largest cap c with sum(min(n, c)) <= budget (triangle counts `counts`)."""
    counts = sorted(counts)
    remaining = budget
    for i, count in enumerate(counts):
        share = remaining // (len(counts) - i)
        if count > share:
            return max(share, 1)
        remaining -= count
    return counts[-1]


def _simplify(mesh: trimesh.Trimesh, target: int) -> dict[str, np.ndarray]:
    """Arrays of `mesh` simplified to about `target` triangles: vertices, faces and the attributes it had."""
    try:
        import fast_simplification
    except ImportError as error:  # pragma: no cover (a dependency; only a broken install lacks it)
        raise SceneError("--draft decimation needs fast-simplification: pip install fast-simplification") from error
    vertices, faces = fast_simplification.simplify(
        np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int32), target_count=target
    )
    arrays = {"vertices": vertices, "faces": faces.astype(np.int32)}
    visual = mesh.visual
    uv = getattr(visual, "uv", None) if visual.kind == "texture" else None
    colours = visual.vertex_colors if visual.kind == "vertex" else None
    if uv is not None or colours is not None:
        from scipy.spatial import cKDTree

        nearest = cKDTree(np.asarray(mesh.vertices)).query(vertices)[1]
        if uv is not None:
            arrays["uv"] = np.asarray(uv)[nearest]
        if colours is not None:
            arrays["colours"] = np.asarray(colours)[nearest]
    return arrays


def _rebuilt(original: trimesh.Trimesh, arrays: dict[str, np.ndarray]) -> trimesh.Trimesh:
    """A trimesh of simplified arrays with the original's material or colours."""
    if "uv" in arrays:
        visual = trimesh.visual.TextureVisuals(uv=arrays["uv"], material=original.visual.material)
    elif "colours" in arrays:
        visual = trimesh.visual.ColorVisuals(vertex_colors=arrays["colours"])
    else:
        visual = None
    return trimesh.Trimesh(arrays["vertices"], arrays["faces"], visual=visual, process=False)


def cache_key(content: str, max_triangles: int) -> str:
    """Hex name of a decimated scene: the scene's content hash, the budget and the simplifier's version."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        simplifier = version("fast-simplification")
    except PackageNotFoundError:  # pragma: no cover
        simplifier = "absent"
    text = json.dumps([_VERSION, content, int(max_triangles), simplifier])
    return hashlib.sha256(text.encode()).hexdigest()[:32]


def _digest(key: str, results: dict[str, dict[str, np.ndarray]]) -> str:
    """sha256 of the cache's source key and of every array (name, dtype, shape, bytes), in a fixed order."""
    digest = hashlib.sha256(key.encode())
    for name in results:
        for field in sorted(results[name]):
            array = np.ascontiguousarray(results[name][field])
            digest.update(json.dumps([name, field, array.dtype.str, list(array.shape)]).encode())
            digest.update(array.tobytes())
    return digest.hexdigest()


#: The arrays a cached mesh may hold: (dtype kind, itemsize, columns).
_FIELDS = {"vertices": ("f", 8, 3), "faces": ("i", 4, 3), "uv": ("f", 8, 2), "colours": ("u", 1, 4)}


def _cache_limit(meshes: dict[str, trimesh.Trimesh]) -> int:
    """The most bytes a cache of `meshes` simplified can hold: each no larger than its original."""
    per_vertex = 8 * 3 + 8 * 2 + 4  # float64 xyz and uv, RGBA colours
    return 2**20 + sum(len(m.vertices) * per_vertex + len(m.faces) * 12 + 4096 for m in meshes.values())


def _check_arrays(name: str, arrays: dict[str, np.ndarray], original: trimesh.Trimesh) -> str | None:
    """Why the cached arrays of `name` are not a simplification of `original`, or None when they can be."""
    for field, array in arrays.items():
        kind, size, columns = _FIELDS.get(field, (None, 0, 0))
        if kind is None:
            return f"{name}: unexpected array {field!r}"
        if array.dtype.kind != kind or array.dtype.itemsize != size or array.ndim != 2 or array.shape[1] != columns:
            return f"{name}/{field}: {array.dtype} {array.shape}, expected {columns} columns of {kind}{size}"
    if "vertices" not in arrays or "faces" not in arrays:
        return f"{name}: vertices or faces missing"
    vertices, faces = arrays["vertices"], arrays["faces"]
    if len(vertices) > len(original.vertices) or len(faces) > len(original.faces):
        return f"{name}: more vertices or faces than the mesh it simplifies"
    if not np.isfinite(vertices).all() or ("uv" in arrays and not np.isfinite(arrays["uv"]).all()):
        return f"{name}: non-finite coordinates"
    if faces.size and (faces.min() < 0 or faces.max() >= len(vertices)):
        return f"{name}: face indices outside its {len(vertices)} vertices"
    for field in ("uv", "colours"):
        if field in arrays and len(arrays[field]) != len(vertices):
            return f"{name}/{field}: {len(arrays[field])} rows for {len(vertices)} vertices"
    low, high = np.asarray(original.bounds, dtype=np.float64)
    slack = 0.1 * float(np.linalg.norm(high - low)) + 1e-9
    if vertices.size and ((vertices < low - slack).any() or (vertices > high + slack).any()):
        return f"{name}: vertices outside the bounds of the mesh it simplifies"
    return None


def _read_cache(path: Path, key: str, meshes: dict[str, trimesh.Trimesh]) -> tuple[dict | None, str | None]:
    """(the cached arrays per geometry name, None) of a whole, valid cache of `meshes` made for `key`, else
    (None, why not: None when there is no cache). The file is untrusted input: read without following a link,
    never a FIFO or directory, size-capped, every member stored (a compressed one could be a zip bomb), its
    digest and every array's shape, type, range and face indices checked against the mesh it stands for."""
    import zipfile

    from flythrough.errors import InputError
    from flythrough.safeio import open_regular

    limit = _cache_limit(meshes)
    try:
        handle = open_regular(path, "draft cache", limit=limit)
    except FileNotFoundError:
        return None, None
    except InputError as error:
        return None, str(error)
    try:
        with handle:
            with zipfile.ZipFile(handle) as archive:
                infos = archive.infolist()
            if len(infos) > 1 + 4 * len(meshes) or any(
                    i.compress_type != zipfile.ZIP_STORED or i.file_size > limit for i in infos):
                return None, "not a cache this program wrote (compressed or unexpected members)"
            handle.seek(0)
            with np.load(handle, allow_pickle=False) as data:
                meta = json.loads(str(data["meta"]))
                stored = meta["names"]
                if meta.get("key") != key or sorted(stored) != sorted(meshes):
                    return None, "made for another scene or budget"
                results = {name: {k.split("/", 1)[1]: data[k] for k in data.files if k.startswith(f"{i}/")}
                           for i, name in enumerate(stored)}
    except (OSError, ValueError, KeyError, TypeError, EOFError, RecursionError, zipfile.BadZipFile) as error:
        return None, f"unreadable ({type(error).__name__})"
    for name, arrays in results.items():
        problem = _check_arrays(name, arrays, meshes[name])
        if problem is not None:
            return None, problem
    if meta.get("digest") != _digest(key, results):
        return None, "its digest does not match its content"
    return results, None


def _write_cache(cache_dir: Path, path: Path, key: str, results: dict[str, dict[str, np.ndarray]]) -> None:
    """Store the decimated arrays (atomically, uncompressed, with the digest of their content and their source
    key) and remove the folder's other, stale, decimated scenes (regular files only)."""
    from flythrough.safeio import private_dir, regular_file, write_atomic

    cache_dir.parent.mkdir(parents=True, exist_ok=True)  # the output directory, before its first frame
    private_dir(cache_dir)
    meta = {"version": _VERSION, "key": key, "names": list(results), "digest": _digest(key, results)}
    arrays = {"meta": np.array(json.dumps(meta))}
    for i, name in enumerate(results):
        arrays.update({f"{i}/{field}": value for field, value in results[name].items()})
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    if os.path.lexists(path) and not regular_file(path):
        warnings.warn(f"draft cache {quoted(str(path))} is not a regular file; the decimated scene is not kept "
                      f"(remove it)", SceneWarning, stacklevel=3)
        return
    write_atomic(path, buffer.getvalue())
    for stale in cache_dir.glob(f"{_PREFIX}*.npz"):
        if stale.name != path.name and regular_file(stale):
            with contextlib.suppress(OSError):
                stale.unlink()


def _typed(arrays: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The simplifier's arrays in the cache's types (float64 coordinates, int32 faces, uint8 RGBA colours)."""
    types = {"vertices": np.float64, "faces": np.int32, "uv": np.float64, "colours": np.uint8}
    return {field: np.ascontiguousarray(value, dtype=types[field]) for field, value in arrays.items()}


def decimate(
    loaded: trimesh.Scene,
    *,
    max_triangles: int,
    content: str,
    cache_dir: Path | None,
    name: str,
    report: Callable[[str], None] | None = None,
) -> dict[str, trimesh.Trimesh]:
    """Simplified stand-ins for the meshes of `loaded` so that it holds at most about `max_triangles` triangles.

    content : the scene's content hash (the cache key); cache_dir : folder of the cache (None: no cache);
    name : the scene's name for messages. Returns {geometry name: simplified mesh}, empty when the scene is
    within the budget; `loaded` itself is left whole (the scene-aware checks measure the full geometry).
    """
    if not isinstance(max_triangles, int) or max_triangles < 1:
        raise SceneError(f"max_triangles={max_triangles!r} must be a positive integer")
    meshes = {key: g for key, g in loaded.geometry.items() if isinstance(g, trimesh.Trimesh) and len(g.faces)}
    total = sum(len(g.faces) for g in meshes.values())
    if total <= max_triangles:
        return {}
    cap = _caps([len(g.faces) for g in meshes.values()], max_triangles)
    large = sorted(key for key, g in meshes.items() if len(g.faces) > cap)
    key = cache_key(content, max_triangles)
    path = None if cache_dir is None else Path(cache_dir) / f"{_PREFIX}{key}.npz"
    results, problem = (None, None) if path is None else _read_cache(path, key, {k: meshes[k] for k in large})
    if problem is not None:
        warnings.warn(f"draft cache {quoted(str(path))} discarded ({problem}); decimating again", SceneWarning,
                      stacklevel=2)
    if results is None:
        if report is not None:
            report(f"decimating {name}: {total / 1e6:.1f} M -> {max_triangles / 1e6:.1f} M triangles for the draft ...")
        results = {mesh: _typed(_simplify(meshes[mesh], cap)) for mesh in large}
        if path is not None:
            _write_cache(Path(cache_dir), path, key, results)
    elif report is not None:
        report(f"draft of {name}: decimated meshes from {path}")
    return {mesh: _rebuilt(meshes[mesh], results[mesh]) for mesh in large}

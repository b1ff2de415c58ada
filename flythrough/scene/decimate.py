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

import hashlib
import io
import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import trimesh

from flythrough.errors import SceneError

_VERSION = 1  # of the cache's layout and the simplification settings: bump to invalidate every cache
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


def _read_cache(path: Path, names: list[str]) -> dict[str, dict[str, np.ndarray]] | None:
    """The cached arrays per geometry name, or None when the file is absent or not a whole cache of `names`."""
    try:
        with np.load(path, allow_pickle=False) as data:
            stored = json.loads(str(data["names"]))
            if sorted(stored) != sorted(names):
                return None
            return {name: {k.split("/", 1)[1]: data[k] for k in data.files if k.startswith(f"{i}/")}
                    for i, name in enumerate(stored)}
    except (OSError, ValueError, KeyError, json.JSONDecodeError):
        return None


def _write_cache(cache_dir: Path, path: Path, results: dict[str, dict[str, np.ndarray]]) -> None:
    """Store the decimated arrays (atomically) and remove the folder's other, stale, decimated scenes."""
    from flythrough.safeio import private_dir, write_atomic

    cache_dir.parent.mkdir(parents=True, exist_ok=True)  # the output directory, before its first frame
    private_dir(cache_dir)
    arrays = {"names": np.array(json.dumps(list(results)))}
    for i, name in enumerate(results):
        arrays.update({f"{i}/{key}": value for key, value in results[name].items()})
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    write_atomic(path, buffer.getvalue())
    for stale in cache_dir.glob(f"{_PREFIX}*.npz"):
        if stale.name != path.name:
            stale.unlink(missing_ok=True)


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
    path = None if cache_dir is None else Path(cache_dir) / f"{_PREFIX}{cache_key(content, max_triangles)}.npz"
    results = None if path is None else _read_cache(path, large)
    if results is None:
        if report is not None:
            report(f"decimating {name}: {total / 1e6:.1f} M -> {max_triangles / 1e6:.1f} M triangles for the draft ...")
        results = {key: _simplify(meshes[key], cap) for key in large}
        if path is not None:
            _write_cache(Path(cache_dir), path, results)
    elif report is not None:
        report(f"draft of {name}: decimated meshes from {path}")
    return {key: _rebuilt(meshes[key], results[key]) for key in large}

"""Scene checks on a 1.3 M-triangle mesh: clearance against trimesh, and what validate adds for a big scene.

The mesh is an icosphere of subdivision 8 (1 310 720 triangles) with smooth bumps, made here. Run by
``make bench``. Goals (issue 11):

1. clearance for 10^4 points at least 20x faster than ``trimesh.proximity.closest_point`` (with rtree) at
   1e-6 relative agreement. trimesh needs about 0.1 s per point on this mesh, so it runs on the first
   ``BASELINE_POINTS`` of the points (after building its triangle r-tree, which is timed on its own) and its
   time is scaled to 10^4; the agreement is taken on those points.
2. ``flythrough validate`` of a 240-frame orbit of that mesh (read from a PLY file), the first time (nothing in
   the user's cache) against ``trimesh.load`` of the mesh (goal: at most 1 s more), and once cached against a
   plain validate, the same shot with a tiny mesh (goal: at most 0.5 s more). In one process (imports paid
   once), medians of 3 interleaved runs (issue 25), in CPU seconds (of every thread): on a machine shared by
   other work, a validate of 1 CPU second took 3 to 6 s of wall time. Measured (issue 25): first time - load
   0.78 s, cached - plain 0.34 s (0.59 s before the candidate search, the bounds and the model boxes were
   trimmed; docs/scene.md says what moved it).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import trimesh
from timer import best_time

from flythrough.checks.collide import Collider
from flythrough.checks.geometry import geometry_of
from flythrough.cli import main

N_POINTS = 10**4
BASELINE_POINTS = 40


def bumpy_sphere() -> trimesh.Trimesh:
    sphere = trimesh.creation.icosphere(subdivisions=8)
    n = sphere.vertices / np.linalg.norm(sphere.vertices, axis=1)[:, None]
    bump = 1.0 + 0.05 * np.sin(7 * n[:, 0]) * np.sin(5 * n[:, 1]) * np.sin(3 * n[:, 2] + 1.0)
    return trimesh.Trimesh(sphere.vertices * bump[:, None], sphere.faces, process=False)


def shell_points(count: int, seed: int = 0) -> np.ndarray:
    """Points at 1.1 to 3 radii in random directions: where cameras around the object would be."""
    rng = np.random.default_rng(seed)
    direction = rng.normal(size=(count, 3))
    direction /= np.linalg.norm(direction, axis=1)[:, None]
    return direction * rng.uniform(1.1, 3.0, size=(count, 1))


def test_clearance_against_trimesh_closest_point(figures):
    mesh = bumpy_sphere()
    points = shell_points(N_POINTS)
    geometry = geometry_of([("sphere", mesh, np.eye(4))])
    ours_time = best_time(lambda: Collider(geometry).clearance(points), repeats=2)
    distance, _ = Collider(geometry).clearance(points)

    start = time.perf_counter()
    baseline = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
    _ = baseline.triangles_tree  # trimesh's r-tree, built once per mesh
    tree_time = time.perf_counter() - start
    start = time.perf_counter()
    _, reference, _ = trimesh.proximity.closest_point(baseline, points[:BASELINE_POINTS])
    per_point = (time.perf_counter() - start) / BASELINE_POINTS
    baseline_time = tree_time + per_point * N_POINTS

    error = float(np.max(np.abs(distance[:BASELINE_POINTS] - reference) / reference))
    ratio = baseline_time / ours_time
    print(f"\nclearance of {N_POINTS} points, {len(mesh.faces)} triangles: flythrough {ours_time:.2f} s, trimesh "
          f"{baseline_time:.1f} s (r-tree {tree_time:.2f} s + {per_point * 1e3:.0f} ms/point, measured on "
          f"{BASELINE_POINTS} points) -> {ratio:.0f}x faster, max relative difference {error:.1e}")
    figures.add("collide: clearance of 10^4 points, speed-up over trimesh", ratio, "x", goal=">= 20")
    assert error <= 1e-6
    assert ratio >= 20.0


def _spec(path: Path, mesh: str, frames: int = 240) -> Path:
    angle = np.linspace(0.0, 2.0 * np.pi, 8, endpoint=False)
    keys = ", ".join(f"[{2.5 * np.cos(a):.6f}, 0.8, {2.5 * np.sin(a):.6f}]" for a in angle)
    path.write_text(f'[scene]\nmesh = "{mesh}"\n[output]\nframes = {frames}\n[path]\nclosed = true\n'
                    f'target = [0, 0, 0]\n[path.position]\nkeys = [{keys}]\n')
    return path


def test_validate_adds_little_beyond_loading_the_mesh(tmp_path, capsys, figures, monkeypatch):
    bumpy_sphere().export(tmp_path / "sphere.ply")
    trimesh.creation.icosphere(subdivisions=0, radius=0.5).export(tmp_path / "tiny.ply")
    big, tiny = _spec(tmp_path / "big.toml", "sphere.ply"), _spec(tmp_path / "tiny.toml", "tiny.ply")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    runs: dict[str, list[float]] = {"first": [], "cached": [], "plain": [], "load": []}
    cpu = time.process_time
    for _ in range(3):  # interleaved, medians: the machine may be shared
        monkeypatch.setenv("FLYTHROUGH_CACHE_MB", "0")  # the first time: nothing cached
        runs["first"].append(best_time(lambda: main(["validate", str(big)]), repeats=1, clock=cpu))
        monkeypatch.delenv("FLYTHROUGH_CACHE_MB")
        # the warm-up run of best_time fills the cache
        runs["cached"].append(best_time(lambda: main(["validate", str(big)]), repeats=1, clock=cpu))
        runs["plain"].append(best_time(lambda: main(["validate", str(tiny)]), repeats=1, clock=cpu))
        runs["load"].append(best_time(lambda: trimesh.load(tmp_path / "sphere.ply"), repeats=1, clock=cpu))
    out = capsys.readouterr().out
    assert "valid" in out and "INVALID" not in out
    first, cached, plain, load = (float(np.median(times)) for times in runs.values())
    print(f"\nvalidate, 240 frames, {len(bumpy_sphere().faces)} triangles (CPU, medians of 3, in one process): first "
          f"time {first:.2f} s, cached {cached:.2f} s; plain validate (a tiny mesh) {plain:.2f} s; trimesh.load "
          f"{load:.2f} s")
    print(f"  first time - load = {first - load:.2f} s (goal <= 1 s); cached - plain = {cached - plain:.2f} s "
          f"(goal <= 0.5 s)")
    figures.add("validate 1.3 M: first time", first, "s")
    figures.add("validate 1.3 M: trimesh.load of the mesh", load, "s")
    figures.add("validate 1.3 M: first time - trimesh.load", first - load, "s", goal="<= 1")
    figures.add("validate 1.3 M: cached - plain validate", cached - plain, "s", goal="<= 0.5")
    assert first - plain <= 6.0 * load  # a guard against regressions, not the goal

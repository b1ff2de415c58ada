"""Draft decimation: the budget's water-fill, the silhouette kept, colours carried, the on-disk cache, the CLI."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from hypothesis import given
from hypothesis import strategies as st
from render_helpers import look_at, needs_gl

from flythrough.cli import main
from flythrough.gl.offscreen import Offscreen
from flythrough.scene import decimate as decimate_module
from flythrough.scene.decimate import _caps
from flythrough.scene.scene import load_scene

pytestmark = needs_gl  # load_scene builds pyrender meshes

W, H = 320, 240


def _bumpy(path, *, subdivisions: int = 6, bumps: float = 9.0) -> None:
    sphere = trimesh.creation.icosphere(subdivisions=subdivisions)
    v = sphere.vertices
    radius = 1 + 0.05 * np.sin(bumps * v[:, 0]) * np.sin(bumps * v[:, 1] + 1) * np.sin(bumps * v[:, 2] + 2)
    trimesh.Trimesh(v * radius[:, None], sphere.faces, process=False).export(path)


def test_caps_keep_small_meshes_whole_and_cut_the_large_to_one_cap():
    assert _caps([10, 100, 1000], 500) == 390  # 10 + 100 + 390 = 500
    assert _caps([1000, 1000], 500) == 250
    assert _caps([10, 20], 500) == 20  # everything fits


@given(st.lists(st.integers(1, 10**6), min_size=1, max_size=8), st.integers(1, 10**6))
def test_caps_meet_the_budget_as_closely_as_one_cap_can(counts, budget):
    cap = _caps(counts, budget)
    used = sum(min(n, cap) for n in counts)
    assert used <= max(budget, len(counts))  # at least one triangle per mesh
    if cap < max(counts):
        assert sum(min(n, cap + len(counts)) for n in counts) > budget  # not far below it


def _mask(scene, pose) -> np.ndarray:
    scene.set_camera(pose, fov=50.0, near=0.1, far=10.0, aspect=W / H)
    with Offscreen(W, H, msaa=0) as gl:
        return gl.render(scene.pyrender).color.sum(axis=-1) > 0


def test_decimation_keeps_the_silhouette(tmp_path):
    _bumpy(tmp_path / "scan.ply")  # 81920 triangles
    full = load_scene(tmp_path / "scan.ply", None, background=(0.0, 0.0, 0.0))
    draft = load_scene(tmp_path / "scan.ply", None, background=(0.0, 0.0, 0.0), max_triangles=8000)
    triangles = sum(len(p.indices) for m in draft.pyrender.meshes for p in m.primitives)
    assert 7000 <= triangles <= 8000
    np.testing.assert_array_equal(draft.bounds, full.bounds)  # a draft frames the same shot
    assert draft.digest != full.digest
    for eye in ([0.0, 0.0, 2.4], [1.5, 1.2, 1.3], [0.2, -2.0, 0.9]):
        pose = look_at(np.array(eye), np.zeros(3))
        a, b = _mask(full, pose), _mask(draft, pose)
        assert 0.2 < a.mean() < 0.9
        assert (a & b).sum() / (a | b).sum() >= 0.97


def test_vertex_colours_follow_the_simplified_vertices(tmp_path):
    sphere = trimesh.creation.icosphere(subdivisions=5)
    sphere.visual.vertex_colors = np.where(sphere.vertices[:, 1:2] > 0, [255, 0, 0, 255], [0, 0, 255, 255])
    scene = trimesh.Scene(sphere)
    result = decimate_module.decimate(scene, max_triangles=2000, content="x", cache_dir=None, name="ball")
    [simplified] = result.values()
    assert len(next(iter(scene.geometry.values())).faces) == len(sphere.faces)  # the scene itself stays whole
    assert len(simplified.faces) <= 2000
    colours, y = simplified.visual.vertex_colors, simplified.vertices[:, 1]
    clear = np.abs(y) > 0.1
    np.testing.assert_array_equal(colours[clear, 0] == 255, y[clear] > 0)


def test_a_scene_within_the_budget_is_left_alone():
    scene = trimesh.Scene(trimesh.creation.icosphere(subdivisions=2))
    assert decimate_module.decimate(scene, max_triangles=10_000, content="x", cache_dir=None, name="ball") == {}


def test_the_cache_is_reused_and_invalidated_when_the_mesh_changes(tmp_path, monkeypatch):
    calls = []
    simplify = decimate_module._simplify

    def counted(mesh, target):
        calls.append(target)
        return simplify(mesh, target)

    monkeypatch.setattr(decimate_module, "_simplify", counted)
    cache = tmp_path / "out" / ".flythrough"
    _bumpy(tmp_path / "scan.ply", subdivisions=5)
    first = load_scene(tmp_path / "scan.ply", None, max_triangles=3000, cache_dir=cache)
    assert len(calls) == 1
    [stored] = cache.glob("decimated-*.npz")
    again = load_scene(tmp_path / "scan.ply", None, max_triangles=3000, cache_dir=cache)
    assert len(calls) == 1  # read back, not simplified again
    assert again.digest == first.digest
    positions = [p.positions for s in (first, again) for m in s.pyrender.meshes for p in m.primitives]
    np.testing.assert_array_equal(positions[0], positions[1])

    _bumpy(tmp_path / "scan.ply", subdivisions=5, bumps=7.0)  # the scan changed
    load_scene(tmp_path / "scan.ply", None, max_triangles=3000, cache_dir=cache)
    assert len(calls) == 2
    assert [p.name for p in cache.glob("decimated-*.npz")] != [stored.name]  # the stale one is gone
    assert len(list(cache.glob("decimated-*.npz"))) == 1
    load_scene(tmp_path / "scan.ply", None, max_triangles=2000, cache_dir=cache)  # another budget
    assert len(calls) == 3


def test_a_damaged_cache_file_is_recomputed(tmp_path):
    cache = tmp_path / ".flythrough"
    _bumpy(tmp_path / "scan.ply", subdivisions=4)
    load_scene(tmp_path / "scan.ply", None, max_triangles=1000, cache_dir=cache)
    [stored] = cache.glob("decimated-*.npz")
    stored.write_bytes(b"not an npz")
    scene = load_scene(tmp_path / "scan.ply", None, max_triangles=1000, cache_dir=cache)
    assert sum(len(p.indices) for m in scene.pyrender.meshes for p in m.primitives) <= 1000
    assert stored.stat().st_size > 1000


def test_render_draft_decimates_into_the_output_state_folder(tmp_path, capsys):
    _bumpy(tmp_path / "scan.ply", subdivisions=4)  # 5120 triangles
    out = tmp_path / "out"
    args = ["render", str(tmp_path / "scan.ply"), "-o", str(out), "--frames", "0:1", "--size", "64x36"]
    assert main([*args, "--draft", "--max-triangles", "1000"]) == 0
    assert len(list((out / ".flythrough").glob("decimated-*.npz"))) == 1
    assert "decimating scan: 0.0 M -> 0.0 M triangles" in capsys.readouterr().err
    assert main([*args, "--max-triangles", "1000"]) == 2
    assert "--max-triangles 1000: only used with --draft" in capsys.readouterr().err


def test_bad_budget_is_a_scene_error():
    from flythrough.errors import SceneError

    with pytest.raises(SceneError, match="max_triangles=0"):
        load_scene(None, "shapes", max_triangles=0)

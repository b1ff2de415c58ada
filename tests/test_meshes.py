"""Large-mesh loading: our float32 chunked vertex normals against trimesh's, the PLY header peek, progress."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from render_helpers import MESHES, needs_meshes

from flythrough.scene import meshes
from flythrough.scene.meshes import ply_counts, vertex_normals
from flythrough.scene.scene import load_scene


def _bumpy_sphere() -> trimesh.Trimesh:
    sphere = trimesh.creation.icosphere(subdivisions=4)
    rng = np.random.default_rng(3)
    return trimesh.Trimesh(sphere.vertices * rng.uniform(0.8, 1.2, (len(sphere.vertices), 1)), sphere.faces)


def test_vertex_normals_are_trimeshs_angle_weighted_normals(monkeypatch):
    mesh = _bumpy_sphere()
    monkeypatch.setattr(meshes, "_CHUNK", 1000)  # several chunks, one of them partial
    np.testing.assert_allclose(vertex_normals(mesh.vertices, mesh.faces), mesh.vertex_normals, atol=1e-5)


@needs_meshes
def test_vertex_normals_match_trimesh_on_a_real_scan():
    mesh = trimesh.load(MESHES / "bunny.ply", process=False)
    ours, theirs = vertex_normals(mesh.vertices, mesh.faces), mesh.vertex_normals
    # trimesh zeroes the normals of faces below its area tolerance; ours keep a direction there
    kept = np.linalg.norm(theirs, axis=1) > 0.5
    assert kept.mean() > 0.99
    np.testing.assert_allclose(ours[kept], theirs[kept], atol=1e-5)
    np.testing.assert_allclose(np.linalg.norm(ours[np.linalg.norm(ours, axis=1) > 0], axis=1), 1.0, atol=1e-6)


def test_an_unused_vertex_gets_a_zero_normal():
    normals = vertex_normals([[0, 0, 0], [1, 0, 0], [0, 1, 0], [5, 5, 5]], [[0, 1, 2]])
    np.testing.assert_allclose(normals, [[0, 0, 1]] * 3 + [[0, 0, 0]], atol=1e-7)


def test_ply_counts_come_from_the_header(tmp_path):
    mesh = _bumpy_sphere()
    mesh.export(tmp_path / "ball.ply")
    assert ply_counts(tmp_path / "ball.ply") == (len(mesh.vertices), len(mesh.faces))
    trimesh.PointCloud(mesh.vertices).export(tmp_path / "cloud.ply")
    assert ply_counts(tmp_path / "cloud.ply") == (len(mesh.vertices), 0)
    mesh.export(tmp_path / "ball.stl")
    assert ply_counts(tmp_path / "ball.stl") is None


def test_a_large_file_reports_its_triangles_while_loading(tmp_path, monkeypatch):
    from flythrough.scene import load as scene_module

    _bumpy_sphere().export(tmp_path / "scan.ply")
    messages = []
    monkeypatch.setattr(scene_module, "_LARGE_FILE", 0)
    load_scene(tmp_path / "scan.ply", None, report=messages.append)
    assert messages == ["loading scan.ply: 0.0 M triangles ..."]  # 5120 triangles
    monkeypatch.setattr(scene_module, "_LARGE_FILE", 1 << 40)
    load_scene(tmp_path / "scan.ply", None, report=messages.append)
    assert len(messages) == 1  # small files load silently


def test_face_indices_are_kept_as_uint32_not_pyrenders_float32():
    """pyrender's setter keeps indices as float32, where 16 777 217 becomes 16 777 216 (scans past 2**24
    vertices would draw garbage); ours are the faces exactly, as uint32."""
    from flythrough.gl.platform import load_pyrender
    from flythrough.scene.meshes import surface_mesh

    load_pyrender()
    mesh = _bumpy_sphere()
    primitive = surface_mesh(mesh, None).primitives[0]
    assert primitive.indices.dtype == np.uint32
    np.testing.assert_array_equal(primitive.indices, mesh.faces)
    assert int(np.float32(2**24 + 1)) != 2**24 + 1  # what float32 indices would lose


def test_an_indexed_ply_skips_trimeshs_processing_and_a_triangle_soup_is_still_merged(tmp_path):
    from flythrough.scene.load import scene_meshes

    scan = _bumpy_sphere()
    extra = trimesh.Trimesh(np.vstack([scan.vertices, [[9.0, 9.0, 9.0]]]), scan.faces, process=False)
    extra.export(tmp_path / "scan.ply")  # an unused vertex: processing would drop it
    [loaded] = scene_meshes(tmp_path / "scan.ply").geometry.values()
    assert len(loaded.vertices) == len(scan.vertices) + 1
    soup = trimesh.creation.box()
    soup.unmerge_vertices()
    soup.export(tmp_path / "soup.ply")  # three vertices of its own per face
    [loaded] = scene_meshes(tmp_path / "soup.ply").geometry.values()
    assert len(loaded.vertices) == 8  # merged, so shaded smooth as before


def _soup(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """An STL's triangle soup, merged on load as trimesh (and flythrough's loader) merges it."""
    return trimesh.Trimesh(mesh.vertices[mesh.faces].reshape(-1, 3), np.arange(3 * len(mesh.faces)).reshape(-1, 3))


def _noisy_sphere(amplitude: float) -> trimesh.Trimesh:
    """A unit sphere of 20 480 triangles, each vertex moved along its radius by Gaussian noise of ``amplitude``."""
    sphere = trimesh.creation.icosphere(subdivisions=5)
    rng = np.random.default_rng(1)
    return trimesh.Trimesh(sphere.vertices * (1 + amplitude * rng.standard_normal((len(sphere.vertices), 1))),
                           sphere.faces)


@pytest.mark.parametrize(("sections", "per_rim_vertex"), [(6, 3), (16, 2), (20, 2), (48, 2)])
def test_a_cad_cylinder_splits_at_its_rims_and_between_coarse_sides(sections, per_rim_vertex):
    """Each rim vertex becomes one per face group it touches: the cap and the side (the side's own facets too
    when they meet at more than 30 degrees, 360 / 6 = 60), the caps' two centres stay one each."""
    from flythrough.scene.meshes import crease_split, sampled_surface

    cylinder = _soup(trimesh.creation.cylinder(radius=0.5, height=2.0, sections=sections))
    assert not sampled_surface(cylinder.face_adjacency_angles, 30.0)
    source, _ = crease_split(cylinder, 30.0)
    assert len(source) == 2 + 2 * sections * per_rim_vertex


def test_a_cube_soup_splits_each_corner_into_its_three_faces():
    from flythrough.scene.meshes import crease_split

    source, faces = crease_split(_soup(trimesh.creation.box()), 30.0)
    assert len(source) == 8 * 3 and np.bincount(source).tolist() == [3] * 8
    assert len(np.unique(faces)) == 24


def test_a_noisy_sphere_stays_smooth_where_the_old_rule_split_it():
    """0.5 % radial noise on a 20 480-triangle sphere folds 7 % of its edges past 30 degrees (the bunny: 5 %);
    they are the tail of its spread of angles, not creases: no vertex is split, the normals are the smooth ones."""
    from flythrough.scene.meshes import crease_split, sampled_surface

    sphere = _noisy_sphere(0.005)
    angles = np.degrees(sphere.face_adjacency_angles)
    assert (angles > 30).mean() > 0.05 and (angles > 60).sum() > 0
    assert sampled_surface(sphere.face_adjacency_angles, 30.0)
    source, faces = crease_split(sphere, 30.0)
    np.testing.assert_array_equal(source, np.arange(len(sphere.vertices)))
    np.testing.assert_array_equal(faces, sphere.faces)
    primitive = meshes.surface_mesh(sphere, None, crease=30.0).primitives[0]
    np.testing.assert_allclose(primitive.normals, vertex_normals(sphere.vertices, sphere.faces), atol=1e-7)
    # the same sphere as flat shading (crease 0) is split at every one of its edges
    assert len(crease_split(sphere, 0.0)[0]) == 3 * len(sphere.faces)


@needs_meshes
@pytest.mark.parametrize("name", ["bunny.ply", "suzanne.ply", "fuze.obj"])
def test_scans_and_sculpts_are_sampled_surfaces(name):
    from flythrough.scene.load import scene_meshes
    from flythrough.scene.meshes import crease_split, sampled_surface

    for mesh in scene_meshes(MESHES / name).geometry.values():
        assert (mesh.face_adjacency_angles > np.radians(30)).sum() > 0  # the old rule split them
        assert sampled_surface(mesh.face_adjacency_angles, 30.0)
        np.testing.assert_array_equal(crease_split(mesh, 30.0)[0], np.arange(len(mesh.vertices)))

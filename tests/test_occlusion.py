"""Baked ambient occlusion against its analytic values: an open plane is unoccluded, the floor beside a wall
darkens by the disc segment the wall hides, bakes are bit-identical across processes, and the cache is checked."""

from __future__ import annotations

import hashlib
import math
import os
import subprocess
import sys

import numpy as np
import pytest
import trimesh

from flythrough.scene import occlusion
from flythrough.spec.look import Look


def _grid(x: tuple[float, float], z: tuple[float, float], n: int) -> trimesh.Trimesh:
    xs, zs = np.meshgrid(np.linspace(*x, n + 1), np.linspace(*z, n + 1), indexing="ij")
    vertices = np.column_stack([xs.ravel(), np.zeros(xs.size), zs.ravel()])
    index = np.arange(xs.size).reshape(n + 1, n + 1)
    a, b, c, d = index[:-1, :-1], index[1:, :-1], index[1:, 1:], index[:-1, 1:]
    faces = np.concatenate([np.column_stack([a.ravel(), d.ravel(), c.ravel()]),
                            np.column_stack([a.ravel(), c.ravel(), b.ravel()])])
    return trimesh.Trimesh(vertices, faces, process=False)


def _blocked_by_a_wall(d: float, reach: float) -> float:
    """The cosine-weighted share of a floor point's hemisphere that an unbounded wall at distance d hides within
    ``reach``: a ray (x, y, z) meets it when -x >= d / reach, and cosine-weighted directions project to points
    uniform on the unit disc, so the share is the disc's segment beyond a = d / reach over its area."""
    a = d / reach
    return 0.0 if a >= 1 else (math.acos(a) - a * math.sqrt(1 - a * a)) / math.pi


def test_the_rays_are_a_cosine_weighted_hemisphere():
    rays = occlusion.hemisphere()
    assert rays.shape == (occlusion.RAYS, 3)
    assert np.allclose(np.linalg.norm(rays, axis=1), 1.0) and (rays[:, 2] > 0).all()
    # the mean of cos(theta) over a cosine-weighted hemisphere is 2/3; of the disc points' x, 0
    assert abs(rays[:, 2].mean() - 2 / 3) < 0.01 and abs(rays[:, 0].mean()) < 0.02


def test_an_open_plane_far_from_everything_is_unoccluded():
    plane = _grid((-1.0, 1.0), (-1.0, 1.0), 8)
    far = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    far.apply_translation((40.0, 3.0, 0.0))
    both = trimesh.util.concatenate([plane, far])
    points = np.asarray(plane.vertices)
    factor = occlusion.bake(points, np.tile([0.0, 1.0, 0.0], (len(points), 1)), both.vertices, both.faces,
                            distance=2.0, strength=1.0)
    assert factor.dtype == np.float32 and np.all(np.abs(factor - 1.0) <= 0.01)


def test_the_floor_beside_a_wall_darkens_toward_the_crease_as_the_disc_segment_predicts():
    floor = _grid((0.0, 3.0), (-3.0, 3.0), 6)
    wall = _grid((0.0, 3.0), (-3.0, 3.0), 6)
    wall.vertices = wall.vertices[:, [1, 0, 2]]  # the plane x = 0, up to y = 3
    both = trimesh.util.concatenate([floor, wall])
    reach = 1.0
    distances = np.array([0.02, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.2])
    points = np.column_stack([distances, np.zeros_like(distances), np.zeros_like(distances)])
    factor = occlusion.bake(points, np.tile([0.0, 1.0, 0.0], (len(points), 1)), both.vertices, both.faces,
                            distance=reach, strength=1.0)
    expected = np.array([1.0 - _blocked_by_a_wall(d, reach) for d in distances])
    assert np.all(np.diff(factor) >= 0) and factor[0] < factor[-1]  # monotonic toward the crease
    assert np.max(np.abs(factor - expected)) <= 2.5 / occlusion.RAYS, np.c_[distances, factor, expected]
    assert factor[0] < 0.6 and factor[-1] == 1.0  # next to the crease about half the sky is the wall's
    half = occlusion.bake(points, np.tile([0.0, 1.0, 0.0], (len(points), 1)), both.vertices, both.faces,
                          distance=reach, strength=0.5)
    assert np.allclose(half, 1 - 0.5 * (1 - factor), atol=1e-6)  # the strength scales the darkening


def test_refine_splits_long_triangles_and_interpolates_their_attributes():
    positions = np.array([[0.0, 0, 0], [4.0, 0, 0], [0.0, 0, 4.0]])
    colours = np.array([[0, 0, 0, 255], [200, 100, 50, 255], [0, 0, 0, 255]], dtype=np.uint8)
    uv = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    out, faces, extra = occlusion.refine(positions, np.array([[0, 2, 1]]), {"colours": colours, "uv": uv,
                                                                             "none": None}, 1.0)
    edges = np.linalg.norm(out[faces] - np.roll(out[faces], 1, axis=1), axis=2)
    assert edges.max() <= 1.0 and len(faces) > 16 and extra["none"] is None
    assert extra["colours"].dtype == np.uint8 and np.allclose(extra["uv"], out[:, [0, 2]] / 4.0)
    assert np.allclose(extra["colours"][:, 0], np.rint(out[:, 0] / 4.0 * 200), atol=1)


def _scene_with_ao(tmp_path, parts: list, **look: object):
    from flythrough.scene.scene import load_scene

    path = tmp_path / "scene.glb"
    trimesh.Scene(parts).export(path)
    return load_scene(path, None, look=Look(ambient_occlusion="baked", **look))


def _colours(scene) -> np.ndarray:
    return np.concatenate([p.color_0 for n in scene.pyrender.mesh_nodes for p in n.mesh.primitives])


class TestScene:
    @pytest.fixture(autouse=True)
    def _own_cache(self, tmp_path, monkeypatch):
        monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))

    def test_a_lone_plane_keeps_its_colour_and_a_box_on_it_darkens_the_floor_at_its_foot(self, tmp_path):
        plane = _grid((-2.0, 2.0), (-2.0, 2.0), 1)  # two triangles: refined so the contact has vertices
        alone = _colours(_scene_with_ao(tmp_path, [plane], ao_distance=0.5))
        assert len(alone) > 100 and np.allclose(alone[:, :3], alone[0, :3])
        box = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
        box.apply_translation((0.0, 0.5, 0.0))
        scene = _scene_with_ao(tmp_path, [plane, box], ao_distance=0.5)
        floor = next(n for n in scene.pyrender.mesh_nodes if np.ptp(n.mesh.primitives[0].positions[:, 1]) == 0)
        primitive = floor.mesh.primitives[0]
        positions, grey = primitive.positions, primitive.color_0[:, 0] / alone[0, 0]
        gap = np.max(np.abs(positions[:, [0, 2]]), axis=1) - 0.5  # distance outside the box's foot
        middle = (np.abs(gap - 0.25) < 1e-6) & (np.min(np.abs(positions[:, [0, 2]]), axis=1) < 1e-6)
        assert middle.sum() == 4  # a quarter unit out from the middle of each side: the side is its wall
        assert np.allclose(grey[middle], 1 - _blocked_by_a_wall(0.25, 0.5), atol=2.5 / occlusion.RAYS)
        assert np.all(np.abs(grey[gap > 0.5] - 1.0) <= 0.01)  # and not beyond ao_distance

    def test_the_bake_is_bit_identical_across_processes_and_kept_in_the_cache(self, tmp_path, monkeypatch):
        script = ("import hashlib, numpy as np; from flythrough.scene.scene import load_scene; "
                  "from flythrough.spec.look import Look; "
                  "s = load_scene(None, 'gallery', look=Look(ambient_occlusion='baked')); "
                  "print(hashlib.sha256(np.concatenate([p.color_0 for n in s.pyrender.mesh_nodes "
                  "for p in n.mesh.primitives]).tobytes()).hexdigest())")
        env = {**os.environ, "FLYTHROUGH_CACHE_MB": "0"}
        runs = [subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env, check=True,
                               timeout=600).stdout.strip() for _ in range(2)]
        assert runs[0] == runs[1] and len(runs[0]) == 64
        from flythrough.scene.scene import load_scene

        look = Look(ambient_occlusion="baked")
        baked = load_scene(None, "gallery", look=look)  # baked here, then kept
        assert hashlib.sha256(_colours(baked).tobytes()).hexdigest() == runs[0]

        def refuse(*args: object, **kwargs: object) -> None:
            raise AssertionError("baked again")

        monkeypatch.setattr(occlusion, "bake", refuse)
        assert np.array_equal(_colours(load_scene(None, "gallery", look=look)), _colours(baked))

    @pytest.mark.parametrize("tamper", ["shape", "range", "dtype", "garbage"])
    def test_a_bad_cache_entry_is_baked_again(self, tmp_path, tamper):
        from flythrough.output import cache

        plane = _grid((-2.0, 2.0), (-2.0, 2.0), 4)
        box = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
        good = _colours(_scene_with_ao(tmp_path, [plane, box], ao_distance=0.5))
        (entry,) = cache.cache_root().glob("occlusion-*.npz")
        factor = np.load(entry)["factor"]
        bad = {"shape": factor[:-1], "range": factor * 2, "dtype": factor.astype(np.float64)}.get(tamper)
        if bad is None:
            entry.write_bytes(b"not an npz")
        else:
            np.savez(entry, factor=bad)
        assert np.array_equal(_colours(_scene_with_ao(tmp_path, [plane, box], ao_distance=0.5)), good)


@pytest.mark.parametrize(("fields", "words"), [
    ({"ambient_occlusion": "ray"}, "ambient_occlusion"),
    ({"ao_distance": 0}, "ao_distance"),
    ({"ao_strength": 1.5}, "ao_strength"),
])
def test_bad_occlusion_fields_are_refused_by_name(fields, words):
    from pydantic import ValidationError

    with pytest.raises(ValidationError) as error:
        Look.model_validate(fields)
    assert words in str(error.value)

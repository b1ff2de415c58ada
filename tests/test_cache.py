"""The user's cache of scene-only results: what a second run reads back equals what the first built, entries are
read like untrusted files (a tampered or planted one is a miss, rebuilt), the folder keeps to its cap, and
``flythrough cache clear`` empties it."""

from __future__ import annotations

import os

import numpy as np
import pytest
import trimesh
from cli_helpers import run_cli

from flythrough.checks.geometry import cached_geometry, geometry_key, scene_geometry
from flythrough.errors import InputError
from flythrough.output import cache
from flythrough.scene.load import file_content, scene_meshes


@pytest.fixture(autouse=True)
def cache_home(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    monkeypatch.delenv("FLYTHROUGH_CACHE_MB", raising=False)
    return tmp_path / "xdg" / "flythrough"


@pytest.fixture
def mesh_file(tmp_path):
    """A box and a lone triangle in one PLY: a closed component and an open one."""
    wall = trimesh.Trimesh([[3, 0, 0], [4, 0, 0], [3, 1, 0]], [[0, 1, 2]], process=False)
    boxes = trimesh.util.concatenate([trimesh.creation.box(), wall])
    path = tmp_path / "boxes.ply"
    boxes.export(path)
    return path


def _built(path):
    return scene_geometry(scene_meshes(path, process=False))


def _same(a, b):
    for name in ("vertices", "faces", "component", "closed", "points"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert a.names == b.names and a.point_radius == b.point_radius and a.models == b.models
    np.testing.assert_array_equal(a.edge_extent[0], b.edge_extent[0])
    assert a.edge_extent[1] == b.edge_extent[1]


def test_the_cached_geometry_is_the_built_one(mesh_file, cache_home):
    key = geometry_key(file_content(mesh_file), processed=False)
    first = cached_geometry(key, lambda: _built(mesh_file))
    assert len(list(cache_home.glob("geometry-*.npz"))) == 1
    second = cached_geometry(key, lambda: pytest.fail("built again although cached"))
    _same(second, _built(mesh_file))
    _same(first, second)
    assert sorted(second.closed.tolist()) == [False, True]


def test_a_changed_file_has_another_key(mesh_file):
    before = file_content(mesh_file)
    trimesh.creation.icosphere().export(mesh_file)
    assert file_content(mesh_file) != before
    assert file_content("gallery") is None  # built-ins are not cached (cheap to build)


@pytest.mark.parametrize("tamper", ["face out of range", "names short", "nan vertex", "not npz", "pickle",
                                    "compressed", "large face out of range"])
def test_a_tampered_entry_is_a_miss_and_rebuilt(mesh_file, cache_home, tamper):
    key = geometry_key(file_content(mesh_file), processed=False)
    cached_geometry(key, lambda: _built(mesh_file))
    (entry,) = cache_home.glob("geometry-*.npz")
    with np.load(entry) as stored:
        arrays = dict(stored)
    if tamper == "face out of range":
        arrays["faces"] = arrays["faces"] + len(arrays["vertices"])
    elif tamper == "names short":
        arrays["names"] = np.array("[]")
    elif tamper == "nan vertex":
        arrays["vertices"][0, 0] = np.nan
    elif tamper == "large face out of range":
        arrays["large"] = np.array([len(arrays["faces"])])
    if tamper == "not npz":
        entry.write_bytes(b"PK\x03\x04 not really a zip")
    elif tamper == "pickle":
        np.savez(entry, **{**arrays, "names": np.array([object()], dtype=object)})
    elif tamper == "compressed":  # deflated members could expand past the cap: only stored ones are read
        np.savez_compressed(entry, **arrays)
    else:
        np.savez(entry, **arrays)
    rebuilt = []
    got = cached_geometry(key, lambda: rebuilt.append(1) or _built(mesh_file))
    assert rebuilt == [1]
    _same(got, _built(mesh_file))


def test_a_symlinked_entry_is_not_followed(mesh_file, cache_home, tmp_path):
    key = geometry_key(file_content(mesh_file), processed=False)
    cached_geometry(key, lambda: _built(mesh_file))
    (entry,) = cache_home.glob("geometry-*.npz")
    target = tmp_path / "elsewhere.npz"
    entry.rename(target)
    entry.symlink_to(target)
    assert cache.load("geometry", key) is None
    assert target.is_file()  # what the link points at is left alone


def test_the_folder_keeps_to_its_cap_least_recently_used_first(cache_home, monkeypatch):
    monkeypatch.setenv("FLYTHROUGH_CACHE_MB", "3.5")
    block = {"data": np.zeros(2**20 // 8)}  # 1 MB each
    for index, name in enumerate(["a", "b", "c"]):
        cache.store("test", name, block)
        os.utime(cache_home / f"test-{name}.npz", (1000 + index, 1000 + index))
    assert cache.load("test", "a") is not None  # used now: "b" is the least recently used
    cache.store("test", "d", block)
    assert sorted(p.name for p in cache_home.iterdir()) == ["test-a.npz", "test-c.npz", "test-d.npz"]
    assert cache.usage()[1] <= 3.5 * 2**20


def test_a_cap_of_zero_turns_the_cache_off(cache_home, monkeypatch):
    monkeypatch.setenv("FLYTHROUGH_CACHE_MB", "0")
    cache.store("test", "a", {"data": np.ones(3)})
    assert cache.load("test", "a") is None and not cache_home.exists()
    monkeypatch.setenv("FLYTHROUGH_CACHE_MB", "lots")
    with pytest.raises(InputError, match="FLYTHROUGH_CACHE_MB='lots' must be a number of megabytes"):
        cache.cache_limit()


def test_validate_twice_gives_the_same_summary_and_cache_clear_empties_it(mesh_file, tmp_path, cache_home):
    spec = tmp_path / "shot.toml"
    spec.write_text('[scene]\nmesh = "boxes.ply"\n[output]\nframes = 24\n[path]\ntarget = [1.5, 0, 0]\n'
                    "[path.position]\nkeys = [[-3, 1, 4], [1.5, 2, 5], [6, 1, 4]]\n")
    first = run_cli("validate", str(spec), "--json")
    assert first.returncode == 0, first.stderr
    assert len(list(cache_home.glob("geometry-*.npz"))) == 1
    second = run_cli("validate", str(spec), "--json")
    assert second.stdout == first.stdout
    info = run_cli("cache", "info", check=True)
    assert f"{cache_home}: 1 file(s)" in info.stdout
    cleared = run_cli("cache", "clear", check=True)
    assert f"{cache_home}: removed 1 file(s)" in cleared.stdout
    assert not list(cache_home.glob("*.npz"))


def test_the_automatic_orbit_frames_the_same_from_the_cache(mesh_file, cache_home, tmp_path, monkeypatch):
    from flythrough.run import targets
    from flythrough.run.targets import Sampling, load_target

    def orbit_poses():
        return load_target(str(mesh_file), output=tmp_path / "out", sampling=Sampling()).production.camera_to_world

    first = orbit_poses()
    (entry,) = cache_home.glob("framing-*.npz")
    hull = targets.object_points
    monkeypatch.setattr(targets, "object_points", lambda meshes: pytest.fail("framed again although cached"))
    np.testing.assert_array_equal(orbit_poses(), first)
    monkeypatch.setattr(targets, "object_points", hull)
    np.savez(entry, points=np.array([[0.0, 0.0, 0.0], [100.0, 0.0, 0.0]]))  # beyond the scene: not its hull
    np.testing.assert_array_equal(orbit_poses(), first)


def test_the_orbit_distance_is_read_back_only_where_the_framing_ends(mesh_file, cache_home, tmp_path, monkeypatch):
    """The second automatic orbit of a scene takes its distance from the cache (no bisection); a stored distance
    the bisection could not have ended on (one 20 % farther) is a miss, measured again: the same poses."""
    from flythrough.run import targets
    from flythrough.run.targets import Sampling, load_target

    def orbit_poses():
        return load_target(str(mesh_file), output=tmp_path / "out", sampling=Sampling()).production.camera_to_world

    first = orbit_poses()
    (entry,) = cache_home.glob("orbit-*.npz")
    measure = targets.orbit_distance
    monkeypatch.setattr(targets, "orbit_distance", lambda *a, **k: pytest.fail("measured again although cached"))
    np.testing.assert_array_equal(orbit_poses(), first)
    with np.load(entry) as stored:
        distance = float(stored["distance"])
    np.savez(entry, distance=np.float64(distance * 1.2))
    calls = []
    monkeypatch.setattr(targets, "orbit_distance", lambda *a, **k: calls.append(1) or measure(*a, **k))
    np.testing.assert_array_equal(orbit_poses(), first)
    assert calls == [1]

"""Hardening, round two, at the command line: values a user (or a batch system, or a file name) hands flythrough
are data. Names never become code in what it generates; numbers past what the spec and the machine allow are a
clean error naming the field and the number, before any work; derived sizes meet the same limits.
"""

from __future__ import annotations

import ast
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import capture_helpers as C
import numpy as np
import pytest
import tomllib
import trimesh
from cli_helpers import run_cli
from factory import init_spec, spec_dict
from sandbox import clean_error, peak_rss

from flythrough.capture.fit import arc_parameters
from flythrough.capture.read import read_capture
from flythrough.errors import CameraError, InputError, SpecError
from flythrough.export.spec_text import to_toml
from flythrough.run.shards import shard_from_env
from flythrough.spec import parse_spec

#: A name that closes a docstring or a TOML string and runs code, or starts a table, or holds characters TOML
#: forbids raw (DEL, a control character) or escapes wrongly (a character outside the BMP).
HOSTILE = 'a"""+str(__import__("os").system("touch PWNED"))+"""\n[evil]\x7f\x01\U0001f3a5'


# --- 16. code injection through a file name -----------------------------------------------------------------


def test_a_file_name_never_becomes_code_in_a_blender_script(tmp_path):
    spec = init_spec(tmp_path)
    name = HOSTILE.replace("\n", " ") + ".py"
    result = run_cli("poses", spec, "--format", "blender", "-o", tmp_path / name)
    assert result.returncode == 0, result.stderr
    script = tmp_path / name
    module = ast.parse(script.read_text())
    assert ast.get_docstring(module).endswith(f"--python {name}")
    ran = subprocess.run([sys.executable, script.name], cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert "No module named 'bpy'" in ran.stderr  # line one ran as a docstring, the import of bpy came next
    assert not (tmp_path / "PWNED").exists()


def test_a_mesh_name_is_a_string_in_the_spec_init_writes(tmp_path):
    mesh = tmp_path / (HOSTILE + ".ply")
    trimesh.creation.box().export(mesh)
    spec = tmp_path / "shot.toml"
    made = run_cli("init", mesh, "-o", spec)
    assert made.returncode == 0, made.stderr
    data = tomllib.loads(spec.read_text(encoding="utf-8"))
    assert data["scene"]["mesh"] == mesh.name and "evil" not in data
    checked = run_cli("validate", spec)
    assert checked.returncode == 0, checked.stderr


# --- 12. environment values ---------------------------------------------------------------------------------


@pytest.mark.parametrize("env", [
    {"FLYTHROUGH_SHARD": "\u00b2/3"},
    {"FLYTHROUGH_SHARD": "0/" + "1" * 5000},
    {"SLURM_ARRAY_TASK_ID": "\u00b2", "SLURM_ARRAY_TASK_COUNT": "3"},
    {"SLURM_ARRAY_TASK_ID": "0", "SLURM_ARRAY_TASK_COUNT": "9" * 5000},
    {"JOB_COMPLETION_INDEX": "\u00b2"},
    {"JOB_COMPLETION_INDEX": "1" * 4301},
], ids=["superscript shard", "5000-digit shard", "superscript Slurm id", "5000-digit Slurm count",
        "superscript index", "4301-digit index"])
def test_an_environment_value_int_cannot_read_is_a_clean_error(env):
    culprit = next(name for name, value in env.items() if not value.isascii() or len(value) > 1)
    with pytest.raises(InputError, match="--shard" if culprit == "FLYTHROUGH_SHARD" else f"{culprit}="):
        shard_from_env(env, shard_count=3)


def test_a_shard_or_frame_range_of_thousands_of_digits_is_a_clean_error(tmp_path):
    spec = init_spec(tmp_path)
    digits = "1" * 5000
    for args, fragment in [(("--shard", f"0/{digits}"), "--shard"), (("--frames", f"0:{digits}"), "--frames"),
                           (("--shard-from-env", "--shard-count", "3"), "JOB_COMPLETION_INDEX")]:
        result = run_cli("render", spec, *args, env={**os.environ, "JOB_COMPLETION_INDEX": digits})
        clean_error(result, 2, fragment)
        assert not (tmp_path / "renders").exists()


# --- 8. limits bypassed by derived values -------------------------------------------------------------------


@pytest.mark.parametrize("rate", ["0.02", "0.001", "1e-300"])
def test_a_retimed_duration_meets_the_frame_limit(tmp_path, rate):
    spec = init_spec(tmp_path)
    text = spec.read_text().replace("retime = false", f"retime = true\nmax_turn_rate = {rate}")
    spec.write_text(text.replace("duration = 6.0", "duration = 0.2"))
    for command in ("validate", "render"):
        result = run_cli(command, spec, *(["--quiet"] if command == "render" else []))
        clean_error(result, 2, "path.retime", "frames", "more than the 100000 frames")
        assert not (tmp_path / "renders").exists()
    frames = float(result.stderr.split(" frames at ")[0].rsplit("(", 1)[1])
    assert frames > 100_000  # the number it would have been


# --- 9. numbers outside the documented bounds ---------------------------------------------------------------


@pytest.mark.parametrize(("section", "field", "value"), [
    ("path", "seed", -1), ("path", "seed", 2**64), ("path", "radius", 1e300), ("path", "count", 10**9),
    ("camera", "fov", 1e-300), ("camera", "near", 1e-300), ("camera", "far", 1e308),
    ("camera", "aperture", 1e300), ("camera", "f_stop", 1e-300), ("camera", "focus", 1e300),
    ("camera", "clearance", 1e300), ("camera", "sensor_height", 1e-300), ("scene", "point_size_world", 1e300),
])
def test_every_numeric_field_is_bounded_naming_its_path(section, field, value):
    sampler = {"sampler": "sphere", "count": 4, "radius": 5.0, "target": [0.0, 0.5, 0.0]}
    data = spec_dict(sampler) if section == "path" else spec_dict()
    data.setdefault(section, {})[field] = value
    with pytest.raises(SpecError, match=rf"{section}\.{field}: expected"):
        parse_spec(data, source=Path("shot.toml"))


def test_a_keyed_fov_is_bounded_like_the_cameras(tmp_path):
    data = spec_dict()
    data["path"]["fov"] = {"keys": [50.0, 1e-300, 200.0, 40.0]}
    with pytest.raises(SpecError) as raised:
        parse_spec(data, source=Path("shot.toml"))
    assert [p.split(":")[0] for p in raised.value.problems] == ["path.fov.keys[1]", "path.fov.keys[2]"]


def test_keyed_ortho_heights_are_bounded_like_the_cameras(tmp_path):
    """camera.ortho_height lies in [MIN_NEAR, MAX_DISTANCE]; its keys had only to be positive (1e-300 rendered
    blank frames with exit 0)."""
    data = spec_dict(camera={"projection": "orthographic"})
    data["path"]["ortho_height"] = {"kind": "linear", "keys": [2.0, 1e-300, 9e-7, 1e-6]}
    with pytest.raises(SpecError) as raised:
        parse_spec(data, source=Path("shot.toml"))
    assert [p.split(":")[0] for p in raised.value.problems] == ["path.ortho_height.keys[1]",
                                                               "path.ortho_height.keys[2]"]
    spec = tmp_path / "ortho.toml"
    spec.write_text(to_toml(data))
    clean_error(run_cli("validate", spec), 2, "path.ortho_height.keys[1]: expected a positive height in scene units "
                                              "in [1e-06, 4e+12], got 1e-300")
    assert sorted(tmp_path.iterdir()) == [spec]


def test_an_ortho_height_curve_that_overshoots_below_the_bound_is_an_error_naming_its_keys():
    """Positive, yet below the bound its keys have (1.4e-7 between keys of 2e-6): refused like a key."""
    from flythrough.animation.camera import ortho_heights

    data = spec_dict(camera={"projection": "orthographic"}, output={"frames": 40, "fps": 10.0})
    data["path"]["ortho_height"] = {"kind": "catmull-rom", "keys": [1e-4, 2e-6, 2e-6, 1e-4]}
    shot = parse_spec(data, source=Path("shot.toml"))
    with pytest.raises(CameraError, match=r"ortho_height curve gives 1.429e-07; expected a positive height of at least "
                                          r"1e-06: "):
        ortho_heights(shot, np.linspace(0.0, shot.output.duration, 400))


def test_a_sampler_at_the_largest_radius_validates_and_renders(tmp_path):
    spec = tmp_path / "shot.toml"
    spec.write_text(to_toml(spec_dict({"sampler": "sphere", "count": 2, "radius": 4e12, "target": [0.0, 0.5, 0.0]},
                                      output={"width": 32, "height": 24, "fps": 30.0})))
    for command in (("validate", spec), ("render", spec, "-o", tmp_path / "out", "--quiet")):
        result = run_cli(*command)
        assert result.returncode == 0 and "Traceback" not in result.stderr, result.stderr[-2000:]
    assert sorted(p.name for p in (tmp_path / "out").glob("*.png")) == ["frame_000000.png", "frame_000001.png"]


# --- 13. import is bounded and leaks no traceback -----------------------------------------------------------


def _transforms(tmp_path: Path, change=None, *, text=None) -> Path:
    path = C.write_transforms(tmp_path / "transforms.json", C.capture(12))
    data = json.loads(path.read_text())
    if change is not None:
        change(data)
    path.write_text(text(json.dumps(data)) if text is not None else json.dumps(data))
    return path


def _matrix_entry(data):
    data["frames"][3]["transform_matrix"][0][3] = 1e300


IMPORT_CASES = {
    "a 400-digit fl_y": (dict(text=lambda s: s.replace('"fl_y": ', '"fl_y": ' + "9" * 400 + ', "was": ', 1)),
                         "fl_y: expected a positive number"),
    "a 5000-digit fl_y": (dict(text=lambda s: s.replace('"fl_y": ', '"fl_y": ' + "9" * 5000 + ', "was": ', 1)),
                          "fl_y: expected a positive number"),
    "a 400-digit matrix entry": (dict(text=lambda s: s.replace("[[", "[[" + "7" * 400 + ", ", 1)),
                                 "frames[0].transform_matrix: expected 16 finite numbers"),
    "100 000 nested arrays": (dict(text=lambda s: '{"frames": ' + "[" * 100_000 + "]" * 100_000 + "}"),
                              "nested too deeply"),
    "a translation of 1e300": (dict(change=_matrix_entry), "frames[3].transform_matrix: the camera position"),
    "60 000 cameras": (dict(change=lambda d: d.update(frames=d["frames"] * 5000)), "60000 cameras; import reads at "
                                                                                   "most 50000"),
}


@pytest.mark.parametrize("case", list(IMPORT_CASES))
def test_a_hostile_capture_is_an_error_naming_the_file_and_field(tmp_path, case):
    options, fragment = IMPORT_CASES[case]
    path = _transforms(tmp_path, **options)
    with pytest.raises(InputError, match=re.escape(fragment)) as raised:
        read_capture(path)
    assert str(path) in str(raised.value)


def test_a_colmap_file_of_millions_of_lines_is_refused_by_its_camera_count_in_bounded_memory(tmp_path):
    folder = C.write_colmap(tmp_path / "colmap", C.capture(12)).parent
    line = (folder / "images.txt").read_text().splitlines()[3]
    with open(folder / "images.txt", "w") as handle:
        handle.writelines(f"{line}\n{'1.5 2.5 -1 ' * 20}\n" for _ in range(1_000_000))  # 10^6 images, 2-D points
    result, peak = peak_rss("import", folder, "-o", tmp_path / "shot.toml", "--builtin", "shapes", "--keys", "6")
    clean_error(result, 2, "images.txt", "50001 cameras; import reads at most 50000")
    assert peak < 400 * 2**20, peak
    assert not (tmp_path / "shot.toml").exists()


def test_a_colmap_file_without_its_blank_point_lines_keeps_every_image(tmp_path):
    folder = C.write_colmap(tmp_path / "colmap", C.capture(12)).parent
    images = folder / "images.txt"
    images.write_text("\n".join(line for line in images.read_text().splitlines() if line.strip()) + "\n")
    capture = read_capture(folder)
    assert len(capture) == 12
    np.testing.assert_allclose(capture.camera_to_world, C.capture(12), atol=1e-9)
    assert any("POINTS2D" in warning for warning in capture.warnings)


def test_the_arc_parameter_of_a_long_capture_ends_at_exactly_one():
    points = np.random.default_rng(3).normal(size=(1_000_000, 3))
    u = arc_parameters(points, closed=False)
    assert u[-1] == 1.0 and (np.diff(u) >= 0).all()


# --- 3. data loss across shards -----------------------------------------------------------------------------


def _small_spec(tmp_path: Path) -> Path:
    spec = init_spec(tmp_path)
    text = spec.read_text().replace("width = 1280", "width = 32").replace("height = 720", "height = 24")
    spec.write_text(text.replace("duration = 6.0", "frames = 6"))
    return spec


def test_shards_with_overwrite_keep_each_others_dataset_and_the_last_lists_every_frame(tmp_path):
    spec, out = _small_spec(tmp_path), tmp_path / "out"
    passes = ["--dataset", "nerfstudio", "--depth", "--normals", "--masks"]
    for shard in ("0/2", "1/2", "0/2"):  # the third: a shard rerun with --overwrite after the other finished
        result = run_cli("render", spec, "-o", out, "--quiet", "--overwrite", "--shard", shard, *passes)
        assert result.returncode == 0, result.stderr[-2000:]
    for folder in ("depths", "normals", "masks"):
        assert sorted(p.stem for p in (out / folder).glob("frame_*.*")) == [f"frame_{i:06d}" for i in range(6)]
    listed = json.loads((out / "transforms.json").read_text())["frames"]
    assert sorted(frame["file_path"] for frame in listed) == [f"frame_{i:06d}.png" for i in range(6)]


def test_a_pass_file_replaced_by_a_symlink_is_not_listed(tmp_path):
    spec, out = _small_spec(tmp_path), tmp_path / "out"
    assert run_cli("render", spec, "-o", out, "--quiet", "--dataset", "nerfstudio", "--depth").returncode == 0
    depth = next((out / "depths").glob("frame_000002.*"))  # .npy (metres) or .png (millimetres)
    outside_file = tmp_path / f"elsewhere{depth.suffix}"
    depth.rename(outside_file)
    depth.symlink_to(outside_file)
    result = run_cli("render", spec, "-o", out, "--quiet", "--frames", "0:2", "--dataset", "nerfstudio", "--depth")
    assert result.returncode == 0, result.stderr[-2000:]
    listed = json.loads((out / "transforms.json").read_text())["frames"]
    assert "frame_000002.png" not in [frame["file_path"] for frame in listed] and len(listed) == 5
    assert depth.is_symlink()  # left alone: not this run's frame to remake


# --- 18. a stop a library swallows --------------------------------------------------------------------------


def _swallowing(load, then=None):
    """trimesh.load as trimesh behaves when a SIGTERM lands in one of its ``except BaseException`` blocks: the
    stop's exception is swallowed and the load goes on (or fails later, on what the stop cut short)."""

    def swallowing(*args, **kwargs):
        import contextlib
        import signal

        with contextlib.suppress(BaseException):  # trimesh's own pattern, the case under test
            signal.raise_signal(signal.SIGTERM)
        if then is not None:
            raise then
        return load(*args, **kwargs)

    return swallowing


@pytest.mark.parametrize(("command", "then"), [
    ("validate", None), ("render", None), ("validate", AttributeError("module 'scipy' has no attribute 'spatial'")),
], ids=["validate runs on", "render runs on", "an unrelated error later"])
def test_a_stop_a_library_swallows_still_stops_the_command(tmp_path, monkeypatch, capsys, command, then):
    import flythrough.scene.load as load
    from flythrough.cli import main

    trimesh.creation.box().export(tmp_path / "box.ply")
    spec = tmp_path / "shot.toml"
    spec.write_text(to_toml(spec_dict(scene={"mesh": "box.ply"}, output={"frames": 3, "fps": 30.0})))
    monkeypatch.setattr(load.trimesh, "load", _swallowing(trimesh.load, then))
    arguments = ["render", str(spec), "-o", str(tmp_path / "out"), "--size", "32x18"] if command == "render" else [
        "validate", str(spec)]
    assert main(arguments) == 143
    assert f"flythrough {command}: interrupted (SIGTERM)" in capsys.readouterr().err
    assert not list((tmp_path / "out").glob("*.png")) if command == "render" else True


@pytest.mark.parametrize(("args", "message"), [
    (["--scale", "1e308"], "--scale 1e+308 makes frames of 1280x720 more than 16384 pixels a side"),
    (["--scale", "13"], "--scale 13 makes frames of 1280x720 more than 16384 pixels a side"),
    (["--size", "32x18", "--dataset", "nerfstudio", "--points", "300000000"],
     "--points 300000000: a set takes 1 to 5,000,000 seed points"),
], ids=["scale 1e308", "scale 13", "300 million seed points"])
def test_a_render_option_past_its_bound_is_refused_before_any_frame(tmp_path, args, message):
    result = run_cli("render", "shapes", "-o", tmp_path / "out", "--frames", "0:1", *args)
    clean_error(result, 2, message)
    assert not (tmp_path / "out").exists()


def test_one_far_key_does_not_make_a_target_five_units_away_coincide():
    from flythrough.animation.camera import shot_poses
    from flythrough.errors import CameraError

    def poses(first):
        path = {"target": [0.0, 0.0, 0.0], "position": {"kind": "linear", "keys": [first, [5.0, 1.0, 0.0],
                                                                                   [9.9e11, 1.0, 0.0]]}}
        return shot_poses(parse_spec(spec_dict(path, output={"frames": 10, "fps": 10.0}), source=Path("s.toml")))

    start = poses([0.0, 1.0, 5.0]).position[0]
    np.testing.assert_allclose(start, [0.0, 1.0, 5.0])
    with pytest.raises(CameraError, match="the target point coincides with the camera position"):
        poses([1e-12, 0.0, 0.0])  # a real coincidence (a picometre away) is still one


def test_a_stop_is_forgotten_when_its_command_ends(tmp_path, monkeypatch, capsys):
    """A process that goes on after a stopped command (a test run, a notebook) loads scenes afresh."""
    import flythrough.scene.load as load
    from flythrough.cli import main

    trimesh.creation.box().export(tmp_path / "box.ply")
    spec = tmp_path / "shot.toml"
    spec.write_text(to_toml(spec_dict(scene={"mesh": "box.ply"}, output={"frames": 3, "fps": 30.0})))
    real = trimesh.load
    monkeypatch.setattr(load.trimesh, "load", _swallowing(real))
    assert main(["validate", str(spec)]) == 143
    monkeypatch.setattr(load.trimesh, "load", real)
    assert main(["validate", str(spec)]) == 0
    assert len(load.scene_meshes(tmp_path / "box.ply").geometry) == 1


@pytest.mark.parametrize("command", ["render", "validate", "poses", "preview --timing"])
def test_a_fisheye_whose_distortion_asks_for_giant_cube_faces_is_refused_by_every_command(tmp_path, command):
    """A derived size: the cube faces a distorted fisheye is rendered through grow with the distortion's slope
    (k4 = 1e6 asked for faces of 1.4e10 pixels: an int32 OverflowError traceback in render, "valid" from
    validate). Every command that goes through the production (the path-only preview does not) refuses it by
    the same check, before the scene is read or anything is written."""
    spec = tmp_path / "fish.toml"
    spec.write_text(to_toml(spec_dict(camera={"projection": "fisheye", "distortion": [0.0, 0.0, 0.0, 1e6]},
                                      output={"frames": 2, "fps": 10.0, "width": 64, "height": 64})))
    name = {"render": "out", "poses": "out.json", "preview --timing": "out.png"}.get(command)
    output = ("-o", tmp_path / name) if name else ()
    result = run_cli(*command.split(), spec, *output, *(("--quiet",) if command == "render" else ()))
    clean_error(result, 2, "camera.distortion", "cube faces of 1.359e+10 pixels a side, more than 16384")
    assert sorted(tmp_path.iterdir()) == [spec]


@pytest.mark.parametrize("value", ["1e308", "inf", "nan", "-1"])
def test_a_cache_size_past_any_disk_is_a_clean_error(monkeypatch, value):
    from flythrough.output.cache import cache_limit

    monkeypatch.setenv("FLYTHROUGH_CACHE_MB", value)
    with pytest.raises(InputError, match=r"FLYTHROUGH_CACHE_MB=.* must be a number of megabytes from 0 to 1073741824"):
        cache_limit()

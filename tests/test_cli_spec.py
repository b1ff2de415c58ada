"""The spec commands end to end: validate, poses, init, import. Exit codes through a subprocess (the real
console entry point); file contents through ``main()`` in this process, to keep the suite fast."""

from __future__ import annotations

import csv
import json
import re
from pathlib import Path

import numpy as np
import pytest
import tomllib
from cli_helpers import run_cli
from factory import write_spec

from flythrough.cli import main

MESHES = Path(__file__).resolve().parents[2] / "shared" / "data" / "meshes"

SPEC = """
[scene]
builtin = "shapes"
[output]
width = 320
height = 180
fps = 10
duration = 2.0
[path]
timing = "ease-in-out"
[path.position]
keys = [[0, 1.6, 8], [4, 1.6, 4], [6, 2.5, -2]]
[path.look_at]
keys = [[0, 1, 0], [2, 1, 0], [4, 1.5, -4]]
"""


def run(*args: object) -> int:
    """The command in this process; returns its exit status."""
    return main([str(a) for a in args])


@pytest.fixture
def spec(tmp_path: Path) -> Path:
    return write_spec(tmp_path, SPEC)


def test_validate_prints_a_summary_and_exits_0(spec: Path):
    result = run_cli("validate", spec)
    assert result.returncode == 0, result.stderr
    assert "valid" in result.stdout and "position 3, look_at 3" in result.stdout
    assert "20 frames" in result.stdout and "2 s at 10 fps" in result.stdout
    assert "speed      0 .. " in result.stdout  # ease-in-out starts at rest


def test_validate_reports_every_problem_and_exits_2(spec: Path):
    spec.write_text(SPEC.replace("fps = 10", "fps = -10").replace("[6, 2.5, -2]", "[6, 2.5]"))
    result = run_cli("validate", spec)
    assert result.returncode == 2
    assert "2 problem(s)" in result.stderr and "output.fps" in result.stderr
    assert "path.position.keys[2]: expected 3 finite numbers" in result.stderr
    assert "Traceback" not in result.stderr


def test_validate_camera_error_exits_2(spec: Path):
    # the look-at path crosses the camera's at 1 s (frame 10 of 21), between keys
    crossing = (SPEC.replace("[[0, 1.6, 8], [4, 1.6, 4], [6, 2.5, -2]]", "[[0, 1, 0], [2, 1, 0]]")
                .replace("[[0, 1, 0], [2, 1, 0], [4, 1.5, -4]]", "[[2, 1, 0], [0, 1, 0]]")
                .replace('timing = "ease-in-out"', 'timing = "constant"').replace("fps = 10", "fps = 10.5"))
    spec.write_text(crossing.replace("[path.position]", '[path.position]\nkind = "linear"')
                    .replace("[path.look_at]", '[path.look_at]\nkind = "linear"'))
    result = run_cli("validate", spec)
    assert result.returncode == 2 and "at 1.000 s the look-at point coincides with the camera position" in result.stderr


def test_validate_missing_file_exits_2(tmp_path: Path):
    assert run_cli("validate", tmp_path / "absent.toml").returncode == 2


def test_poses_json_csv_and_nerfstudio(spec: Path, tmp_path: Path):
    assert run("poses", spec, "-o", tmp_path / "p.json") == 0
    table = json.loads((tmp_path / "p.json").read_text())
    assert (table["width"], table["height"], table["fps"], len(table["frames"])) == (320, 180, 10.0, 20)
    np.testing.assert_allclose(table["frames"][0]["position"], [0, 1.6, 8], atol=1e-12)
    np.testing.assert_allclose(table["frames"][-1]["look_at"], [4, 1.5, -4], atol=1e-9)
    assert run("poses", spec, "-o", tmp_path / "p.csv") == 0
    rows = list(csv.DictReader((tmp_path / "p.csv").open()))
    assert len(rows) == 20 and float(rows[-1]["x"]) == pytest.approx(6.0)
    out = tmp_path / "camera_path.json"
    assert run("poses", spec, "-o", out, "--format", "nerfstudio") == 0
    assert json.loads(out.read_text())["render_width"] == 320
    again = run_cli("poses", spec, "-o", out, "--format", "nerfstudio")
    assert again.returncode == 2 and "--overwrite" in again.stderr
    assert run("poses", spec, "-o", out, "--format", "nerfstudio", "--overwrite") == 0


@pytest.mark.parametrize("name", ["poses.txt", "poses"])
def test_poses_refuse_a_name_that_asks_for_no_format(spec: Path, tmp_path: Path, capsys, name):
    assert run("poses", spec, "-o", tmp_path / name) == 2
    assert "cannot tell the format from" in capsys.readouterr().err
    assert not (tmp_path / name).exists()
    assert run("poses", spec, "-o", tmp_path / name, "--format", "csv") == 0  # the format given: any name
    assert (tmp_path / name).read_text().startswith("index,time,")


def test_import_writes_a_spec_reproducing_the_cameras(spec: Path, tmp_path: Path):
    exported = tmp_path / "camera_path.json"
    assert run("poses", spec, "-o", exported, "--format", "nerfstudio") == 0
    imported = tmp_path / "imported.toml"
    assert run("import", exported, "-o", imported, "--builtin", "shapes") == 0
    text = imported.read_text()
    assert "objects = []" not in text and "seed =" not in text and "lens_samples" not in text  # defaults left out
    assert run("validate", imported) == 0
    assert run("poses", imported, "-o", tmp_path / "again.json") == 0
    assert run("poses", spec, "-o", tmp_path / "first.json") == 0
    first = json.loads((tmp_path / "first.json").read_text())["frames"]
    again = json.loads((tmp_path / "again.json").read_text())["frames"]
    np.testing.assert_allclose([f["camera_to_world"] for f in again], [f["camera_to_world"] for f in first],
                               atol=1e-9)


def test_import_rejects_a_broken_camera_path(tmp_path: Path):
    broken = tmp_path / "camera_path.json"
    broken.write_text("{not json")
    result = run_cli("import", broken, "-o", tmp_path / "s.toml", "--builtin", "shapes")
    assert result.returncode == 2 and "not valid JSON" in result.stderr


def test_init_builtin_writes_a_valid_commented_orbit(tmp_path: Path):
    out = tmp_path / "orbit.toml"
    assert run("init", "shapes", "-o", out) == 0
    text = out.read_text()
    assert text.startswith("# flythrough shot") and "# Vertical field of view" in text
    data = tomllib.loads(text)
    assert data["path"]["closed"] is True and len(data["path"]["position"]["keys"]) == 8
    assert (data["output"]["duration"], data["output"]["fps"]) == (6.0, 30.0)
    assert data["look"] == {"shadows": True}  # the starter look: shadows on, the rest plain
    assert "soft shadows: about 1.5x the time of a plain frame" in text  # their measured cost, in the header
    assert run("validate", out) == 0


def test_init_writes_only_what_matters_rounded_and_commented(tmp_path: Path):
    out = tmp_path / "orbit.toml"
    assert run("init", "shapes", "-o", out) == 0
    text = out.read_text()
    data = tomllib.loads(text)
    for absent in ("objects", "seed", "hemisphere", "follow_rotation", "lens_samples", "shutter", "point_size"):
        assert f"{absent} =" not in text  # at their defaults, and not what an orbit is about
    lines = text.splitlines()
    for i, line in enumerate(lines):  # every field has its comment above (height shares width's)
        if " = " in line and not line.startswith(("#", " ")) and not line.startswith("height"):
            assert lines[i - 1].startswith("#"), line
    numbers = re.findall(r"-?\d+\.\d+(?:e-?\d+)?", text)
    assert numbers and all(len(n.split(".")[1]) <= 6 and "e" not in n for n in numbers)  # 1e-6 of a ~16 m scene
    keys = np.array(data["path"]["position"]["keys"])
    radius = np.linalg.norm(keys[:, [0, 2]], axis=1)
    np.testing.assert_allclose(radius, radius[0], atol=2e-6)  # still the orbit, to the precision written
    assert len({len(line) for line in lines if line.startswith("    [")}) == 1  # one key a line, aligned


@pytest.mark.skipif(not MESHES.is_dir(), reason=f"mesh folder {MESHES} is absent")
def test_init_mesh_orbits_its_bounding_box(tmp_path: Path):
    out = tmp_path / "specs" / "bunny.toml"
    assert run("init", MESHES / "bunny.ply", "-o", out) == 0
    data = tomllib.loads(out.read_text())
    assert (out.parent / data["scene"]["mesh"]).resolve() == (MESHES / "bunny.ply").resolve()
    assert run("validate", out) == 0


def test_init_unknown_mesh_exits_2(tmp_path: Path):
    result = run_cli("init", tmp_path / "nothing.glb", "-o", tmp_path / "s.toml")
    assert result.returncode == 2 and "neither a file nor a built-in scene" in result.stderr

"""The spec file: valid files load with their defaults, broken ones report every problem with its field path."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest
from factory import write_spec

from flythrough.errors import SpecError
from flythrough.spec import load_spec, parse_spec

VALID = """
[scene]
mesh = "models/house.ply"
background = [0.1, 0.2, 0.3]
[output]
fps = 24
duration = 5.0
dir = "../renders/house"
[path]
timing = "ease-in-out"
[path.position]
kind = "catmull-rom"
alpha = 0.5
keys = [[0, 1.6, 8], [4, 1.6, 4], [6, 2.5, -2]]
[path.look_at]
keys = [[0, 1, 0], [2, 1, 0], [4, 1.5, -4]]
"""


@pytest.fixture
def folder(tmp_path: Path) -> Path:
    (tmp_path / "models").mkdir()
    (tmp_path / "models" / "house.ply").write_text("ply\n")
    return tmp_path


def write(folder: Path, text: str, name: str = "shot.toml") -> Path:
    return write_spec(folder, textwrap.dedent(text), name=name)


def problems(folder: Path, text: str) -> list[str]:
    with pytest.raises(SpecError) as caught:
        load_spec(write(folder, text))
    assert str(folder / "shot.toml") in str(caught.value)
    return caught.value.problems


def test_valid_spec_loads_with_resolved_paths_and_defaults(folder: Path):
    shot = load_spec(write(folder, VALID))
    assert shot.source == folder / "shot.toml"
    assert shot.scene.mesh == folder / "models" / "house.ply"
    assert shot.scene.background == (0.1, 0.2, 0.3)
    assert (shot.scene.ambient, shot.scene.lights, shot.scene.up) == (0.3, True, (0.0, 1.0, 0.0))
    assert shot.scene.builtin is None
    assert (shot.output.width, shot.output.height, shot.output.fps) == (1280, 720, 24.0)
    assert (shot.output.frames, shot.output.duration) == (120, 5.0)
    assert shot.output.dir == folder.parent / "renders" / "house"
    assert shot.output.pattern == "frame_{index:06d}.png"
    assert (shot.camera.fov, shot.camera.near, shot.camera.far) == (50.0, None, None)
    assert shot.path.position.options == {"alpha": 0.5}
    assert shot.path.view == "look_at"
    with pytest.raises(ValueError, match="frozen"):
        shot.output.fps = 30


def test_frames_give_the_duration_and_key_times_default_it(folder: Path):
    shot = load_spec(write(folder, VALID.replace("duration = 5.0", "frames = 48")))
    assert (shot.output.frames, shot.output.duration) == (48, 2.0)
    timed = VALID.replace("duration = 5.0\n", "").replace("alpha = 0.5", "times = [0, 2, 7.5]")
    shot = load_spec(write(folder, timed))
    assert (shot.output.duration, shot.output.frames) == (7.5, 180)
    assert load_spec(write(folder, VALID.replace("dir = ", "#"))).output.dir == folder / "renders" / "shot"


def test_z_up_scene_and_builtin(folder: Path):
    text = VALID.replace('mesh = "models/house.ply"', 'builtin = "gallery"\nup = [0, 0, 2]')
    shot = load_spec(write(folder, text))
    assert shot.scene.builtin == "gallery" and shot.scene.up == (0.0, 0.0, 1.0)


# Each broken spec with the message it must produce (a substring of one problem).
BROKEN = {
    "unknown field": (VALID.replace("fps = 24", "fsp = 24"),
                      "output.fsp: unknown field (did you mean 'fps'? expected one of: width, height, fps"),
    "unknown section": (VALID + "\n[camrea]\nfov = 40\n", "camrea: unknown field (did you mean 'camera'?"),
    "unknown family option": (VALID.replace("alpha = 0.5", "alhpa = 0.5"),
                              "path.position.alhpa: unknown field or catmull-rom option (did you mean 'alpha'?"),
    "wrong type": (VALID.replace("fps = 24", 'fps = "24"'), "output.fps: expected a valid number, got '24'"),
    "float for int": (VALID.replace("[output]", "[output]\nwidth = 12.5"),
                        "output.width: expected a valid integer, got 12.5"),
    "wrong vector length": (VALID.replace("[6, 2.5, -2]", "[6, 2.5]"),
                            "path.position.keys[2]: expected 3 finite numbers [x, y, z], got [6, 2.5]"),
    "colour out of range": (VALID.replace("[0.1, 0.2, 0.3]", "[0.1, 2, 0.3]"),
                            "scene.background: expected colour components in [0, 1], got [0.1, 2.0, 0.3]"),
    "too few keys for the family": (VALID.replace('kind = "catmull-rom"\nalpha = 0.5', 'kind = "bezier"'),
                                    "path.position.keys: bezier: needs 3k + 1 points (4, 7, 10, ...)"),
    "unknown kind": (VALID.replace('kind = "catmull-rom"', 'kind = "catmullrom"'),
                     "path.position.kind: unknown curve kind 'catmullrom' (did you mean 'catmull-rom'?)"),
    "non-monotone timing keys": (VALID.replace('"ease-in-out"', "[[0, 0], [0.6, 0.5], [0.4, 0.8], [1, 1]]"),
                                 "path.timing: motion curve 'keys': key 2 has time 0.4, not after key 1 at 0.6"),
    "unknown easing": (VALID.replace("ease-in-out", "ease-in-oot"),
                       "path.timing: unknown motion curve 'ease-in-oot' (did you mean 'ease-in-out'?)"),
    "non-monotone key times": (VALID.replace("alpha = 0.5", "times = [0, 3, 2]"),
                               "path.position.times: expected strictly increasing key times; times[2] = 2.0"),
    "negative fps": (VALID.replace("fps = 24", "fps = -24"), "output.fps: expected a number greater than 0, got -24"),
    "missing mesh file": (VALID.replace("models/house.ply", "models/barn.glb"), "scene.mesh: mesh file not found: "),
    "no scene": (VALID.replace('mesh = "models/house.ply"', ""), "scene: give exactly one of mesh (a file) or builtin"),
    "unknown builtin": (VALID.replace('mesh = "models/house.ply"', 'builtin = "galery"'),
                        "scene.builtin: unknown built-in scene 'galery' (did you mean 'gallery'?)"),
    "duration and frames": (VALID.replace("duration = 5.0", "duration = 5.0\nframes = 10"),
                            "output: give duration (seconds) or frames (a count), not both"),
    "no duration": (VALID.replace("duration = 5.0", ""), "output.duration: give output.duration (seconds), "),
    "equal consecutive keys": (VALID.replace("[4, 1.6, 4]", "[0, 1.6, 8]"),
                               "path.position.keys[1]: keys[0] and keys[1] are equal ([0.0, 1.6, 8.0])"),
    "look-at key count": (VALID.replace("[2, 1, 0], ", ""),
                          "path.look_at.keys: expected 1 key (held) or 3 (one per position key) with sync = 'keys'"),
    "look-at key on the camera": (VALID.replace("[2, 1, 0], ", "[4, 1.6, 4], "),
                                  "path.look_at.keys[1]: equals position key 1 [4.0, 1.6, 4.0]: the camera would "
                                  "look at itself there"),
    "two views": (VALID.replace("[path]", "[path]\ntarget = [0, 0, 0]"),
                  "path.target: give one view: look_at keys, target, orientation keys or look = 'ahead'"),
    "fov out of range": (VALID + "\n[camera]\nfov = 190\n", "camera.fov: expected a number less than 180, got 190"),
    "far before near": (VALID + "\n[camera]\nnear = 2.0\nfar = 1.0\n", "camera: expected far > near"),
    "bad pattern": (VALID.replace("[output]", '[output]\npattern = "frame.png"'),
                    "output.pattern: expected a frame pattern that uses {index}"),
    "times with closed path": (VALID.replace("[path]", "[path]\nclosed = true").replace("alpha = 0.5", "times = [0]"),
                               "path.position.times: expected 4 times, one per key (a closed path also gives"),
    "sync needs interpolation": (VALID.replace('kind = "catmull-rom"\nalpha = 0.5', 'kind = "bspline"'),
                                 "path.position.kind: 'bspline' does not pass through its keys, so look_at cannot"),
    "not toml": ("[scene\nmesh = 1", "not valid TOML"),
}


@pytest.mark.parametrize("name", list(BROKEN))
def test_broken_spec_names_field_and_expectation(folder: Path, name: str):
    text, expected = BROKEN[name]
    found = problems(folder, text)
    assert any(expected in problem for problem in found), f"{expected!r} not in {found}"


def test_all_problems_are_reported_at_once(folder: Path):
    text = (VALID.replace("fps = 24", "fps = -1").replace("[6, 2.5, -2]", "[6, 2.5]")
            .replace("background", "backgrund").replace("ease-in-out", "wobble"))
    found = problems(folder, text)
    assert len(found) == 4
    assert [p.split(":")[0] for p in found] == ["scene.backgrund", "output.fps", "path.timing", "path.position.keys[2]"]


def test_missing_spec_file(tmp_path: Path):
    with pytest.raises(SpecError, match="file not found"):
        load_spec(tmp_path / "absent.toml")


def test_parse_spec_rejects_a_source_field(tmp_path: Path):
    with pytest.raises(SpecError, match="source: unknown field"):
        parse_spec({"source": "x", "scene": {"builtin": "gallery"}}, source=tmp_path / "s.toml")

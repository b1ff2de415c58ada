"""The composition matrix: every spec feature through every consumer reachable from the pipeline's Production.

Rows (spec features): a static path, a viewpoint sampler, a camera that follows an object, a target object, a
moving object, a hold, a shutter (motion blur), an aperture (depth of field), orientation keys. Columns
(consumers): the scene checks (``validate --json`` and the production's check), ``poses`` JSON, ``poses`` CSV and
the colour render (32x24, two frames). Every cell asserts what the feature means for that consumer; the
combinations refused by design (a sampler with a shutter, moving objects, focus or orientation keys, look; a
camera through a moving object under ``collisions = "error"``) are pinned with their messages in every consumer.
Shots are tiny (12 frames of the built-in 'shapes' scene; the moving object is an added magenta box).
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import factory
import numpy as np
import pytest
import trimesh
from PIL import Image
from render_helpers import needs_gl

from flythrough.animation.turning import paced
from flythrough.cli import main
from flythrough.run.pipeline import produce
from flythrough.spec import load_spec

FRAMES, DURATION = 12, 1.1  # 12 frames 0.1 s apart
OUTPUT = {"duration": DURATION, "fps": FRAMES / DURATION, "width": 32, "height": 24}
VIEW = {"target": [0.0, 0.5, 0.0]}
PATH = {"position": {"kind": "linear", "keys": [[0.0, 1.6, 6.0], [3.0, 1.8, 4.0]]}, **VIEW}
#: The moving object: a magenta unit box (box.ply, centred on its origin) driving 2.2 units along +z at x = -2.6,
#: beside the scene's red cube (0.1 apart at the start) and standing on the ground; it passes through nothing.
BOX_COLOUR = (220, 40, 220)
CUBE = {"name": "cube", "mesh": "box.ply",
        "position": {"kind": "linear", "keys": [[-2.6, 0.5, 0.0], [-2.6, 0.5, 2.2]]}}
CUBE_SPEED = 2.2 / DURATION
#: Where the following camera rides in the cube's frame: 0.8 over its top, nearer the cube than anything else.
OVER_THE_CUBE = [0.0, 1.3, 0.3]
HELD = {"kind": "linear", "keys": [[0.0, 1.6, 6.0], [2.0, 1.6, 5.0], [2.0, 1.6, 5.0], [3.0, 1.8, 4.0]],
        "times": [0.0, 0.3, 0.7, DURATION]}

FEATURES = {
    "static path": {"path": PATH},
    "sampler": {"path": {"sampler": "sphere", "count": FRAMES, "radius": 4.0, **VIEW},
                "output": {"fps": OUTPUT["fps"], "width": 32, "height": 24}},
    "follow": {"path": {"follow": "cube", "follow_rotation": False, "target": "object:cube",
                        "position": {"keys": [OVER_THE_CUBE]}}, "objects": [CUBE]},
    "target object": {"path": {**PATH, "target": "object:cube"}, "objects": [CUBE]},
    "moving object": {"path": PATH, "objects": [CUBE]},
    "hold": {"path": {**PATH, "position": HELD}},
    "shutter": {"path": PATH, "camera": {"shutter": 0.5, "motion_samples": 2}},
    "aperture": {"path": PATH, "camera": {"aperture": 0.05, "lens_samples": 2, "focus": "look_at"}},
    "orientation keys": {"path": {"position": PATH["position"], "orientation": {"keys": [[0.0, -10.0, 0.0]]}}},
}


def _box(folder: Path) -> None:
    """box.ply in the folder: the moving object's mesh."""
    box = trimesh.creation.box((1.0, 1.0, 1.0))
    box.visual.vertex_colors = np.array([*BOX_COLOUR, 255], dtype=np.uint8)
    box.export(folder / "box.ply")


def _spec(folder: Path, feature: str) -> Path:
    sections = dict(FEATURES[feature])
    path = sections.pop("path")
    _box(folder)
    return factory.write_spec(folder, factory.spec_dict(path, **{"output": OUTPUT, **sections}))


@pytest.fixture(params=list(FEATURES))
def feature(request) -> str:
    return request.param


# --- the scene checks -----------------------------------------------------------------------------------------

def test_checks(feature: str, tmp_path: Path, capsys):
    spec = _spec(tmp_path, feature)
    assert main(["validate", str(spec), "--json"]) == 0, capsys.readouterr().err
    summary = json.loads(capsys.readouterr().out)
    assert summary["errors"] == [] and summary.get("collisions", []) == []
    production = produce(paced(load_spec(spec)))
    check, poses = production.check, production.poses
    np.testing.assert_array_equal(production.clearance, check.frame_clearance)
    if feature == "sampler":
        assert summary["views"] == FRAMES and summary["distance"]["min"] == pytest.approx(4.0)
        assert summary["distance"]["max"] == pytest.approx(4.0)
        return
    assert summary["frames"] == FRAMES and "object" in summary["clearance"]
    if feature in ("follow", "target object", "moving object"):
        # the cube counts in the clearance: never more than the distance to the (unturned) unit cube
        offset = poses.position - production.objects["cube"][:, :3, 3]
        gap = np.linalg.norm(np.maximum(np.abs(offset) - 0.5, 0.0), axis=1)
        assert (check.frame_clearance <= gap + 1e-9).all()
        assert summary["intersections"] == []  # it stands on the ground and drives past the cone
    if feature == "follow":  # the camera rides 0.8 over the cube's top, nearer it than anything else
        np.testing.assert_allclose(check.frame_clearance, 0.8, atol=1e-9)
        assert summary["clearance"]["object"] == "cube" and summary["clearance"]["min"] == pytest.approx(0.8)
    if feature == "hold":
        assert summary["speed"]["min"] == 0.0  # it stands still at the hold
    if feature == "shutter":
        assert summary["exposure"]["samples"] == 2 and summary["exposure"]["motion_samples"] == 2
    if feature == "aperture":
        assert summary["exposure"]["samples"] == 2 and summary["exposure"]["lens_samples"] == 2
    if feature == "orientation keys":
        assert summary["occlusions"] == []  # no point is looked at, so none can be hidden
    if feature == "static path":
        assert summary["clearance"]["object"] is None and summary["intersections"] == []


# --- poses: JSON and CSV --------------------------------------------------------------------------------------

def _frames(folder: Path, spec: Path) -> tuple[dict, np.ndarray]:
    out = folder / "poses.json"
    assert main(["poses", str(spec), "-o", str(out)]) == 0
    data = json.loads(out.read_text())
    return data, np.array([frame["camera_to_world"] for frame in data["frames"]])


def test_poses_json(feature: str, tmp_path: Path):
    data, poses = _frames(tmp_path, _spec(tmp_path, feature))
    assert poses.shape == (FRAMES, 4, 4) and all(np.isfinite(f["clearance"]) for f in data["frames"])
    position, forward = poses[:, :3, 3], -poses[:, :3, 2]
    if feature == "sampler":
        np.testing.assert_allclose(np.linalg.norm(position - VIEW["target"], axis=1), 4.0, rtol=1e-9)
        return
    cube = np.array(data["objects"]["cube"]) if "objects" in data else None
    if feature in ("follow", "target object", "moving object"):
        z = np.linspace(0.0, 2.2, FRAMES)
        np.testing.assert_allclose(cube[:, :3, 3], np.column_stack([np.full(FRAMES, -2.6), np.full(FRAMES, 0.5), z]),
                                   atol=1e-9)
    else:
        assert "objects" not in data
    if feature == "follow":
        np.testing.assert_allclose(position - cube[:, :3, 3], np.tile(OVER_THE_CUBE, (FRAMES, 1)), atol=1e-9)
    if feature in ("follow", "target object"):
        towards = cube[:, :3, 3] - position
        np.testing.assert_allclose(forward, towards / np.linalg.norm(towards, axis=1)[:, None], atol=1e-9)
    if feature in ("static path", "moving object", "shutter", "aperture"):
        np.testing.assert_allclose(position[[0, -1]], PATH["position"]["keys"], atol=1e-9)
        # the frames' poses are the centre samples: the same with or without a shutter or lens
        plain, _ = _frames(tmp_path / "plain", _spec(_folder(tmp_path / "plain"), "static path"))
        np.testing.assert_allclose(poses, [f["camera_to_world"] for f in plain["frames"]], atol=1e-12)
    if feature == "hold":
        times = np.arange(FRAMES) * DURATION / (FRAMES - 1)
        held = (times >= 0.3) & (times <= 0.7)
        np.testing.assert_allclose(position[held], np.tile([2.0, 1.6, 5.0], (held.sum(), 1)), atol=1e-9)
    if feature == "orientation keys":
        pitch = np.radians(-10.0)
        np.testing.assert_allclose(forward, np.tile([0.0, np.sin(pitch), -np.cos(pitch)], (FRAMES, 1)), atol=1e-9)


def _folder(path: Path) -> Path:
    path.mkdir(parents=True, exist_ok=True)
    return path


def test_poses_csv(feature: str, tmp_path: Path):
    spec = _spec(tmp_path, feature)
    out = tmp_path / "poses.csv"
    assert main(["poses", str(spec), "-o", str(out)]) == 0
    rows = list(csv.DictReader(out.open()))
    data, poses = _frames(tmp_path, spec)
    assert len(rows) == FRAMES
    matrices = np.array([[float(row[f"m{i}{j}"]) for i in range(4) for j in range(4)] for row in rows])
    np.testing.assert_allclose(matrices.reshape(-1, 4, 4), poses, atol=1e-12)  # the same cameras as the JSON
    np.testing.assert_allclose([float(row["clearance"]) for row in rows], [f["clearance"] for f in data["frames"]],
                               rtol=1e-6)
    objects = tmp_path / "objects.csv"
    if "objects" in FEATURES[feature]:
        table = list(csv.DictReader(objects.open()))
        assert len(table) == FRAMES and {row["object"] for row in table} == {"cube"}
        np.testing.assert_allclose([float(row["m23"]) for row in table], np.linspace(0.0, 2.2, FRAMES), atol=1e-6)
    else:
        assert not objects.exists()


# --- the colour render ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("feature", [pytest.param(name, marks=needs_gl) for name in FEATURES])
def test_render(feature: str, tmp_path: Path):
    spec = _spec(tmp_path, feature)
    out = tmp_path / "frames"
    last = FRAMES - 1
    assert main(["render", str(spec), "-o", str(out), "--frames", f"0:{FRAMES}:{last}", "--quiet"]) == 0
    first, final = (np.asarray(Image.open(out / f"frame_{i:06d}.png")) for i in (0, last))
    assert first.shape[:2] == (24, 32) and final.shape[:2] == (24, 32)
    assert len(np.unique(first.reshape(-1, first.shape[-1]), axis=0)) > 3  # the scene is in view, not a blank
    if feature in ("follow", "target object"):  # the cube's centre is looked at: it is in the middle of the frame
        for frame in (first, final):
            red, green, blue = frame[12, 16, :3].astype(int)
            assert min(red, blue) > 2 * green, frame[12, 16]
    if feature != "follow":  # the view or the scene moves between the first and last frame
        assert not np.array_equal(first, final)
    samples = json.loads((out / "manifest.json").read_text())["samples"]["count"]
    assert samples == (2 if feature in ("shutter", "aperture") else 1)


# --- the refusals ---------------------------------------------------------------------------------------------

SAMPLER = {"sampler": "sphere", "count": 4, "radius": 4.0, **VIEW}
STILL_OUTPUT = {"fps": 10.0, "width": 32, "height": 24}
REFUSED = {
    "sampler with a shutter": ({"path": SAMPLER, "camera": {"shutter": 0.5}, "output": STILL_OUTPUT},
                               "camera.shutter: a sampler's views are stills, each on its own, with no motion between "
                               "them to blur"),
    "sampler with a moving object": ({"path": SAMPLER, "objects": [CUBE], "output": STILL_OUTPUT},
                                     "objects[0].position.keys: 'cube' moves, but a sampler's views are stills of one "
                                     "scene"),
    "sampler with orientation keys": ({"path": {**SAMPLER, "orientation": {"keys": [[0, 0, 0]]}},
                                       "output": STILL_OUTPUT},
                                      "path.orientation: a sampler shot has no orientation keys"),
    "sampler with focus keys": ({"path": {**SAMPLER, "focus": {"keys": [2.0]}}, "output": STILL_OUTPUT},
                                "path.focus: a sampler shot has no focus keys; set camera.focus"),
    "sampler looking ahead": ({"path": {**SAMPLER, "look": "ahead"}, "output": STILL_OUTPUT},
                              "path.look: a sampler's views look at the target"),
    "sampler following an object": ({"path": {**SAMPLER, "follow": "cube"}, "objects": [CUBE],
                                     "output": STILL_OUTPUT},
                                    "path.follow: a sampler's views look at a fixed target"),
    "sampler with a hold": ({"path": {**SAMPLER, "position": HELD}, "output": STILL_OUTPUT},
                            "path.position: a sampler shot has no position keys"),
}


@pytest.mark.parametrize("consumer", ["validate", "poses", "render"])
@pytest.mark.parametrize("case", list(REFUSED))
def test_refused(case: str, consumer: str, tmp_path: Path, capsys):
    sections, message = REFUSED[case]
    sections = dict(sections)
    _box(tmp_path)
    spec = factory.write_spec(tmp_path, factory.spec_dict(sections.pop("path"), **sections))
    command = {"validate": ["validate", str(spec)], "poses": ["poses", str(spec), "-o", str(tmp_path / "p.json")],
               "render": ["render", str(spec), "-o", str(tmp_path / "out")]}[consumer]
    assert main(command) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "p.json").exists() and not (tmp_path / "out").exists()


def _through_the_cube(folder: Path) -> Path:
    """The camera standing in the cube's lane at z = 1.25, 0.1 off its centre line: the cube (z = 2t, depth 1)
    passes through it from t = 0.375 to 0.875 s."""
    _box(folder)
    return factory.write_spec(folder, factory.spec_dict(
        {"position": {"kind": "linear", "keys": [[-2.5, 0.6, 1.25], [-2.5, 0.6, 1.25 + 1e-9]]},
         "target": [3, 0.5, 1.25]}, output=OUTPUT, objects=[CUBE]))


def test_a_camera_through_a_moving_object_in_every_consumer(tmp_path: Path, capsys):
    spec = _through_the_cube(tmp_path)
    assert main(["validate", str(spec), "--json"]) == 2
    summary = json.loads(capsys.readouterr().out)
    inside = [c for c in summary["collisions"] if c["kind"] == "inside"]
    assert [c["object"] for c in inside] == ["cube"]
    start, end = (1.25 - 0.5) / CUBE_SPEED, (1.25 + 0.5) / CUBE_SPEED  # its front, then its back, at z = 1.25
    assert inside[0]["start_time"] == pytest.approx(start, abs=0.1) and inside[0]["end_time"] == pytest.approx(
        end, abs=0.1)
    assert any(error.startswith("camera inside object 'cube' from t = ") for error in summary["errors"])
    assert main(["poses", str(spec), "-o", str(tmp_path / "p.json")]) == 0  # poses write what is asked
    clearance = [f["clearance"] for f in json.loads((tmp_path / "p.json").read_text())["frames"]]
    assert min(clearance) < 0.5  # the camera's clearance is to the cube it is inside of
    assert main(["render", str(spec), "-o", str(tmp_path / "out")]) == 2
    assert "not rendered, the camera collides" in capsys.readouterr().err and not (tmp_path / "out").exists()

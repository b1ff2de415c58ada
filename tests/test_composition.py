"""The composition matrix: every spec feature through every consumer, each cell tested or its refusal pinned.

Rows (spec features): a static path, a viewpoint sampler, a camera that follows an object, a target object, a
moving object, a hold, a shutter (motion blur), an aperture (depth of field), orientation keys, and the
orthographic, equirectangular and fisheye projections (each filming the moving box). Columns
(consumers): the scene checks (``validate --json`` and the production's check), what ``poses`` JSON says each
feature means (the follow offset, the hold, the pitch, ...), the colour render, the dataset passes (depth,
normals, masks: every labelled pixel on its mesh with its normal, the moving box where it is at that frame and
where the colour frame shows it), and the executors (``--shard``, ``--claim`` and Ray: every dataset file byte
for byte a local render's). The exports' column (JSON, CSV, nerfstudio, Open3D, glTF, Blender, each read back
against the production, the objects included) is tests/test_cli_poses.py, on the same nine features. The
combinations refused by design (a sampler with a shutter, a moving object, a hold, follow, focus, orientation or
look_at keys, look, look_ahead or a moving target; a camera through a moving object under
``collisions = "error"``) are pinned with their messages in validate, poses and render; ``--dataset`` with a
projection other than a pinhole in render (its executor cells are then the colour frames).
Shots are tiny (32 x 24, 12 frames of the built-in 'shapes' scene; the moving object is an added magenta box).
"""

from __future__ import annotations

import json
import os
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
from flythrough.scene.load import scene_meshes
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
#: The projections, each filming the moving box along the static path: they reach the checks, poses, the colour
#: render and every executor; ``--dataset`` refuses them (its intrinsics and passes are pinhole).
PROJECTIONS = {
    "orthographic": {"camera": {"projection": "orthographic", "ortho_height": 4.0}},
    "equirectangular": {"camera": {"projection": "equirectangular"}, "output": {**OUTPUT, "width": 48}},
    "fisheye": {"camera": {"projection": "fisheye"}},
}
FEATURES.update({name: {"path": PATH, "objects": [CUBE], **sections} for name, sections in PROJECTIONS.items()})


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


#: The features of the tests that render (they need OpenGL).
RENDERED = [pytest.param(name, marks=needs_gl) for name in FEATURES]
#: The features a training set takes (every one but the projections).
PINHOLE = [pytest.param(name, marks=needs_gl) for name in FEATURES if name not in PROJECTIONS]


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
    if "objects" in FEATURES[feature]:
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
    if "objects" in FEATURES[feature]:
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
    if feature in ("static path", "moving object", "shutter", "aperture", *PROJECTIONS):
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


# --- the colour render ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("feature", RENDERED)
def test_render(feature: str, tmp_path: Path):
    spec = _spec(tmp_path, feature)
    out = tmp_path / "frames"
    last = FRAMES - 1
    assert main(["render", str(spec), "-o", str(out), "--frames", f"0:{FRAMES}:{last}", "--quiet"]) == 0
    first, final = (np.asarray(Image.open(out / f"frame_{i:06d}.png")) for i in (0, last))
    size = FEATURES[feature].get("output", OUTPUT)
    assert first.shape[:2] == final.shape[:2] == (size["height"], size["width"])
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
    "sampler with look_at keys": ({"path": {**SAMPLER, "look_at": {"keys": [[0, 0, 0]]}}, "output": STILL_OUTPUT},
                                  "path.look_at: a sampler shot has no look_at keys"),
    "sampler looking ahead of a point": ({"path": {**SAMPLER, "look_ahead": 0.5}, "output": STILL_OUTPUT},
                                         "path.look_ahead: a sampler's views look at the target"),
    "sampler looking ahead": ({"path": {**SAMPLER, "look": "ahead"}, "output": STILL_OUTPUT},
                              "path.look: a sampler's views look at the target"),
    "sampler following an object": ({"path": {**SAMPLER, "follow": "cube"}, "objects": [CUBE],
                                     "output": STILL_OUTPUT},
                                    "path.follow: a sampler's views look at a fixed target"),
    "sampler looking at a moving object": ({"path": {**SAMPLER, "target": "object:cube"}, "objects": [CUBE],
                                            "output": STILL_OUTPUT},
                                           "path.target: a sampler's views look at a fixed target [x, y, z], not a "
                                           "moving object"),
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


#: What a sampler shot takes from the camera features: a lens (each view focused on the target) and an object
#: standing still (one key), which the views keep their clearance from: the box hangs over the target, where
#: the views' sphere (THROUGH_THE_BOX) passes through it.
STANDING = {**CUBE, "position": {"keys": [[0.0, 3.1, 0.0]]}}
SAMPLER_WITH = {"aperture": {"camera": {"aperture": 0.05, "lens_samples": 2, "focus": "look_at"}},
                "standing object": {"objects": [STANDING], "camera": {"clearance": 1.0}}}


#: Views on a sphere through the standing box's centre (2.6 over the target): some would come near the box.
THROUGH_THE_BOX = {**SAMPLER, "count": 64, "radius": 2.6}


def _sampled(folder: Path, case: str, *, objects: bool = True) -> object:
    sections = dict(SAMPLER_WITH[case])
    if not objects:
        sections.pop("objects")
    _box(folder)
    path = THROUGH_THE_BOX if case == "standing object" else SAMPLER
    return produce(paced(load_spec(factory.write_spec(folder, factory.spec_dict(path, output=STILL_OUTPUT,
                                                                                 **sections)))))


def _gap(position: np.ndarray) -> np.ndarray:
    return np.linalg.norm(np.maximum(np.abs(position - STANDING["position"]["keys"][0]) - 0.5, 0.0), axis=1)


@pytest.mark.parametrize("case", list(SAMPLER_WITH))
def test_a_sampler_honours(case: str, tmp_path: Path):
    production = _sampled(tmp_path, case)
    exposure, position = production.exposure, production.poses.position
    if case == "aperture":  # every sample focused at the target, 4 away along each view's axis
        assert exposure.samples == 2 and np.abs(exposure.lens).max() > 0
        np.testing.assert_allclose(exposure.focus, 4.0, rtol=1e-9)
    else:  # no view within 1.0 of the box: the filter had the pipeline's collider and the object
        count = THROUGH_THE_BOX["count"]
        assert len(position) == count and _gap(position).min() >= 1.0 - 1e-6
        assert _gap(_sampled(_folder(tmp_path / "without"), case, objects=False).poses.position).min() < 1.0
        np.testing.assert_allclose(production.objects["cube"][:, :3, 3], np.tile(STANDING["position"]["keys"][0],
                                                                                  (count, 1)))
        assert production.check.min_clearance >= 1.0 - 1e-6 and not production.check.errors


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
    crossings = [c["start_time"] for c in summary["collisions"] if c["kind"] == "crossing"]
    np.testing.assert_allclose(crossings, [start, end], atol=1e-6)  # the chords meet its faces when it passes
    assert any(error.startswith("camera inside object 'cube' from t = ") for error in summary["errors"])
    assert main(["poses", str(spec), "-o", str(tmp_path / "p.json")]) == 0  # poses write what is asked
    clearance = [f["clearance"] for f in json.loads((tmp_path / "p.json").read_text())["frames"]]
    assert min(clearance) < 0.5  # the camera's clearance is to the cube it is inside of
    assert main(["render", str(spec), "-o", str(tmp_path / "out")]) == 2
    assert "not rendered, the camera collides" in capsys.readouterr().err and not (tmp_path / "out").exists()


# --- the dataset passes: depth, normals, masks -----------------------------------------------------------------

MOVING = ("follow", "target object", "moving object")  # the pinhole features with the moving box
LAST = FRAMES - 1


def _dataset(folder: Path, feature: str, *extra: str) -> Path:
    """The nerfstudio dataset of the feature's shot, frames 0 and LAST, with every pass (normals as float)."""
    spec = _spec(folder, feature)
    out = folder / "dataset"
    args = ["render", str(spec), "-o", str(out), "--frames", f"0:{FRAMES}:{LAST}", "--quiet", "--dataset",
            "nerfstudio", "--depth", "--normals", "npy", "--masks", *extra]
    assert main(args) == 0
    return out


def _passes(out: Path) -> list[dict]:
    """Each frame of a dataset: its colour, its points (H, W, 3) unprojected from the depth pass, its normals,
    its mask and pose, all in the spec's world (the file's world turned back by its applied_rotation)."""
    data = json.loads((out / "transforms.json").read_text())
    back = np.linalg.inv(np.array(data["flythrough"]["applied_rotation"]))
    legend = json.loads((out / "masks" / "legend.json").read_text())
    u, v = np.meshgrid(np.arange(data["w"]) + 0.5, np.arange(data["h"]) + 0.5)
    frames = []
    for frame in data["frames"]:
        pose = back @ np.array(frame["transform_matrix"])
        depth = np.load(out / frame["depth_file_path"]).astype(np.float64) * data["depth_unit_scale_factor"]
        camera = np.stack([(u - data["cx"]) / data["fl_x"] * depth, -(v - data["cy"]) / data["fl_y"] * depth, -depth],
                          axis=-1)
        frames.append({"colour": np.asarray(Image.open(out / frame["file_path"]))[..., :3].astype(int),
                       "depth": depth, "points": camera @ pose[:3, :3].T + pose[:3, 3],
                       "normals": np.load(out / frame["normal_path"]) @ back[:3, :3].T,
                       "mask": np.asarray(Image.open(out / frame["mask_path"])), "pose": pose,
                       "names": {int(k): name for k, name in legend.items()}})
    return frames


def _on_surface(mesh: trimesh.Trimesh, points: np.ndarray, normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each point's distance to the mesh and the cosine between its normal and the nearest face's."""
    _, distance, face = trimesh.proximity.closest_point(mesh, points)
    return distance, np.einsum("ij,ij->i", normals, mesh.face_normals[face])


def _assert_on(mesh: trimesh.Trimesh, frame: dict, pixels: np.ndarray) -> None:
    """The depth pass puts every pixel of ``pixels`` on the mesh (to 0.1 mm: float32 millimetres) and the normals
    pass gives the face it lies on (all but edge pixels, whose nearest face may be the neighbour)."""
    assert pixels.sum() > 0
    distance, cosine = _on_surface(mesh, frame["points"][pixels], frame["normals"][pixels])
    assert distance.max() < 1e-4, distance.max()
    assert np.mean(cosine > 0.99) >= 0.9, np.mean(cosine > 0.99)


def _box_at(index: int) -> trimesh.Trimesh:
    """The moving box where it is at frame ``index``."""
    box = trimesh.creation.box((1.0, 1.0, 1.0))
    start, end = np.array(CUBE["position"]["keys"])
    box.apply_translation(start + (end - start) * index / LAST)
    return box


def _assert_box_where_the_colour_shows_it(frame: dict, box: trimesh.Trimesh) -> None:
    """The moving box is named after its object in the legend, lies where it is at that frame in the depth pass
    (with its faces' normals), and its mask is where the colour frame shows it: every pixel clearly magenta
    (blue and red over twice the green) is masked as the box, and every masked pixel is tinted magenta (blue and
    red at least 15 over the green; at 32 x 24 the box's edge pixels are blended with their neighbours)."""
    (value,) = [value for value, name in frame["names"].items() if name == "cube"]
    drawn = frame["mask"] == value
    _assert_on(box, frame, drawn)
    red, green, blue = np.moveaxis(frame["colour"], -1, 0)
    tint = np.minimum(red, blue) - green
    seen = np.minimum(red, blue) > 2 * green
    assert seen.sum() >= 9 and not (seen & ~drawn).any() and (tint[drawn] >= 15).all()


@pytest.mark.parametrize("feature", PINHOLE)
def test_passes(feature: str, tmp_path: Path):
    """Every pixel the mask gives a mesh lies on that mesh in the depth pass, with that mesh's normal; the
    background is empty in all three; the passes are taken from the frame's camera (its centre sample); a
    moving object is drawn where it is at that frame."""
    frames = _passes(_dataset(tmp_path, feature))
    production = produce(paced(load_spec(tmp_path / "shot.toml")))
    static = scene_meshes("shapes").geometry
    for index, frame in zip((0, LAST), frames, strict=True):
        np.testing.assert_allclose(frame["pose"], production.poses.camera_to_world[index], atol=1e-9)
        hit = frame["mask"] > 0
        np.testing.assert_array_equal(frame["depth"] > 0, hit)
        np.testing.assert_array_equal(np.linalg.norm(frame["normals"], axis=-1) > 0.5, hit)
        for value, name in frame["names"].items():
            if name in static and (frame["mask"] == value).any():
                _assert_on(static[name], frame, frame["mask"] == value)
        assert any(name in static for name in frame["names"].values())
        if feature in MOVING:
            _assert_box_where_the_colour_shows_it(frame, _box_at(index))


# --- executors: shards, claims, Ray -----------------------------------------------------------------------------

DATASET = ("--dataset", "nerfstudio", "--depth", "--normals", "--masks")


@pytest.mark.parametrize("feature", [pytest.param(name, marks=needs_gl) for name in PROJECTIONS])
def test_a_dataset_refuses_a_projection(feature: str, tmp_path: Path, capsys):
    out = tmp_path / "dataset"
    assert main(["render", str(_spec(tmp_path, feature)), "-o", str(out), "--quiet", *DATASET]) == 2
    assert "camera.projection: --dataset writes pinhole cameras only" in capsys.readouterr().err
    assert not out.exists()


def _render(spec: Path, out: Path, feature: str, *extra: str) -> dict[str, bytes]:
    """Every file a render of frames 0..3 writes under ``out`` (but its bookkeeping), by relative path: a dataset
    with every pass, or the colour frames alone for a projection."""
    dataset = () if feature in PROJECTIONS else DATASET
    assert main(["render", str(spec), "-o", str(out), "--frames", "0:4", "--quiet", *dataset, *extra]) == 0
    return {str(p.relative_to(out)): p.read_bytes() for p in sorted(out.rglob("*"))
            if p.is_file() and ".flythrough" not in p.parts and p.name != "manifest.json"}


@pytest.fixture(scope="module")
def local_render(tmp_path_factory) -> object:
    """The local render of a feature's shot (spec, files), made once for the module's executor cells."""
    made: dict[str, tuple[Path, dict[str, bytes]]] = {}

    def of(feature: str) -> tuple[Path, dict[str, bytes]]:
        if feature not in made:
            folder = tmp_path_factory.mktemp(feature.replace(" ", "-"))
            spec = _spec(folder, feature)
            files = _render(spec, folder / "local", feature)
            assert sum(name.startswith("frame_") for name in files) == 4
            assert ("transforms.json" in files) == (feature not in PROJECTIONS)
            made[feature] = spec, files
        return made[feature]

    return of


@pytest.mark.parametrize("feature", RENDERED)
def test_shards_and_claims_equal_a_local_render(feature: str, local_render, tmp_path: Path):
    """Both shares in one directory, or frames claimed one by one: every file (colour frames, depth, normals,
    masks, legend, transforms.json) is the local render's, byte for byte."""
    spec, local = local_render(feature)
    _render(spec, tmp_path / "shards", feature, "--shard", "0/2")
    assert _render(spec, tmp_path / "shards", feature, "--shard", "1/2") == local
    assert _render(spec, tmp_path / "claimed", feature, "--claim") == local


@pytest.fixture(scope="module")
def ray_instance():
    """One local Ray instance (2 CPUs, loopback) for the module's Ray cells; the CLI joins it."""
    os.environ.setdefault("RAY_AUTH_MODE", "disabled")
    ray = pytest.importorskip("ray", reason="Ray is not installed (pip install 'flythrough[ray]')")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False)
    yield ray
    ray.shutdown()


@pytest.mark.xdist_group("ray")  # one Ray instance at a time (tests/conftest.py)
@pytest.mark.parametrize("feature", RENDERED)
def test_ray_equals_a_local_render(feature: str, local_render, ray_instance, tmp_path: Path):
    spec, local = local_render(feature)
    assert _render(spec, tmp_path / "ray", feature, "--executor", "ray", "--workers", "1") == local

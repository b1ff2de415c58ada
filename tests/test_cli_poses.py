"""The exports' column of the composition matrix: every spec feature (static path, sampler, follow, target
object, moving object, hold, shutter, aperture, orientation keys) through every ``flythrough poses`` format
(JSON, CSV, nerfstudio, Open3D, glTF ``--with-scene``, the Blender script), each file read back by a reader of
the format (not flythrough's) and compared with the production the renderer films: every frame's camera (its
centre sample), and every moving object where the format carries objects (JSON, CSV, glTF, Blender; nerfstudio
and Open3D hold cameras only, by design)."""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

import fake_bpy
import numpy as np
import pytest
from factory import spec_dict, write_spec
from gltf_helpers import keyed, node_index, raw_gltf, trs
from test_export_cameras import Y_TO_Z, Z_TO_Y

from flythrough.animation.turning import paced
from flythrough.cli import main
from flythrough.run.pipeline import produce
from flythrough.spec import load_spec

#: The shapes scene's red cube, driven past the origin facing along its path.
MOVER = {"name": "mover", "node": "red cube", "look": "ahead",
         "position": {"keys": [[-3, 0.5, 2], [0, 0.5, 3], [3, 0.5, 2]]}}
OUTPUT = {"fps": 5.0, "duration": 2.0, "width": 64, "height": 48}
FEATURES = {
    "static path": {},
    "sampler": {"path": {"sampler": "sphere", "count": 8, "target": [0, 0.5, 0], "radius": 6.0},
                "output": {"fps": 5.0, "width": 64, "height": 48}},
    "follow": {"path": {"follow": "mover", "position": {"keys": [[0.0, 2.0, -5.0]]},
                        "look_at": {"relative_to": "mover", "keys": [[0.0, 0.5, 1.0]]}}, "objects": [MOVER]},
    "target object": {"path": {"target": "object:mover", "position": {"keys": [[6, 3, 6], [-6, 3, 6]]}},
                      "objects": [MOVER]},
    "moving object": {"objects": [MOVER]},
    "hold": {"path": {"target": [0, 0.5, 0], "position": {"keys": [[6, 2, 6], [6, 2, 6], [-6, 2, 6]],
                                                         "times": [0, 1, 2]}}},
    "shutter": {"camera": {"shutter": 0.5, "motion_samples": 4}},
    "aperture": {"camera": {"aperture": 0.1, "focus": 6.0, "lens_samples": 4}},
    "orientation keys": {"path": {"position": {"keys": [[6, 2, 6], [-6, 2, 6]]},
                                  "orientation": {"keys": [[45, -10, 0], [-45, -10, 5]]}}},
}
FORMATS = {"json": "poses.json", "csv": "poses.csv", "nerfstudio": "camera_path.json", "open3d": "open3d.json",
           "gltf": "shot.glb", "blender": "shot.py"}
OPENGL_TO_OPENCV = np.diag([1.0, -1.0, -1.0, 1.0])
#: The scene node each object animates (what glTF and Blender name it by).
NODES = {"mover": "red cube"}


@pytest.fixture(scope="module", params=list(FEATURES))
def feature(request, tmp_path_factory) -> tuple[Path, object]:
    """A spec with the feature and the production the renderer films from it."""
    sections = dict(FEATURES[request.param])
    data = spec_dict(sections.pop("path", None), **{"output": OUTPUT, **sections})
    spec = write_spec(tmp_path_factory.mktemp(request.param.replace(" ", "-")), data)
    return spec, produce(paced(load_spec(spec)))


def _json(path: Path, monkeypatch) -> tuple[np.ndarray, dict]:
    table = json.loads(path.read_text())
    objects = {name: np.array(transforms) for name, transforms in table.get("objects", {}).items()}
    return np.array([frame["camera_to_world"] for frame in table["frames"]]), objects


def _csv(path: Path, monkeypatch) -> tuple[np.ndarray, dict]:
    def matrix(row: dict) -> np.ndarray:
        return np.array([float(row[f"m{r}{c}"]) for r in range(4) for c in range(4)]).reshape(4, 4)

    cameras = np.array([matrix(row) for row in csv.DictReader(path.open())])
    objects: dict[str, list] = {}
    if path.with_name("objects.csv").exists():
        for row in csv.DictReader(path.with_name("objects.csv").open()):
            objects.setdefault(row["object"], []).append(matrix(row))
    return cameras, {name: np.array(matrices) for name, matrices in objects.items()}


def _nerfstudio(path: Path, monkeypatch) -> tuple[np.ndarray, None]:
    """The cameras in the spec's world: the file's (nerfstudio's +Z up) turned back by its applied_transform."""
    data = json.loads(path.read_text())
    applied = np.vstack([data["applied_transform"], [0.0, 0.0, 0.0, 1.0]])
    cameras = [np.reshape(camera["camera_to_world"], (4, 4)) for camera in data["camera_path"]]
    return np.linalg.inv(applied) @ np.array(cameras), None


def _open3d(path: Path, monkeypatch) -> tuple[np.ndarray, None]:
    extrinsics = [np.reshape(p["extrinsic"], (4, 4), order="F") for p in json.loads(path.read_text())["parameters"]]
    return np.array([np.linalg.inv(e) @ OPENGL_TO_OPENCV for e in extrinsics]), None


def _gltf(path: Path, monkeypatch) -> tuple[np.ndarray, dict]:
    document, blob = raw_gltf(path.read_bytes())
    _, cameras = keyed(document, blob, node_index(document, "flythrough camera"))
    objects = {name: keyed(document, blob, node_index(document, node))[1] for name, node in NODES.items()
               if any(n.get("name") == node for n in document["nodes"]) and _animated(document, node)}
    return cameras, objects


def _animated(document: dict, node: str) -> bool:
    index = node_index(document, node)
    return any(c["target"].get("node") == index for c in document["animations"][0]["channels"])


def _blender(path: Path, monkeypatch) -> tuple[np.ndarray, dict]:
    bpy, mathutils = fake_bpy.modules(tuple(NODES.values()))
    monkeypatch.setitem(sys.modules, "bpy", bpy)
    monkeypatch.setitem(sys.modules, "mathutils", mathutils)
    exec(compile(path.read_text(), str(path), "exec"), {"__name__": "__main__"})

    def matrices(thing: object) -> np.ndarray:
        keys = {(p, frame): value for p, frame, value in thing.keys}
        frames = sorted({frame for _, frame in keys})
        scale = np.array([keys.get(("scale", f), (1, 1, 1)) for f in frames])
        return trs(np.array([keys["location", f] for f in frames]),
                   np.roll([keys["rotation_quaternion", f] for f in frames], -1, axis=1), scale)

    # Blender's world is +Z up, object matrices as its glTF importer places the (+Z-up turned) mesh data.
    objects = {name: Z_TO_Y @ matrices(bpy.objects[node]) @ Y_TO_Z for name, node in NODES.items()
               if bpy.objects[node].keys}
    return Z_TO_Y @ matrices(bpy.created["object"]), objects


READERS = {"json": _json, "csv": _csv, "nerfstudio": _nerfstudio, "open3d": _open3d, "gltf": _gltf,
           "blender": _blender}


@pytest.mark.parametrize("kind", list(FORMATS))
def test_every_format_carries_the_productions_cameras_and_objects(feature, kind, monkeypatch):
    spec, production = feature
    out = spec.with_name(FORMATS[kind])
    extra = ["--with-scene"] if kind == "gltf" else []
    assert main(["poses", str(spec), "-o", str(out), "--format", kind, "--overwrite", *extra]) == 0
    cameras, objects = READERS[kind](out, monkeypatch)
    tolerance = 1e-5 if kind == "gltf" else 1e-9  # glTF holds float32
    np.testing.assert_allclose(cameras, production.camera_to_world, atol=tolerance)
    if objects is None:  # a camera-only format
        return
    assert set(objects) == set(production.objects)
    for name, transforms in production.objects.items():
        np.testing.assert_allclose(objects[name], transforms, atol=tolerance)

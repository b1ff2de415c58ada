"""Moving objects through every pose export, from the production (``poses`` reads ``run.pipeline.produce``):
the glTF ``--with-scene`` (a node per object, LINEAR keys on the camera's key times, read back raw, by pygltflib
and by trimesh to 1e-6), the Blender script (each object's ``matrix_world`` keyed, in a fake bpy and in real
Blender over the imported scene) and the JSON/CSV tables."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import fake_bpy
import numpy as np
import pytest
import trimesh
from factory import write_spec
from gltf_helpers import keyed, needs_validator, node_index, raw_gltf, trs, validate
from test_export_cameras import BPY_PYTHON, Y_TO_Z, Z_TO_Y

from flythrough.animation.turning import paced
from flythrough.cli import main
from flythrough.run.pipeline import produce
from flythrough.scene.builtins import builtin_scene
from flythrough.spec import load_spec

SPEC = """
[scene]
builtin = "traffic"
{up}
[output]
fps = 5
duration = 2.0
[path]
target = [0, 0.5, 0]
[path.position]
keys = [[0, 3, 8], [4, 3, 6], [6, 4, 0]]
[path.fov]
keys = [50, 40, 45]
[[objects]]
name = "hero"
node = "car"
forward_axis = "+x"
look = "ahead"
[objects.position]
kind = "linear"
keys = [[-4, 0, 0], [0, 0, 1], [3, 0, 3]]
[[objects]]
name = "crate"
mesh = "crate.ply"
[objects.position]
keys = [[2, 0.5, -2], [2, 2.5, -2]]
[objects.forward]
keys = [[3, 0.5, -2], [2, 0.5, -1]]
[objects.scale]
keys = [1.0, [1.5, 0.5, 1.0]]
"""


@pytest.fixture(scope="module")
def spec(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("objects")
    crate = trimesh.creation.box((0.6, 0.4, 0.8))
    crate.visual.vertex_colors = np.array([160, 110, 60, 255], dtype=np.uint8)
    crate.export(folder / "crate.ply")
    return write_spec(folder, SPEC.format(up=""))


@pytest.fixture(scope="module")
def production(spec: Path):
    return produce(paced(load_spec(spec)))


@pytest.fixture(scope="module")
def glb(spec: Path) -> bytes:
    out = spec.with_name("shot.glb")
    assert main(["poses", str(spec), "-o", str(out), "--with-scene", "--overwrite"]) == 0
    return out.read_bytes()


def test_gltf_animates_each_object_on_the_cameras_keys(glb: bytes, production):
    document, blob = raw_gltf(glb)
    camera_times, _ = keyed(document, blob, node_index(document, "flythrough camera"))
    for node, name in (("car", "hero"), ("crate", "crate")):
        times, world = keyed(document, blob, node_index(document, node))
        np.testing.assert_array_equal(times, camera_times)  # the same key times as the camera
        np.testing.assert_allclose(world, production.objects[name], atol=1e-6)  # +Y up: the spec's own world
    # The added mesh file is a node of the object's name holding the file's geometry.
    (child,) = document["nodes"][node_index(document, "crate")]["children"]
    assert document["meshes"][document["nodes"][child]["mesh"]]["name"].startswith("crate/")


def test_pygltflib_and_trimesh_read_the_objects_back(glb: bytes, production):
    import pygltflib

    gltf = pygltflib.GLTF2.load_from_bytes(glb)
    blob = gltf.binary_blob()
    car = next(i for i, node in enumerate(gltf.nodes) if node.name == "car")
    channels = {c.target.path: gltf.animations[0].samplers[c.sampler] for c in gltf.animations[0].channels
                if c.target.node == car}

    def read(index: int, width: int) -> np.ndarray:
        view = gltf.bufferViews[gltf.accessors[index].bufferView]
        return np.frombuffer(blob, "<f4", gltf.accessors[index].count * width, view.byteOffset).reshape(-1, width)

    local = trs(read(channels["translation"].output, 3), read(channels["rotation"].output, 4),
                 read(channels["scale"].output, 3))
    np.testing.assert_allclose(local, production.objects["hero"], atol=1e-6)  # "car" is a root node
    assert read(channels["translation"].input, 1)[:, 0] == pytest.approx(np.arange(len(production)) / 5.0, abs=1e-7)
    # trimesh reads no animation: the nodes stand at frame 0's transforms, the camera at frame 0's pose.
    loaded = trimesh.load(trimesh.util.wrap_as_stream(glb), file_type="glb", force="scene", process=False)
    np.testing.assert_allclose(loaded.graph["car"][0], production.objects["hero"][0], atol=1e-6)
    np.testing.assert_allclose(loaded.graph["crate"][0], production.objects["crate"][0], atol=1e-6)
    np.testing.assert_allclose(loaded.camera_transform, production.camera_to_world[0], atol=1e-6)


@needs_validator
def test_the_cli_glb_validates(glb: bytes):
    report = validate(glb)
    assert (report["numErrors"], report["numWarnings"], report["numHints"]) == (0, 0, 0), report["messages"]


def test_gltf_objects_in_a_z_up_world(tmp_path: Path):
    """The objects turn with the world: a +Z-up spec's transforms are written turned to glTF's +Y up."""
    crate = trimesh.creation.box((0.6, 0.4, 0.8))
    crate.export(tmp_path / "crate.ply")
    text = SPEC.format(up="up = [0, 0, 1]").replace('builtin = "traffic"', 'builtin = "shapes"')
    text = text[: text.index('[[objects]]\nname = "hero"')] + text[text.index('[[objects]]\nname = "crate"'):]
    spec = write_spec(tmp_path, text)
    production = produce(paced(load_spec(spec)))
    out = tmp_path / "shot.gltf"
    assert main(["poses", str(spec), "-o", str(out), "--with-scene"]) == 0
    document, blob = raw_gltf(out.read_bytes())
    _, world = keyed(document, blob, node_index(document, "crate"))
    np.testing.assert_allclose(world, Z_TO_Y @ production.objects["crate"], atol=1e-6)


def test_an_added_mesh_named_like_a_scene_node_is_refused(tmp_path: Path):
    trimesh.creation.box().export(tmp_path / "crate.ply")
    spec = write_spec(tmp_path, SPEC.format(up="").replace('name = "crate"', 'name = "ring"'))
    assert main(["poses", str(spec), "-o", str(tmp_path / "x.glb"), "--with-scene"]) == 2
    assert not (tmp_path / "x.glb").exists()


def _run_fake_blender(text: str, monkeypatch, existing: tuple[str, ...] = ()) -> object:
    bpy, mathutils = fake_bpy.modules(existing)
    monkeypatch.setitem(sys.modules, "bpy", bpy)
    monkeypatch.setitem(sys.modules, "mathutils", mathutils)
    exec(compile(text, "shot.py", "exec"), {"__name__": "__main__"})
    return bpy


def test_blender_script_keys_each_objects_matrix_world(spec: Path, production, monkeypatch):
    out = spec.with_name("shot.py")
    assert main(["poses", str(spec), "-o", str(out), "--overwrite"]) == 0
    bpy = _run_fake_blender(out.read_text(), monkeypatch, existing=("car",))  # the car is in the Blender scene
    car, crate = bpy.objects["car"], bpy.objects["crate"]  # the crate is a new empty
    assert crate.empty_display_type == "ARROWS" and ("link", crate) in bpy.log and ("link", car) not in bpy.log
    frames = range(len(production))
    for thing, name in ((car, "hero"), (crate, "crate")):
        assert thing.rotation_mode == "QUATERNION" and thing.interpolations() == {"LINEAR"}
        keys = {(path, frame): value for path, frame, value in thing.keys}
        assert sorted(keys) == sorted((path, f) for f in frames for path in ("location", "rotation_quaternion",
                                                                                "scale"))
        quats = np.array([keys["rotation_quaternion", f] for f in frames])
        keyed = trs(np.array([keys["location", f] for f in frames]), np.roll(quats, -1, axis=1),
                     np.array([keys["scale", f] for f in frames]))
        # Blender's world is +Z up; the mesh data is as Blender's glTF importer turns it (+Y up to +Z up).
        np.testing.assert_allclose(keyed, Y_TO_Z @ production.objects[name] @ Z_TO_Y, atol=1e-12)
        assert (np.einsum("ij,ij->i", quats[1:], quats[:-1]) > 0).all()
    # The frame rate and range are set before the first key.
    first_key = next(i for i, entry in enumerate(bpy.log) if entry[0] == "key")
    settings = {entry[1] for entry in bpy.log[:first_key] if entry[0] == "set"}
    assert {"fps", "fps_base", "frame_start", "frame_end"} <= settings
    assert (bpy.context.scene.frame_start, bpy.context.scene.frame_end) == (0, len(production) - 1)


def test_blender_script_with_hostile_file_and_object_names(tmp_path: Path, monkeypatch):
    """Quotes, backslashes, braces, a line break and an emoji in the output's and an object's names: the script
    still runs, and keys the object of exactly that name."""
    trimesh.creation.box().export(tmp_path / "crate.ply")
    name = 'crate """ \' {x} \\ \U0001F697'
    text = SPEC.format(up="").replace('name = "crate"', f"name = {json.dumps(name, ensure_ascii=False)}")
    text = text[: text.index('[[objects]]\nname = "hero"')] + text[text.index("[[objects]]\nname = \"crate"):]
    spec = write_spec(tmp_path, text)
    out = tmp_path / 'shot """ \\ {0}\n.py'
    assert main(["poses", str(spec), "-o", str(out)]) == 0
    bpy = _run_fake_blender(out.read_text(encoding="utf-8"), monkeypatch)
    (moving,) = [thing for key, thing in bpy.objects.items() if key != "flythrough"]
    assert moving.name == 'crate """ \' {x} \\ \N{AUTOMOBILE}' and len(moving.keys) == 3 * 10


def test_json_and_csv_objects_are_the_productions(spec: Path, production, tmp_path: Path):
    assert main(["poses", str(spec), "-o", str(tmp_path / "poses.json")]) == 0
    table = json.loads((tmp_path / "poses.json").read_text())
    assert set(table["objects"]) == {"hero", "crate"}
    for name, transforms in production.objects.items():
        np.testing.assert_array_equal(table["objects"][name], transforms)
    assert main(["poses", str(spec), "-o", str(tmp_path / "poses.csv")]) == 0
    rows = list(csv.DictReader((tmp_path / "objects.csv").open()))
    assert len(rows) == 2 * len(production)
    for row in rows:
        matrix = np.array([float(row[f"m{r}{c}"]) for r in range(4) for c in range(4)]).reshape(4, 4)
        np.testing.assert_array_equal(matrix, production.objects[row["object"]][int(row["index"])])
        assert float(row["time"]) == production.poses.time[int(row["index"])]


@pytest.mark.skipif(not BPY_PYTHON.exists(), reason=f"no Python with Blender's bpy module at {BPY_PYTHON}")
def test_blender_script_moves_the_imported_scenes_objects_in_real_blender(spec: Path, glb: bytes, production,
                                                                          tmp_path: Path):
    """Blender imports the ``--with-scene`` glTF (its animation cleared), the script keys the car: the car's body
    is at every frame where flythrough filmed it (Blender's +Z-up world)."""
    scene = tmp_path / "scene.glb"
    scene.write_bytes(glb)
    script = spec.with_name("shot.py")
    assert main(["poses", str(spec), "-o", str(script), "--overwrite"]) == 0
    result = subprocess.run([str(BPY_PYTHON), str(Path(__file__).parent / "data" / "blender" / "script_objects.py"),
                             str(scene), str(script), "car_body", "car"], capture_output=True, text=True, timeout=300,
                            check=True, cwd=tmp_path)
    found = json.loads(next(line for line in result.stdout.splitlines() if line.startswith("READ-BACK "))[10:])
    assert found["range"] == [0, len(production) - 1] and found["fps"] == pytest.approx(5.0)
    street = builtin_scene("traffic")
    body, key = street.graph["car_body"]
    part = np.linalg.inv(street.graph["car"][0]) @ body  # the body in the car's frame
    centre = np.append(street.geometry[key].bounds.mean(axis=0), 1.0)
    expected = np.einsum("ij,njk,kl,l->ni", Y_TO_Z, production.objects["hero"], part, centre)[:, :3]
    np.testing.assert_allclose([f["centre"] for f in found["frames"]], expected, atol=1e-5)
    np.testing.assert_allclose([f["car"] for f in found["frames"]], Y_TO_Z @ production.objects["hero"] @ Z_TO_Y,
                               atol=1e-5)

"""Camera exports read back by independent readers: glTF (Khronos validator, pygltflib, trimesh and a raw
reader), the Blender script (run against a fake bpy that records its calls) and Open3D trajectories."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import fake_bpy
import numpy as np
import pytest
from factory import AROUND, shot, spec_dict
from gltf_helpers import accessor, keyed, needs_validator, node_index, raw_gltf, trs, validate
from scipy.spatial.transform import Rotation

from flythrough.animation.camera import shot_poses
from flythrough.cli import main as cli
from flythrough.errors import InputError
from flythrough.export.blender import blender_script
from flythrough.export.gltf import gltf_bytes
from flythrough.export.open3d import open3d_trajectory
from flythrough.export.spec_text import to_toml
from flythrough.scene.load import scene_meshes
from flythrough.spec import load_spec

SOURCE = Path("/tmp/flythrough-test/cameras.toml")
# +Z up in the spec -> +Y up in glTF: (x, y, z) -> (x, z, -y); +Y up -> +Z up in Blender: (x, y, z) -> (x, -z, y)
Z_TO_Y = np.array([[1, 0, 0, 0], [0, 0, 1, 0], [0, -1, 0, 0], [0, 0, 0, 1]], dtype=float)
Y_TO_Z = np.linalg.inv(Z_TO_Y)


def _shot(*, up=(0.0, 1.0, 0.0), fov=True, closed=False):
    """The path round the origin (factory.AROUND), in a +Z-up world when ``up`` says so, with or without its zoom."""
    path = {"closed": closed, **AROUND}
    if up[2] == 1:  # the same path in a +Z-up world
        path["position"] = {"keys": [[x, -z, y] for x, y, z in AROUND["position"]["keys"]]}
        path["target"] = (Y_TO_Z[:3, :3] @ AROUND["target"]).tolist()
    if not fov:
        del path["fov"]
    return shot(path, up=up, output={"width": 320, "height": 180, "fps": 12.0, "duration": 2.0}, source=SOURCE)


def _animation(document: dict, blob: bytes) -> dict[str, np.ndarray]:
    """times, translation, rotation (x, y, z, w) and yfov of the one animation, by channel target."""
    animation = document["animations"][0]
    found = {}
    for channel in animation["channels"]:
        sampler = animation["samplers"][channel["sampler"]]
        assert sampler["interpolation"] == "LINEAR"
        found["times"] = accessor(document, blob, sampler["input"])[:, 0]
        target = channel["target"]
        pointer = target.get("extensions", {}).get("KHR_animation_pointer", {}).get("pointer")
        name = pointer if target["path"] == "pointer" else target["path"]
        found[name] = accessor(document, blob, sampler["output"])
    return found


@pytest.mark.parametrize("binary", [True, False])
@pytest.mark.parametrize("up", [(0.0, 1.0, 0.0), (0.0, 0.0, 1.0)])
def test_gltf_animation_reads_back_to_the_poses(binary, up):
    import pygltflib

    shot = _shot(up=up)
    poses = shot_poses(shot)
    data = gltf_bytes(poses, width=320, height=180, fps=12.0, near=0.1, far=50.0, up=up, binary=binary)
    world = Z_TO_Y if up[2] == 1 else np.eye(4)
    expected = world @ poses.camera_to_world
    # Reader 1: a raw reader of the file format.
    document, blob = raw_gltf(data)
    animation = _animation(document, blob)
    np.testing.assert_allclose(animation["times"], np.arange(len(poses)) / 12.0, atol=1e-6)  # video time k / fps
    np.testing.assert_allclose(trs(animation["translation"], animation["rotation"]), expected, atol=1e-6)
    np.testing.assert_allclose(animation["/cameras/0/perspective/yfov"][:, 0], np.radians(poses.fov), atol=1e-6)
    assert document["extensionsUsed"] == ["KHR_animation_pointer"] and "extensionsRequired" not in document
    # Reader 2: pygltflib.
    gltf = pygltflib.GLTF2.load_from_bytes(data) if binary else pygltflib.GLTF2.from_json(data.decode())
    camera = gltf.cameras[gltf.nodes[-1].camera].perspective
    assert (camera.aspectRatio, camera.znear, camera.zfar) == (pytest.approx(16 / 9), 0.1, 50.0)
    assert camera.yfov == pytest.approx(math.radians(poses.fov[0]))
    assert len(gltf.animations[0].channels) == 3 and {s.interpolation for s in gltf.animations[0].samplers} == {
        "LINEAR"}
    rotations = np.frombuffer(gltf.binary_blob() if binary else blob, "<f4", offset=gltf.bufferViews[
        gltf.accessors[gltf.animations[0].samplers[1].output].bufferView].byteOffset, count=4 * len(poses))
    np.testing.assert_allclose(trs(animation["translation"], rotations.reshape(-1, 4)), expected, atol=1e-6)
    # Consecutive quaternions on the same side: interpolation turns the short way.
    assert (np.einsum("ij,ij->i", rotations.reshape(-1, 4)[1:], rotations.reshape(-1, 4)[:-1]) > 0).all()
    # Reader 3: trimesh, the camera node at rest (frame 0) and its fov.
    import trimesh

    loaded = trimesh.load(trimesh.util.wrap_as_stream(data), file_type="glb" if binary else "gltf", force="scene")
    np.testing.assert_allclose(loaded.camera_transform, expected[0], atol=1e-6)
    assert loaded.camera.fov[1] == pytest.approx(poses.fov[0], abs=1e-4)


def test_gltf_constant_fov_has_no_pointer_animation():
    poses = shot_poses(_shot(fov=False))
    document, blob = raw_gltf(gltf_bytes(poses, width=320, height=180, fps=12.0, near=0.1, far=50.0))
    assert set(_animation(document, blob)) == {"times", "translation", "rotation"}
    assert "extensionsUsed" not in document


def test_gltf_with_scene_holds_the_meshes_turned_to_y_up():
    import trimesh

    up = (0.0, 0.0, 1.0)
    poses = shot_poses(_shot(up=up))
    meshes = scene_meshes("shapes")
    # The shapes built-in is y-up; film it as if it were z-up: the glTF turns it by Z_TO_Y like the camera.
    data = gltf_bytes(poses, width=320, height=180, fps=12.0, near=0.1, far=50.0, up=up, scene=meshes)
    loaded = trimesh.load(trimesh.util.wrap_as_stream(data), file_type="glb", force="scene")
    assert len(loaded.geometry) == len(meshes.geometry)
    corners = trimesh.bounds.corners(meshes.bounds) @ Z_TO_Y[:3, :3].T
    np.testing.assert_allclose(loaded.bounds, [corners.min(axis=0), corners.max(axis=0)], atol=1e-5)
    np.testing.assert_allclose(loaded.camera_transform, Z_TO_Y @ poses.camera_to_world[0], atol=1e-6)


@needs_validator
@pytest.mark.parametrize("scene", [False, True])
def test_khronos_validator_finds_nothing(scene):
    poses = shot_poses(_shot())
    for binary in (True, False):
        data = gltf_bytes(poses, width=320, height=180, fps=12.0, near=0.1, far=50.0, binary=binary,
                          scene=scene_meshes("shapes") if scene else None,
                          objects={"red cube": _moving_cube(len(poses))} if scene else None)
        report = validate(data)
        assert (report["numErrors"], report["numWarnings"], report["numHints"]) == (0, 0, 0), report["messages"]
        # The one info: the validator's support for KHR_animation_pointer is incomplete.
        assert [m["code"] for m in report["messages"]] == ["INCOMPLETE_EXTENSION_SUPPORT"]


def _run_blender(text: str, monkeypatch) -> object:
    bpy, mathutils = fake_bpy.modules()
    monkeypatch.setitem(sys.modules, "bpy", bpy)
    monkeypatch.setitem(sys.modules, "mathutils", mathutils)
    exec(compile(text, "shot.py", "exec"), {"__name__": "__main__"})
    return bpy


@pytest.mark.parametrize("up", [(0.0, 1.0, 0.0), (0.0, 0.0, 1.0)])
def test_blender_script_keys_every_frame(up, monkeypatch):
    shot = _shot(up=up)
    poses = shot_poses(shot)
    bpy = _run_blender(blender_script(poses, width=320, height=180, fps=12.0, near=0.1, far=50.0, up=up), monkeypatch)
    scene, camera, data = bpy.context.scene, bpy.created["object"], bpy.created["camera"]
    render = scene.render
    assert (render.resolution_x, render.resolution_y, render.resolution_percentage) == (320, 180, 100)
    assert render.fps / render.fps_base == pytest.approx(12.0)
    assert (scene.frame_start, scene.frame_end) == (0, len(poses) - 1)
    assert scene.camera is camera and ("link", camera) in bpy.log and bpy.log[-1] == ("frame_set", 0)
    assert (data.sensor_fit, data.lens_unit, data.clip_start, data.clip_end) == ("VERTICAL", "FOV", 0.1, 50.0)
    assert camera.rotation_mode == "QUATERNION"
    assert camera.interpolations() == data.interpolations() == {"LINEAR"}  # keys are LINEAR between frames
    keys = {(path, frame): value for path, frame, value in camera.keys}
    frames = range(len(poses))
    assert sorted(keys) == sorted([("location", f) for f in frames] + [("rotation_quaternion", f) for f in frames])
    quats = np.array([keys["rotation_quaternion", f] for f in frames])  # w, x, y, z
    keyed = trs(np.array([keys["location", f] for f in frames]), np.roll(quats, -1, axis=1))
    world = np.eye(4) if up[2] == 1 else Y_TO_Z
    np.testing.assert_allclose(keyed, world @ poses.camera_to_world, atol=1e-12)
    assert (np.einsum("ij,ij->i", quats[1:], quats[:-1]) > 0).all()  # made compatible: no flips between keys
    lens = {frame: value for path, frame, value in data.keys if path == "lens"}
    assert sorted(lens) == list(frames)
    np.testing.assert_allclose([2 * np.degrees(np.arctan(12.0 / lens[f])) for f in frames], poses.fov, atol=1e-9)


def test_blender_script_keeps_a_constant_fov_unkeyed(monkeypatch):
    poses = shot_poses(_shot(fov=False))
    text = blender_script(poses, width=320, height=180, fps=29.97, near=0.1, far=50.0)
    bpy = _run_blender(text, monkeypatch)
    data, render = bpy.created["camera"], bpy.context.scene.render
    assert data.keys == [] and math.degrees(data.angle_y) == pytest.approx(50.0)
    assert (render.fps, render.fps / render.fps_base) == (30, pytest.approx(29.97))


@pytest.mark.parametrize("camera", [{"shutter": 0.5}, {"aperture": 0.2}, {"f_stop": 1.4, "sensor_height": 36.0},
                                    {"aperture": 0.1, "focus": 3.5}, {}])
def test_blender_script_carries_the_shutter_and_the_lens(camera, tmp_path: Path, monkeypatch):
    """Motion blur with the spec's shutter, centred on the frame; depth of field keyed on every frame: the focus
    distance (the look-at point's along the view, or the spec's) and the f-stop at which Cycles opens the
    spec's aperture (diameter = lens mm / 1000 / f-stop Blender units), the spec's own f-stop when it gives one."""
    spec = tmp_path / "shot.toml"
    spec.write_text(to_toml(spec_dict({"closed": False, **AROUND}, camera=camera,
                                      output={"width": 64, "height": 48, "fps": 12.0, "duration": 1.0})))
    assert cli(["poses", str(spec), "-o", str(tmp_path / "shot.py")]) == 0
    poses = shot_poses(load_spec(spec))
    bpy = _run_blender((tmp_path / "shot.py").read_text(), monkeypatch)
    render, data = bpy.context.scene.render, bpy.created["camera"]
    blurred = getattr(render, "use_motion_blur", False)
    assert blurred == ("shutter" in camera)
    if blurred:
        assert (render.motion_blur_shutter, render.motion_blur_position) == (0.5, "CENTER")
    assert data.sensor_height == camera.get("sensor_height", 24.0)
    assert data.dof.use_dof == ("aperture" in camera or "f_stop" in camera)
    keys = {(path, frame): float(value) for path, frame, value in data.keys}
    if not data.dof.use_dof:
        assert not any(path.startswith("dof.") for path, _ in keys)
        return
    frames = range(len(poses))
    focus = np.array([keys["dof.focus_distance", f] for f in frames])
    f_stop = np.array([keys["dof.aperture_fstop", f] for f in frames])
    forward = -poses.camera_to_world[:, :3, 2]
    expected = np.full(len(poses), camera["focus"]) if "focus" in camera else np.einsum(
        "ij,ij->i", poses.look_at - poses.position, forward)
    np.testing.assert_allclose(focus, expected, rtol=1e-12)
    lens = data.sensor_height / 2 / np.tan(np.radians(poses.fov) / 2)  # mm, as Blender derives it from the fov
    if "f_stop" in camera:
        np.testing.assert_allclose(f_stop, 1.4, rtol=1e-12)
    else:
        np.testing.assert_allclose(lens / 1000 / f_stop, camera["aperture"], rtol=1e-12)
    assert data.interpolations() == {"LINEAR"}


def test_open3d_trajectory_projects_like_the_camera():
    shot = _shot()
    poses = shot_poses(shot)
    trajectory = json.loads(json.dumps(open3d_trajectory(poses, width=320, height=180)))
    assert trajectory["class_name"] == "PinholeCameraTrajectory" and len(trajectory["parameters"]) == len(poses)
    for k in (0, 7, 23):
        entry = trajectory["parameters"][k]
        extrinsic = np.reshape(entry["extrinsic"], (4, 4), order="F")  # Eigen stores column-major
        intrinsic = np.reshape(entry["intrinsic"]["intrinsic_matrix"], (3, 3), order="F")
        assert (entry["intrinsic"]["width"], entry["intrinsic"]["height"]) == (320, 180)
        assert intrinsic[2].tolist() == [0, 0, 1] and intrinsic[0, 1] == 0
        # A point 3 units ahead, 0.4 right and 0.25 up of the camera lands where the fov says (OpenCV pixels:
        # centres at integers, so the image centre is at (159.5, 89.5)).
        right, up, back = poses.camera_to_world[k, :3, :3].T
        point = poses.position[k] - 3 * back + 0.4 * right + 0.25 * up
        u, v, w = intrinsic @ (extrinsic @ [*point, 1.0])[:3]
        focal = 90 / math.tan(math.radians(poses.fov[k]) / 2)
        assert (u / w, v / w) == (pytest.approx(159.5 + focal * 0.4 / 3), pytest.approx(89.5 - focal * 0.25 / 3))


def test_poses_cli_writes_each_format(tmp_path: Path, monkeypatch):
    spec = tmp_path / "shot.toml"
    spec.write_text('[scene]\nbuiltin = "shapes"\n[output]\nwidth = 64\nheight = 48\nfps = 5\nduration = 1\n'
                    '[path]\ntarget = [0, 0.5, 0]\n[path.position]\nkeys = [[4, 1.6, 0], [0, 2, 4]]\n')
    assert cli(["poses", str(spec), "-o", str(tmp_path / "cam.glb")]) == 0
    assert cli(["poses", str(spec), "-o", str(tmp_path / "cam.gltf"), "--with-scene"]) == 0
    assert cli(["poses", str(spec), "-o", str(tmp_path / "shot.py")]) == 0
    assert cli(["poses", str(spec), "-o", str(tmp_path / "o3d.json"), "--format", "open3d"]) == 0
    assert (tmp_path / "cam.glb").read_bytes()[:4] == b"glTF"
    document, _ = raw_gltf((tmp_path / "cam.gltf").read_bytes())
    assert len(document["meshes"]) == 5 and document["nodes"][-1]["camera"] == 0
    _run_blender((tmp_path / "shot.py").read_text(), monkeypatch)
    assert len(json.loads((tmp_path / "o3d.json").read_text())["parameters"]) == 5
    assert cli(["poses", str(spec), "-o", str(tmp_path / "x.json"), "--with-scene"]) == 2
    assert not (tmp_path / "x.json").exists()


BPY_PYTHON = Path(os.environ.get("FLYTHROUGH_BPY_PYTHON", Path(__file__).parents[1] / ".venv" / "bpy" / "bin" /
                                 "python"))


@pytest.mark.skipif(not BPY_PYTHON.exists(), reason=f"no Python with Blender's bpy module at {BPY_PYTHON} "
                                                    f"(python3 -m venv .venv/bpy && .venv/bpy/bin/pip install bpy)")
def test_blender_script_in_real_blender(tmp_path: Path):
    """The same script in Blender itself (bpy from PyPI): every frame's camera, the fov, and LINEAR keys."""
    poses = shot_poses(_shot())
    script = tmp_path / "shot.py"
    script.write_text(blender_script(poses, width=320, height=180, fps=12.0, near=0.1, far=50.0))
    result = subprocess.run([str(BPY_PYTHON), str(Path(__file__).parent / "data" / "blender" / "read_back.py"),
                             str(script)], capture_output=True, text=True, timeout=300, check=True)
    line = next(line for line in result.stdout.splitlines() if line.startswith("READ-BACK "))
    found = json.loads(line.removeprefix("READ-BACK "))
    assert found["fps"] == pytest.approx(12.0) and found["range"] == [0, len(poses) - 1]
    assert found["size"] == [320, 180, 100] and found["sensor_fit"] == "VERTICAL"
    assert found["rotation_mode"] == "QUATERNION" and found["clip"] == pytest.approx([0.1, 50.0])
    expected = Y_TO_Z @ poses.camera_to_world
    np.testing.assert_allclose([f["matrix"] for f in found["frames"]], expected, atol=2e-6)  # Blender: float32
    np.testing.assert_allclose([f["fov"] for f in found["frames"]], poses.fov, atol=1e-4)
    # Half-way between frames 0 and 1 the position is the midpoint: the keys interpolate linearly.
    np.testing.assert_allclose(np.asarray(found["half"])[:3, 3], (expected[0, :3, 3] + expected[1, :3, 3]) / 2,
                               atol=2e-6)


@pytest.mark.skipif(not BPY_PYTHON.exists(), reason=f"no Python with Blender's bpy module at {BPY_PYTHON}")
def test_blender_takes_the_shutter_and_the_lens(tmp_path: Path):
    """Real Blender accepts the motion blur and the keyed depth of field: at every frame the aperture Cycles
    opens (lens mm / 1000 / f-stop) is the spec's and the focus is on the look-at point."""
    spec = tmp_path / "shot.toml"
    spec.write_text(to_toml(spec_dict({"closed": False, **AROUND}, camera={"shutter": 0.5, "aperture": 0.2},
                                      output={"width": 64, "height": 48, "fps": 12.0, "duration": 1.0})))
    assert cli(["poses", str(spec), "-o", str(tmp_path / "shot.py")]) == 0
    poses = shot_poses(load_spec(spec))
    result = subprocess.run([str(BPY_PYTHON), str(Path(__file__).parent / "data" / "blender" / "read_back.py"),
                             str(tmp_path / "shot.py")], capture_output=True, text=True, timeout=300, check=True)
    found = json.loads(next(line for line in result.stdout.splitlines() if line.startswith("READ-BACK "))[10:])
    assert found["motion_blur"] == [True, 0.5, "CENTER"] and found["dof"] is True
    frames = found["frames"]
    np.testing.assert_allclose([f["lens"] / 1000 / f["f_stop"] for f in frames], 0.2, rtol=1e-5)  # float32
    forward = -poses.camera_to_world[:, :3, 2]
    np.testing.assert_allclose([f["focus"] for f in frames],
                               np.einsum("ij,ij->i", poses.look_at - poses.position, forward), rtol=1e-5)


@pytest.mark.skipif(not BPY_PYTHON.exists(), reason=f"no Python with Blender's bpy module at {BPY_PYTHON}")
def test_blender_imports_the_gltf_scene_and_camera_frame_for_frame(tmp_path: Path):
    """Blender's own glTF importer at the shot's fps: the 5 meshes and the camera, flythrough's frame k on frame k
    (turned to Blender's +Z up as the importer turns glTF's +Y up), the fov animated, a moving object moving."""
    poses = shot_poses(_shot())
    moving = _moving_cube(len(poses))
    path = tmp_path / "shot.glb"
    path.write_bytes(gltf_bytes(poses, width=320, height=180, fps=12.0, near=0.1, far=50.0,
                                scene=scene_meshes("shapes"), objects={"red cube": moving}))
    result = subprocess.run([str(BPY_PYTHON), str(Path(__file__).parent / "data" / "blender" / "import_gltf.py"),
                             str(path), "12", str(len(poses)), "red cube"], capture_output=True, text=True,
                            timeout=300, check=True)
    found = json.loads(next(line for line in result.stdout.splitlines() if line.startswith("READ-BACK "))[10:])
    assert (found["meshes"], found["cameras"]) == (5, 1)
    np.testing.assert_allclose([f["matrix"] for f in found["frames"]], Y_TO_Z @ poses.camera_to_world, atol=1e-5)
    np.testing.assert_allclose([f["fov"] for f in found["frames"]], poses.fov, atol=1e-3)
    # Blender's importer turns a mesh node by (x, y, z) -> (x, -z, y) as it turns the world.
    np.testing.assert_allclose([f["object"] for f in found["frames"]], Y_TO_Z @ moving @ Z_TO_Y, atol=1e-5)


def _moving_cube(count: int) -> np.ndarray:
    """(count, 4, 4) world transforms: the red cube slides along x, turns about y and grows."""
    k = np.arange(count)
    transforms = np.tile(np.eye(4), (count, 1, 1))
    turn = Rotation.from_euler("y", 10.0 * k[:, None], degrees=True).as_matrix()
    transforms[:, :3, :3] = turn * (1 + 0.02 * k)[:, None, None]
    transforms[:, :3, 3] = np.column_stack([0.1 * k, np.zeros(count), np.zeros(count)])
    return transforms


@pytest.mark.parametrize("up", [(0.0, 1.0, 0.0), (0.0, 0.0, 1.0)])
def test_gltf_animates_moving_objects_as_nodes(up):
    poses = shot_poses(_shot(up=up))
    moving = _moving_cube(len(poses))
    data = gltf_bytes(poses, width=320, height=180, fps=12.0, near=0.1, far=50.0, up=up,
                      scene=scene_meshes("shapes"), objects={"red cube": moving})
    document, blob = raw_gltf(data)
    times, world = keyed(document, blob, node_index(document, "red cube"))
    assert times == pytest.approx(np.arange(len(poses)) / 12.0)
    turn = Z_TO_Y if up[2] == 1 else np.eye(4)
    np.testing.assert_allclose(world, turn @ moving, atol=1e-5)
    with pytest.raises(InputError, match="object 'no such' is not a node of the scene"):
        gltf_bytes(poses, width=320, height=180, fps=12.0, near=0.1, far=50.0, scene=scene_meshes("shapes"),
                   objects={"no such": moving})


def _ortho_shot(heights):
    """The path round the origin through an orthographic camera, its height keyed (a list) or fixed (a number)."""
    path = {key: value for key, value in AROUND.items() if key != "fov"}
    camera = {"projection": "orthographic"}
    if isinstance(heights, list):
        path["ortho_height"] = {"kind": "linear", "keys": heights}
    else:
        camera["ortho_height"] = heights
    return shot(path, camera=camera, output={"width": 320, "height": 180, "fps": 12.0, "duration": 2.0},
                source=SOURCE)


@pytest.mark.parametrize("heights", [3.0, [2.0, 3.0, 4.0, 6.0]], ids=["fixed", "keyed"])
def test_an_orthographic_shot_exports_a_gltf_orthographic_camera(heights):
    """glTF's xmag and ymag are half the frame's width and height in scene units: ymag = ortho_height / 2."""
    from flythrough.run.pipeline import produce

    production = produce(_ortho_shot(heights))
    data = gltf_bytes(production.poses, width=320, height=180, fps=12.0, near=0.1, far=50.0,
                      lens=production.lens, ortho_height=production.ortho_height)
    document, blob = raw_gltf(data)
    camera = document["cameras"][0]
    assert camera["type"] == "orthographic" and "perspective" not in camera
    expected = production.ortho_height / 2
    assert camera["orthographic"]["ymag"] == pytest.approx(expected[0], rel=1e-6)
    assert camera["orthographic"]["xmag"] == pytest.approx(expected[0] * 320 / 180, rel=1e-6)
    animation = _animation(document, blob)
    if isinstance(heights, list):
        np.testing.assert_allclose(animation["/cameras/0/orthographic/ymag"][:, 0], expected, rtol=1e-6)
        np.testing.assert_allclose(animation["/cameras/0/orthographic/xmag"][:, 0], expected * 320 / 180, rtol=1e-6)
    else:
        assert not any(name.startswith("/cameras") for name in animation)


@needs_validator
def test_an_orthographic_gltf_is_valid():
    from flythrough.run.pipeline import produce

    production = produce(_ortho_shot([2.0, 3.0, 4.0, 6.0]))
    report = validate(gltf_bytes(production.poses, width=320, height=180, fps=12.0, near=0.1, far=50.0,
                                 lens=production.lens, ortho_height=production.ortho_height))
    assert (report["numErrors"], report["numWarnings"]) == (0, 0), report["messages"]


def test_a_panorama_exports_as_a_perspective_camera_with_a_note():
    from flythrough.run.pipeline import produce

    path = {key: value for key, value in AROUND.items() if key != "fov"}
    production = produce(shot(path, camera={"projection": "equirectangular"}, source=SOURCE,
                              output={"width": 512, "height": 256, "fps": 12.0, "duration": 2.0}))
    document, _ = raw_gltf(gltf_bytes(production.poses, width=512, height=256, fps=12.0, near=0.1, far=50.0,
                                       lens=production.lens))
    camera = document["cameras"][0]
    assert camera["type"] == "perspective" and camera["perspective"]["yfov"] == pytest.approx(math.pi / 2)
    assert camera["extras"]["flythrough"]["projection"] == "equirectangular"
    assert camera["extras"]["flythrough"]["note"].startswith("glTF has no camera of this projection")


def _lens_spec(folder: Path, camera: str, *, width: int = 64) -> Path:
    spec = folder / "lens.toml"
    spec.write_text(f'[scene]\nbuiltin = "shapes"\n[output]\nwidth = {width}\nheight = 32\nfps = 5\nduration = 1\n'
                    f'[camera]\n{camera}\n[path]\ntarget = [0, 0.5, 0]\n[path.position]\n'
                    'keys = [[4, 1.6, 0], [0, 2, 4]]\n')
    return spec


@pytest.mark.parametrize("kind", ["csv", "blender", "open3d"])
@pytest.mark.parametrize("camera, message", [
    ('projection = "equirectangular"', "camera.projection: --format {kind} holds pinhole cameras only"),
    ('projection = "orthographic"\northo_height = 2.0', "not projection = 'orthographic'; use --format json or gltf"),
    ("distortion = [0.1, 0.0, 0.0, 0.0]", "camera.distortion: --format {kind} holds pinhole cameras only ("),
])
def test_a_pose_format_that_holds_pinholes_only_refuses_another_lens(tmp_path: Path, capsys, kind, camera, message):
    spec = _lens_spec(tmp_path, camera)
    out = tmp_path / "poses.out"
    assert cli(["poses", str(spec), "-o", str(out), "--format", kind]) == 2
    err = capsys.readouterr().err
    assert message.format(kind=kind) in err and "Traceback" not in err and not out.exists()


def test_the_pose_table_holds_the_lens(tmp_path: Path):
    """JSON poses: the lens block, an orthographic frame's height and no fov where there is no vertical fov."""
    spec = _lens_spec(tmp_path, 'projection = "orthographic"\northo_height = 2.5')
    assert cli(["poses", str(spec), "-o", str(tmp_path / "ortho.json")]) == 0
    table = json.loads((tmp_path / "ortho.json").read_text())
    assert table["lens"] == {"projection": "orthographic"}
    assert [frame["ortho_height"] for frame in table["frames"]] == [2.5] * 5
    assert not any("fov" in frame for frame in table["frames"])
    spec = _lens_spec(tmp_path, 'projection = "equirectangular"\nstereo = "top-bottom"', width=32)
    assert cli(["poses", str(spec), "-o", str(tmp_path / "pano.json")]) == 0
    table = json.loads((tmp_path / "pano.json").read_text())
    assert table["lens"] == {"projection": "equirectangular", "stereo": "top-bottom", "ipd": 0.064}
    assert not any("fov" in frame or "ortho_height" in frame for frame in table["frames"])
    spec = _lens_spec(tmp_path, "fov = 40.0\ndistortion = [0.1, 0.0, 0.0, 0.0]")
    assert cli(["poses", str(spec), "-o", str(tmp_path / "bent.json")]) == 0
    table = json.loads((tmp_path / "bent.json").read_text())
    assert table["lens"] == {"projection": "perspective", "distortion": [0.1, 0.0, 0.0, 0.0]}
    assert [frame["fov"] for frame in table["frames"]] == [40.0] * 5

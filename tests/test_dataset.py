"""Training datasets (render --dataset): transforms.json read back independently. Intrinsics and matrices project
scene points onto the pixels that show them, depth equals the analytic distance to a plane (1 mm), normals the
plane's, masks' ids match the legend and the scene's objects; splits are deterministic; reruns resume."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import trimesh
from factory import write_spec
from PIL import Image
from render_helpers import MESHES, needs_gl, needs_meshes

from flythrough.cli import main
from flythrough.errors import InputError
from flythrough.export.choices import parse_split
from flythrough.export.dataset import (
    depth_unit,
    intrinsics,
    point_cloud_ply,
    split_frames,
    transforms,
)
from flythrough.scene.load import scene_meshes

pytestmark = needs_gl

# The tilted plane: through (0, 0, -4), normal (0, sin 30°, cos 30°) (facing the camera at the origin, y up).
PLANE_POINT = np.array([0.0, 0.0, -4.0])
PLANE_NORMAL = np.array([0.0, math.sin(math.radians(30)), math.cos(math.radians(30))])


def _plane_mesh(path: Path) -> Path:
    e1 = np.array([1.0, 0.0, 0.0])
    e2 = np.cross(PLANE_NORMAL, e1)
    corners = [PLANE_POINT + 10 * (a * e1 + b * e2) for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    mesh = trimesh.Trimesh(vertices=corners, faces=[[0, 1, 2], [0, 2, 3]], process=False)
    assert np.allclose(mesh.face_normals, PLANE_NORMAL)
    mesh.export(path)
    return path


def _spec(path: Path, scene: str, *, fov: str = "", frames: int = 4) -> Path:
    """A spec file at ``path``: the ``scene`` table's line, a short pan at the plane, ``fov`` lines of [path]."""
    return write_spec(path.parent, f'[scene]\n{scene}\n[output]\nwidth = 96\nheight = 64\nfps = 4\n'
                      f'frames = {frames}\n[path]\ntarget = [0, 0.3, -4]\n{fov}[path.position]\n'
                      'keys = [[0, 0.5, 0.5], [0.6, 0.9, 0.7]]\n', name=path.name)


def _rays(data: dict, frame: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Origin (3,), unit directions (h, w, 3) and the view axis (3,) of every pixel centre in the spec's world,
    from the file alone: intrinsics (top level or per frame), transform_matrix and applied_transform."""
    fl_x, fl_y = (frame.get(k, data.get(k)) for k in ("fl_x", "fl_y"))
    u, v = np.meshgrid(np.arange(data["w"]) + 0.5, np.arange(data["h"]) + 0.5)
    camera = np.stack([(u - data["cx"]) / fl_x, -(v - data["cy"]) / fl_y, -np.ones_like(u)], axis=-1)
    applied = np.vstack([data["applied_transform"], [0, 0, 0, 1]])
    pose = np.linalg.inv(applied) @ np.asarray(frame["transform_matrix"])
    directions = camera @ pose[:3, :3].T
    return pose[:3, 3], directions / np.linalg.norm(directions, axis=-1, keepdims=True), -pose[:3, 2]


def _nerfstudio_depth(path: Path) -> np.ndarray:
    """A depth file as nerfstudio loads it with its defaults (data_utils.get_depth_image_from_path, scale 1e-3:
    float32 of np.load, or the 16-bit image's counts)."""
    counts = np.load(path) if path.suffix == ".npy" else np.asarray(Image.open(path))
    return counts.astype(np.float32) * 1e-3


@pytest.fixture(scope="module")
def plane_sets(tmp_path_factory) -> dict[str, Path]:
    """The plane filmed as a nerfstudio set with 16-bit PNG z-depth and PNG normals, and with the default .npy
    depth (ray distance) and .npy normals."""
    folder = tmp_path_factory.mktemp("plane")
    spec = _spec(folder / "plane.toml", f'mesh = "{_plane_mesh(folder / "plane.ply").name}"')
    sets = {}
    for kind, depth, normals in (("z", ["png"], "png"), ("ray", [], "npy")):
        out = folder / kind
        assert main(["render", str(spec), "-o", str(out), "--quiet", "--dataset", "nerfstudio", "--depth", *depth,
                     "--depth-kind", kind, "--normals", normals, "--masks"]) == 0
        sets[kind] = out
    return sets


@pytest.mark.parametrize("kind", ["z", "ray"])
def test_depth_is_the_analytic_distance_to_the_plane(plane_sets, kind):
    out = plane_sets[kind]
    data = json.loads((out / "transforms.json").read_text())
    assert data["camera_model"] == "OPENCV" and data["depth_unit_scale_factor"] == 1e-3
    assert kind in data["flythrough"]["depth"] or (kind == "z" and "z-depth" in data["flythrough"]["depth"])
    for frame in data["frames"]:
        origin, directions, axis = _rays(data, frame)
        distance = ((PLANE_POINT - origin) @ PLANE_NORMAL) / (directions @ PLANE_NORMAL)  # along each unit ray
        expected = distance if kind == "ray" else distance * (directions @ axis)
        depth = _nerfstudio_depth(out / frame["depth_file_path"])
        assert (depth > 0).all()  # the plane fills the view
        assert np.abs(depth - expected).max() < 1e-3  # 1 mm, in scene units of metres


def test_normals_are_the_planes_in_the_files_world(plane_sets):
    for kind, tolerance in (("z", 1 / 127.5), ("ray", 1e-6)):
        out = plane_sets[kind]
        data = json.loads((out / "transforms.json").read_text())
        turn = np.asarray(data["applied_transform"])[:, :3]
        expected = turn @ PLANE_NORMAL  # y up -> z up: (0, -cos 30°, sin 30°)
        np.testing.assert_allclose(expected, [0, -math.cos(math.radians(30)), math.sin(math.radians(30))],
                                   atol=1e-15)
        path = out / data["frames"][2]["normal_path"]
        if path.suffix == ".npy":
            normal = np.load(path)
        else:
            normal = np.asarray(Image.open(path)).astype(np.float64) / 127.5 - 1.0
        assert normal.shape == (64, 96, 3)
        assert np.abs(normal - expected).max() <= tolerance + 1e-9


def test_plane_masks_are_one_instance_and_the_legend_names_it(plane_sets):
    out = plane_sets["z"]
    legend = json.loads((out / "masks" / "legend.json").read_text())
    (node,) = scene_meshes(out.parent / "plane.ply").graph.nodes_geometry
    assert legend == {"0": "background", "1": node}
    mask = np.asarray(Image.open(out / "masks" / "frame_000000.png"))
    assert mask.dtype == np.uint8 and (mask == 1).all()


@pytest.fixture(scope="module")
def shapes_set(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("shapes")
    spec = folder / "shapes.toml"
    spec.write_text('[scene]\nbuiltin = "shapes"\n[output]\nwidth = 160\nheight = 120\nfps = 4\nframes = 5\n'
                    '[path]\ntarget = [0, 0.4, 0]\n[path.position]\nkeys = [[4, 3, 3], [-1, 3.5, 4.5]]\n'
                    '[path.fov]\nkind = "linear"\nkeys = [50, 40]\n')
    assert main(["render", str(spec), "-o", str(folder / "out"), "--quiet", "--dataset", "nerfstudio", "--depth",
                 "--masks", "--split", "0.6,0.2,0.2", "--points", "3000"]) == 0
    return folder / "out"


def test_intrinsics_project_scene_points_onto_the_pixels_showing_them(shapes_set):
    data = json.loads((shapes_set / "transforms.json").read_text())
    assert "fl_x" not in data and all("fl_x" in frame for frame in data["frames"])  # the fov varies
    applied = np.vstack([data["applied_transform"], [0, 0, 0, 1]])
    # The centres of the red box's and the blue cylinder's top faces, in the spec's world.
    for point, colour in (([-1.5, 1.0, 0.0], 0), ([1.5, 1.2, 0.0], 2)):
        hits = 0
        for frame in data["frames"]:
            world_to_camera = np.linalg.inv(np.asarray(frame["transform_matrix"]))
            x, y, z = (world_to_camera @ applied @ [*point, 1.0])[:3]
            u, v = data["cx"] + frame["fl_x"] * x / -z, data["cy"] - frame["fl_y"] * y / -z
            image = np.asarray(Image.open(shapes_set / frame["file_path"])).astype(int)
            depth = _nerfstudio_depth(shapes_set / frame["depth_file_path"])
            pixel = image[int(v), int(u)]
            if depth[int(v), int(u)] == pytest.approx(-z, abs=0.1):  # visible there (not behind another object)
                hits += 1
                assert pixel[colour] > 120 and pixel[colour] > 1.6 * np.delete(pixel, colour).max(), (point, pixel)
        assert hits >= 3


def test_mask_ids_match_the_legend_and_the_objects(shapes_set):
    legend = json.loads((shapes_set / "masks" / "legend.json").read_text())
    meshes = scene_meshes("shapes")
    assert legend == {"0": "background", **{str(i + 1): n for i, n in enumerate(meshes.graph.nodes_geometry)}}
    data = json.loads((shapes_set / "transforms.json").read_text())
    frame = data["frames"][0]
    mask = np.asarray(Image.open(shapes_set / frame["mask_path"]))
    image = np.asarray(Image.open(shapes_set / frame["file_path"])).astype(float)
    depth = _nerfstudio_depth(shapes_set / frame["depth_file_path"])
    assert set(np.unique(mask)) <= {int(k) for k in legend}
    assert ((mask == 0) == (depth == 0)).all()  # background: no id, no depth
    for key, name in legend.items():
        if key == "0" or not (mask == int(key)).any():
            continue
        base = meshes.geometry[meshes.graph[name][1]].visual.vertex_colors[0, :3].astype(float)
        seen = image[mask == int(key)].mean(axis=0)
        # The lit colour of the pixels with this id has the hue of that node's own colour.
        if np.ptp(base) > 10:  # not the grey ground
            assert np.corrcoef(seen, base)[0, 1] > 0.9, (name, seen, base)


def test_split_lists_every_frame_once(shapes_set):
    data = json.loads((shapes_set / "transforms.json").read_text())
    parts = [data[f"{name}_filenames"] for name in ("train", "val", "test")]
    assert [len(p) for p in parts] == [3, 1, 1]
    assert sorted(name for part in parts for name in part) == sorted(frame["file_path"] for frame in data["frames"])


def test_seed_points_lie_on_the_surfaces_with_their_colours(shapes_set):
    data = json.loads((shapes_set / "transforms.json").read_text())
    cloud = trimesh.load(shapes_set / data["ply_file_path"])
    assert data["ply_file_path"] == "sparse_pc.ply" and cloud.vertices.shape == (3000, 3)
    turn = np.asarray(data["applied_transform"])[:, :3]
    points = cloud.vertices @ turn  # back to the spec's world (turn is a rotation)
    meshes = scene_meshes("shapes")
    surface = meshes.to_geometry() if hasattr(meshes, "to_geometry") else meshes.dump(concatenate=True)
    # Each point lies on some triangle: within 1e-5 of its plane and inside it (barycentric coordinates >= 0).
    a, b, c = (surface.triangles[:, k] for k in range(3))
    normal = np.cross(b - a, c - a)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    offset = points[:, None, :] - a[None]
    height = np.abs(np.einsum("ptc,tc->pt", offset, normal))
    flat = offset - np.einsum("pt,tc->ptc", np.einsum("ptc,tc->pt", offset, normal), normal)
    e0, e1 = b - a, c - a
    d00, d01, d11 = (e0 * e0).sum(1), (e0 * e1).sum(1), (e1 * e1).sum(1)
    d20, d21 = np.einsum("ptc,tc->pt", flat, e0), np.einsum("ptc,tc->pt", flat, e1)
    v = (d11 * d20 - d01 * d21) / (d00 * d11 - d01**2)
    w = (d00 * d21 - d01 * d20) / (d00 * d11 - d01**2)
    on = (height < 1e-5) & (v >= -1e-6) & (w >= -1e-6) & (v + w <= 1 + 1e-6)
    assert on.any(axis=1).all()
    # On the red box's sides and top (its bottom sits on the grey ground): the box's own colour.
    red = (np.abs(points - [-1.5, 0.5, 0.0]) <= 0.5 + 1e-6).all(axis=1) & (points[:, 1] > 0.01)
    assert red.sum() > 10 and (np.asarray(cloud.colors)[red, :3] == [220, 30, 30]).all()


@needs_meshes
def test_seed_points_take_the_texture_colours():
    """The Duck's PBR base-colour texture: yellow body, orange beak; none of trimesh's placeholder grey."""
    cloud = trimesh.load(trimesh.util.wrap_as_stream(point_cloud_ply(scene_meshes(MESHES / "Duck.glb"), 2000,
                                                                     up=(0, 1, 0))), file_type="ply")
    colours = np.asarray(cloud.colors)[:, :3].astype(int)
    yellow = (colours[:, 0] > 200) & (colours[:, 1] > 150) & (colours[:, 2] < 80)
    assert yellow.mean() > 0.5 and not (colours == 102).all(axis=1).any()


def test_seed_points_colour_parts_without_uvs_from_their_material(tmp_path: Path):
    """A glTF part with a base-colour factor and no UVs (a truck's windows) beside a vertex-coloured one."""
    from trimesh.visual import TextureVisuals
    from trimesh.visual.material import PBRMaterial

    window = trimesh.creation.box(extents=(1, 1, 1))
    window.visual = TextureVisuals(material=PBRMaterial(baseColorFactor=[40, 90, 200, 255]))
    body = trimesh.creation.box(extents=(1, 1, 1)).apply_translation([3, 0, 0])
    body.visual.vertex_colors = [200, 20, 20, 255]
    trimesh.Scene([window, body]).export(tmp_path / "truck.glb")
    cloud = trimesh.load(trimesh.util.wrap_as_stream(point_cloud_ply(scene_meshes(tmp_path / "truck.glb"), 400,
                                                                     up=(0, 0, 1))), file_type="ply")
    points, colours = np.asarray(cloud.vertices), np.asarray(cloud.colors)[:, :3]
    on_window = points[:, 0] < 1.5
    assert 100 < on_window.sum() < 300
    assert (colours[on_window] == [40, 90, 200]).all() and (colours[~on_window] == [200, 20, 20]).all()


def test_split_is_deterministic_exact_and_spread():
    train, val, test = split_frames(range(100), (0.8, 0.1, 0.1))
    assert (len(train), len(val), len(test)) == (80, 10, 10)
    assert sorted(train + val + test) == list(range(100))
    assert (train, val, test) == split_frames(list(reversed(range(100))), (0.8, 0.1, 0.1))
    assert max(np.diff(val)) < 20 and max(np.diff(test)) < 20  # spread over the shot, not one block
    assert parse_split("0.8, 0.1,0.1") == (0.8, 0.1, 0.1)
    for bad in ("0.8,0.1", "0.8,0.3,0.1", "a,b,c", "1.2,-0.1,-0.1"):
        with pytest.raises(InputError, match="--split"):
            parse_split(bad)


def test_intrinsics_and_units():
    values = intrinsics(640, 480, 60.0)
    assert values["fl_y"] == pytest.approx(240 / math.tan(math.radians(30))) and values["fl_x"] == values["fl_y"]
    assert (values["cx"], values["cy"]) == (320, 240)
    assert values["camera_angle_x"] == pytest.approx(2 * math.atan(320 / values["fl_x"]))
    assert values["camera_angle_y"] == pytest.approx(math.radians(60))
    assert depth_unit(65.0) == 1e-3 and depth_unit(100.0) == 2e-3 and depth_unit(1000.0) == 16e-3


def test_instant_ngp_box_fits_the_scene_in_its_unit_cube():
    bounds = np.array([[-3.0, 0.0, -1.0], [5.0, 2.0, 1.0]])  # y up
    data = transforms("instant-ngp", [], width=32, height=24, up=(0, 1, 0), bounds=bounds, split=None)
    assert data["aabb_scale"] == 1 and "applied_transform" not in data and "orientation_override" not in data
    corners = np.array(np.meshgrid(*bounds.T)).reshape(3, -1).T
    turned = corners @ np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]]).T  # y up -> z up
    ngp = turned[:, [1, 2, 0]] * data["scale"] + data["offset"]  # instant-ngp's nerf_matrix_to_ngp
    assert ngp.min() == pytest.approx(0.0) and ngp.max() == pytest.approx(1.0)
    np.testing.assert_allclose((ngp.min(axis=0) + ngp.max(axis=0)) / 2, 0.5, atol=1e-12)


def test_instant_ngp_set_and_resume(tmp_path: Path):
    spec = _spec(tmp_path / "shot.toml", 'builtin = "shapes"', frames=3)
    out = tmp_path / "out"
    arguments = ["render", str(spec), "-o", str(out), "--quiet", "--dataset", "instant-ngp", "--depth"]
    assert main(arguments) == 0
    data = json.loads((out / "transforms.json").read_text())
    assert data["integer_depth_scale"] == 1e-3 and "depth_file_path" not in data["frames"][0]
    assert data["frames"][1]["depth_path"] == "depths/frame_000001.png" and data["fl_x"] > 0
    depth = out / "depths" / "frame_000001.png"
    stamp = depth.stat().st_mtime_ns
    assert main(arguments) == 0 and depth.stat().st_mtime_ns == stamp  # complete: not rendered again
    before = np.asarray(Image.open(depth))
    assert main([*arguments, "--depth-kind", "ray"]) == 0  # other options: every pass file anew
    after = np.asarray(Image.open(depth))
    assert (after >= before).all() and (after > before).any()  # ray distance >= z-depth
    # Other options for a few frames only: the rest's pass files are stale, removed and not listed.
    assert main([*arguments, "--frames", "0:1"]) == 0
    listed = json.loads((out / "transforms.json").read_text())["frames"]
    assert [f["file_path"] for f in listed] == ["frame_000000.png"] and not depth.exists()


def test_dataset_lists_only_complete_frames(tmp_path: Path, capsys):
    spec = _spec(tmp_path / "shot.toml", 'builtin = "shapes"', frames=4)
    assert main(["render", str(spec), "-o", str(tmp_path / "o"), "--frames", "0:2", "--dataset", "nerfstudio"]) == 0
    data = json.loads((tmp_path / "o" / "transforms.json").read_text())
    assert [f["file_path"] for f in data["frames"]] == ["frame_000000.png", "frame_000001.png"]
    assert "2 of 4 frames (nerfstudio)" in capsys.readouterr().out


@pytest.mark.parametrize("flags, message", [
    (["--masks"], "--masks only apply with --dataset"),
    (["--dataset", "nerfstudio", "--depth-kind", "ray"], "--depth-kind applies to the dataset's depth"),
])
def test_dataset_flags_need_their_context(tmp_path: Path, capsys, flags, message):
    spec = _spec(tmp_path / "shot.toml", 'builtin = "shapes"')
    assert main(["render", str(spec), "-o", str(tmp_path / "o"), *flags]) == 2
    assert message in capsys.readouterr().err and not (tmp_path / "o").exists()


def test_far_scenes_load_at_their_depth_with_nerfstudios_defaults(tmp_path: Path, capsys):
    """A wall 80 units ahead, square to the view: its z-depth is 80 at every pixel, beyond 16-bit millimetres.
    The default .npy loads right with nerfstudio's default scale; 16-bit PNG takes a coarser unit and says the
    flag nerfstudio then needs."""
    wall = trimesh.Trimesh(vertices=[[-100, -100, -80], [100, -100, -80], [100, 100, -80], [-100, 100, -80]],
                           faces=[[0, 1, 2], [0, 2, 3]], process=False)
    wall.export(tmp_path / "wall.ply")
    spec = tmp_path / "far.toml"
    spec.write_text('[scene]\nmesh = "wall.ply"\n[output]\nwidth = 32\nheight = 24\nfps = 2\nframes = 2\n'
                    '[path]\ntarget = [0, 0, -80]\n[path.position]\nkeys = [[0, 0, 0], [0, 0, -1]]\n')
    assert main(["render", str(spec), "-o", str(tmp_path / "o"), "--dataset", "nerfstudio", "--depth"]) == 0
    data = json.loads((tmp_path / "o" / "transforms.json").read_text())
    assert data["depth_unit_scale_factor"] == 1e-3 and "--depth-unit-scale-factor" not in capsys.readouterr().err
    for frame, distance in zip(data["frames"], (80.0, 79.0), strict=True):
        assert frame["depth_file_path"].endswith(".npy")
        assert np.abs(_nerfstudio_depth(tmp_path / "o" / frame["depth_file_path"]) - distance).max() <= 1e-4
    assert main(["render", str(spec), "-o", str(tmp_path / "p"), "--dataset", "nerfstudio", "--depth", "png"]) == 0
    data = json.loads((tmp_path / "p" / "transforms.json").read_text())
    unit = data["depth_unit_scale_factor"]
    assert unit > 1e-3 and math.log2(unit / 1e-3).is_integer()
    assert f"nerfstudio-data --depth-unit-scale-factor {unit:g}" in capsys.readouterr().err
    for frame, distance in zip(data["frames"], (80.0, 79.0), strict=True):
        depth = _nerfstudio_depth(tmp_path / "p" / frame["depth_file_path"]) / 1e-3 * unit
        assert np.abs(depth - distance).max() <= unit / 2 + 1e-4


def test_instant_ngp_takes_no_npy_depth(tmp_path: Path, capsys):
    spec = _spec(tmp_path / "shot.toml", 'builtin = "shapes"')
    assert main(["render", str(spec), "-o", str(tmp_path / "o"), "--dataset", "instant-ngp", "--depth", "npy"]) == 2
    assert "instant-ngp reads depth only as 16-bit PNG" in capsys.readouterr().err and not (tmp_path / "o").exists()


@pytest.mark.parametrize("camera, message", [
    ('projection = "equirectangular"', "camera.projection: --dataset writes pinhole cameras only (transforms.json's "
                                       "intrinsics and the depth, normal and mask passes), not projection = "
                                       "'equirectangular'"),
    ('projection = "orthographic"\northo_height = 2.0', "not projection = 'orthographic'"),
    ('projection = "fisheye"\nfisheye_fov = 180.0', "not projection = 'fisheye'"),
    ("distortion = [0.1, 0.0, 0.0, 0.0]", "camera.distortion: --dataset writes pinhole cameras only"),
])
def test_a_lens_the_set_cannot_hold_is_refused_before_any_frame(tmp_path: Path, capsys, camera, message):
    """transforms.json's intrinsics and the passes are pinholes: another lens exits 2 and writes nothing."""
    width = 128 if "equirectangular" in camera else 96
    spec = write_spec(tmp_path, f'[scene]\nbuiltin = "shapes"\n[output]\nwidth = {width}\nheight = 64\nfps = 4\n'
                      f'frames = 2\n[camera]\n{camera}\n[path]\ntarget = [0, 0.3, -4]\n[path.position]\n'
                      'keys = [[0, 0.5, 0.5], [0.6, 0.9, 0.7]]\n', name="lens.toml")
    assert main(["render", str(spec), "-o", str(tmp_path / "o"), "--dataset", "nerfstudio", "--depth"]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and not (tmp_path / "o").exists()

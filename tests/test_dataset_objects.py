"""Dataset passes of moving objects (render --dataset with [[objects]]): scenes/chase at 320x180, frames 0, 40 and
80. The car's mask is checked against two independent pictures of the same frame: its mesh projected by hand
(numpy rasteriser, transforms from the production and the scene file's graph: centroid within 1 px) and the
colour driver's own render with the car in flat white and everything else black (IoU >= 0.95); its depth against
that render's depth map, its normals against the car's rotation. The legend names parts after their object."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pygltflib
import pytest
import trimesh
from factory import write_spec
from PIL import Image
from render_helpers import needs_gl

from flythrough.cli import main
from flythrough.gl.platform import load_pyrender
from flythrough.run.driver import RenderOptions, render_frames
from flythrough.run.targets import Sampling, load_target
from flythrough.scene.load import scene_meshes

pytestmark = needs_gl

CHASE = Path(__file__).resolve().parents[1] / "scenes" / "chase" / "chase.toml"
WIDTH, HEIGHT = 320, 180
FRAMES = (0, 40, 80)


@pytest.fixture(scope="module")
def chase(tmp_path_factory) -> dict:
    """The chase dataset (masks, z-depth, .npy normals) and the flat-colour render of the same frames."""
    folder = tmp_path_factory.mktemp("chase")
    out = folder / "set"
    size = ["--size", f"{WIDTH}x{HEIGHT}", "--frames", "0:81:40", "--quiet"]
    assert main(["render", str(CHASE), "-o", str(out), *size, "--dataset", "nerfstudio", "--masks", "--depth",
                 "--normals", "npy"]) == 0
    target = load_target(str(CHASE), output=None, sampling=Sampling(size=(WIDTH, HEIGHT)))
    _flat(target.scene, white=lambda name: name.startswith("car/"))
    render_frames(target.scene, target.production, RenderOptions(out_dir=folder / "flat", frames="0:81:40", msaa=0,
                                                                  depth="npy", quiet=True))
    return {"out": out, "flat": folder / "flat", "production": target.production}


def _flat(scene: object, *, white) -> None:
    """Every mesh node of a renderer's scene drawn flat: emissive white where ``white(node name)``, else black, on
    a black background with every light off (a mask the colour driver draws itself)."""
    pyrender = load_pyrender()
    for light in scene.pyrender.light_nodes:
        light.light.intensity = 0.0
    scene.pyrender.ambient_light = np.zeros(3)
    scene.pyrender.bg_color = np.array([0.0, 0.0, 0.0, 1.0])
    for node in scene.pyrender.mesh_nodes:
        glow = np.full(3, 1.0 if white(node.name) else 0.0)
        material = pyrender.MetallicRoughnessMaterial(baseColorFactor=[0.0, 0.0, 0.0, 1.0], emissiveFactor=glow,
                                                      metallicFactor=0.0, roughnessFactor=1.0)
        node.mesh = pyrender.Mesh(primitives=[pyrender.Primitive(positions=p.positions, indices=p.indices,
                                                                 mode=p.mode, material=material)
                                              for p in node.mesh.primitives])


def _car_ids(out: Path) -> list[int]:
    legend = json.loads((out / "masks" / "legend.json").read_text())
    return [int(key) for key, name in legend.items() if name == "car" or name.startswith("car/")]


def _projected_car(production, index: int) -> np.ndarray:
    """(h, w) bool: pixel centres inside some triangle of the car's mesh, placed by the production's transform
    and the traffic scene's graph, projected with the frame's pinhole camera (occlusion ignored)."""
    meshes = scene_meshes("traffic")
    rest = meshes.graph.get("car")[0]
    place = production.objects["car"][index] @ np.linalg.inv(rest)
    world_to_camera = np.linalg.inv(production.camera_to_world[index])
    focal = HEIGHT / 2 / math.tan(math.radians(production.fov[index]) / 2)
    inside = np.zeros((HEIGHT, WIDTH), dtype=bool)
    us, vs = np.meshgrid(np.arange(WIDTH) + 0.5, np.arange(HEIGHT) + 0.5)
    for node in meshes.graph.nodes_geometry:
        if not node.startswith(("car_", "wheel_")):
            continue
        transform, key = meshes.graph[node]
        mesh = meshes.geometry[key]
        points = trimesh.transform_points(mesh.vertices, world_to_camera @ place @ transform)
        assert (points[:, 2] < -0.1).all()  # in front of the camera
        uv = np.column_stack([WIDTH / 2 + focal * points[:, 0] / -points[:, 2],
                              HEIGHT / 2 - focal * points[:, 1] / -points[:, 2]])
        for a, b, c in uv[mesh.faces]:
            lo, hi = np.floor(np.minimum(np.minimum(a, b), c)).astype(int), np.ceil(np.maximum(np.maximum(a, b), c))
            x0, y0 = max(lo[0], 0), max(lo[1], 0)
            x1, y1 = min(int(hi[0]), WIDTH), min(int(hi[1]), HEIGHT)
            if x0 >= x1 or y0 >= y1:
                continue
            u, v = us[y0:y1, x0:x1], vs[y0:y1, x0:x1]
            edges = [(q[0] - p[0]) * (v - p[1]) - (q[1] - p[1]) * (u - p[0]) for p, q in ((a, b), (b, c), (c, a))]
            inside[y0:y1, x0:x1] |= ((edges[0] >= 0) & (edges[1] >= 0) & (edges[2] >= 0)) | (
                (edges[0] <= 0) & (edges[1] <= 0) & (edges[2] <= 0))
    return inside


def _centroid(mask: np.ndarray) -> np.ndarray:
    rows, columns = np.nonzero(mask)
    return np.array([columns.mean() + 0.5, rows.mean() + 0.5])


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    return (a & b).sum() / (a | b).sum()


@pytest.mark.parametrize("index", FRAMES)
def test_the_car_mask_is_where_the_colour_frame_draws_the_car(chase, index):
    out, flat, production = chase["out"], chase["flat"], chase["production"]
    mask = np.isin(np.asarray(Image.open(out / "masks" / f"frame_{index:06d}.png")), _car_ids(out))
    drawn = np.asarray(Image.open(flat / f"frame_{index:06d}.png").convert("L")) > 127
    projected = _projected_car(production, index)
    assert mask.sum() > 600 and drawn.sum() > 600  # the car, not a stray pixel (~1000-2000 px at 320x180)
    assert _iou(mask, drawn) >= 0.95
    assert _iou(mask, projected) >= 0.95  # the car is not hidden behind anything in these frames
    assert np.linalg.norm(_centroid(mask) - _centroid(projected)) <= 1.0
    assert np.linalg.norm(_centroid(mask) - _centroid(drawn)) <= 1.0


@pytest.mark.parametrize("index", FRAMES)
def test_the_car_depth_is_the_colour_frames(chase, index):
    """The pass's millimetres (float32 .npy, nerfstudio's default depth) against the colour driver's float depth
    map of the same centre sample."""
    out, flat = chase["out"], chase["flat"]
    data = json.loads((out / "transforms.json").read_text())
    assert data["depth_unit_scale_factor"] == 1e-3
    mask = np.isin(np.asarray(Image.open(out / "masks" / f"frame_{index:06d}.png")), _car_ids(out))
    drawn = np.asarray(Image.open(flat / f"frame_{index:06d}.png").convert("L")) > 127
    depth = np.load(out / "depths" / f"frame_{index:06d}.npy").astype(np.float64) * 1e-3
    colour_depth = np.load(flat / "depth" / f"frame_{index:06d}.npy")
    both = mask & drawn
    assert both.sum() > 500
    assert np.abs(depth[both] - colour_depth[both]).max() <= 1e-4  # float32 noise


@pytest.mark.parametrize("index", FRAMES)
def test_the_car_body_normals_turn_with_the_car(chase, index):
    """Every car_body pixel's normal is one of the box's face normals: a column of the car's rotation, +-."""
    out, production = chase["out"], chase["production"]
    data = json.loads((out / "transforms.json").read_text())
    legend = json.loads((out / "masks" / "legend.json").read_text())
    body = np.asarray(Image.open(out / "masks" / f"frame_{index:06d}.png")) == int(
        next(k for k, n in legend.items() if n == "car/car_body"))
    turn = np.asarray(data["applied_transform"])[:, :3]
    normals = np.load(out / "normals" / f"frame_{index:06d}.npy")[body] @ turn  # back to the spec's world
    axes = production.objects["car"][index][:3, :3].T  # rows: the car's x, y, z in the world
    faces = np.vstack([axes, -axes])
    assert body.sum() > 200
    assert np.abs(normals @ faces.T).max(axis=1).min() > 1 - 1e-5
    # Some side of the car is seen whose normal is not the world's up: the rotation is really tested.
    assert (np.abs(normals[:, 1]) < 0.5).sum() > 50


def test_the_legend_names_parts_after_their_object(chase):
    legend = json.loads((chase["out"] / "masks" / "legend.json").read_text())
    car = sorted(name for name in legend.values() if name.startswith("car"))
    assert car == ["car/car_body", "car/car_cabin", "car/wheel_fl", "car/wheel_fr", "car/wheel_rl", "car/wheel_rr"]
    assert not any(name.startswith("node_") for name in legend.values())


def _unnamed_glb(path: Path, meshes: list[trimesh.Trimesh]) -> Path:
    """A glTF file of ``meshes`` whose nodes and meshes carry no names (trimesh then names nodes by index)."""
    scene = trimesh.Scene()
    for i, mesh in enumerate(meshes):
        scene.add_geometry(mesh, node_name=f"n{i}")
    scene.export(path)
    gltf = pygltflib.GLTF2().load(str(path))
    for item in (*gltf.nodes, *gltf.meshes):
        item.name = None
    gltf.save(str(path))
    return path


def test_the_legend_names_unnamed_parts_after_their_file(tmp_path):
    """A scene file and a two-part object file whose nodes have no names, and a one-part object file."""
    box = trimesh.creation.box((20, 0.1, 20))
    _unnamed_glb(tmp_path / "ground.glb", [box, trimesh.creation.box((1, 1, 1)).apply_translation([3, 0.5, 0])])
    _unnamed_glb(tmp_path / "cart.glb", [trimesh.creation.box((1, 0.5, 0.6)),
                                         trimesh.creation.icosphere(radius=0.2).apply_translation([0, 0.5, 0])])
    trimesh.creation.icosphere(radius=0.6).export(tmp_path / "ball.glb")
    objects = "".join(f'[[objects]]\nname = "{name}"\nmesh = "{name}.glb"\n[objects.position]\nkind = "linear"\n'
                      f'keys = [[{x}, 0.5, 0], [{x}, 0.5, 2]]\n' for name, x in (("cart", -2), ("ball", 0)))
    spec = write_spec(tmp_path, '[scene]\nmesh = "ground.glb"\n[output]\nwidth = 128\nheight = 96\nfps = 2\n'
                      'frames = 2\n[path]\ntarget = [0, 0, 0]\n[path.position]\nkeys = [[0, 4, 8], [2, 4, 8]]\n'
                      + objects)
    assert main(["render", str(spec), "-o", str(tmp_path / "out"), "--quiet", "--dataset", "nerfstudio",
                 "--masks"]) == 0
    legend = json.loads((tmp_path / "out" / "masks" / "legend.json").read_text())
    assert sorted(legend.values()) == ["background", "ball", "cart/cart.glb/0", "cart/cart.glb/1", "ground.glb/0",
                                       "ground.glb/1"]
    # The ball (an object of its own file) is drawn where it drives: towards the camera, so lower and larger.
    ball = int(next(key for key, name in legend.items() if name == "ball"))
    seen = [np.asarray(Image.open(tmp_path / "out" / "masks" / f"frame_{i:06d}.png")) == ball for i in (0, 1)]
    assert 20 < seen[0].sum() < seen[1].sum()
    assert _centroid(seen[1])[1] > _centroid(seen[0])[1] + 2


def test_with_a_shutter_the_passes_show_the_centre_sample(tmp_path):
    """Motion blur: the colour frame averages the shutter's samples, its depth map (and the manifest) is the
    centre sample's; the dataset's depth is that same depth map (the colour driver's, without multisampling),
    the car included, where it drives fastest."""
    spec = tmp_path / "blur.toml"
    spec.write_text(CHASE.read_text().replace("fov = 55.0", "fov = 55.0\nshutter = 0.5"))
    assert main(["render", str(spec), "-o", str(tmp_path / "set"), "--size", "160x90", "--frames", "40:41",
                 "--quiet", "--dataset", "nerfstudio", "--depth", "--masks"]) == 0
    target = load_target(str(spec), output=None, sampling=Sampling(size=(160, 90)))
    assert target.production.exposure.samples > 1
    render_frames(target.scene, target.production, RenderOptions(out_dir=tmp_path / "colour", frames="40:41",
                                                                  msaa=0, depth="npy", quiet=True))
    depth = np.load(tmp_path / "set" / "depths" / "frame_000040.npy").astype(np.float64) * 1e-3
    centre = np.load(tmp_path / "colour" / "depth" / "frame_000040.npy")
    car = np.isin(np.asarray(Image.open(tmp_path / "set" / "masks" / "frame_000040.png")), _car_ids(tmp_path / "set"))
    assert car.sum() > 150 and ((depth == 0) == (centre == 0)).all()
    assert np.abs(depth - centre).max() <= 1e-4

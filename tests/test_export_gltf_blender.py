"""The glTF ``--with-scene`` filmed by real Blender (its glTF importer, Cycles on the CPU) frames the pixels
flythrough frames: silhouettes (alpha >= 1/2 of ``render --alpha`` and of Blender's transparent film) of the
chase shot (the street, the moving car, the camera following it) and of the car alone, at frames 0, 40, 80;
the camera and the car where the production puts them; the street's sphere shaded smoothly, with the normals
flythrough draws it with. And the Blender script's depth of field and motion blur blur as flythrough's do."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest
import trimesh
from gltf_helpers import accessor, raw_gltf
from PIL import Image
from render_helpers import needs_gl
from test_export_cameras import BPY_PYTHON, Y_TO_Z, Z_TO_Y

from flythrough.animation.turning import paced
from flythrough.cli import main
from flythrough.run.pipeline import produce
from flythrough.scene.builtins import builtin_scene
from flythrough.scene.nodes import descendants
from flythrough.spec import load_spec

ROOT = Path(__file__).resolve().parents[1]
FRAMES = (0, 40, 80)
pytestmark = [*needs_gl, pytest.mark.slow, pytest.mark.skipif(
    not BPY_PYTHON.exists(), reason=f"no Python with Blender's bpy module at {BPY_PYTHON}")]


def _car_alone(path: Path) -> None:
    """The traffic street's car (node "car" and its parts) as a file of its own."""
    street = builtin_scene("traffic")
    rest = street.graph.get("car")[0]
    car = trimesh.Scene()
    car.graph.update(frame_to="car", frame_from=car.graph.base_frame, matrix=rest)
    for node in descendants(street, "car"):
        if node in street.graph.nodes_geometry:
            transform, key = street.graph[node]
            car.add_geometry(street.geometry[key], node_name=node, geom_name=key, parent_node_name="car",
                             transform=np.linalg.inv(rest) @ transform)
    car.export(path)


def _film(glb: Path, fps: float, size: str, out: Path, samples: int, frames: tuple[int, ...],
          names: list[str] = (), script: Path | None = None) -> dict:
    """Film the glTF in Blender (tests/data/blender/film_gltf.py), after flythrough's script if given; what it
    read back."""
    width, height = size.split("x")
    result = subprocess.run([str(BPY_PYTHON), str(Path(__file__).parent / "data" / "blender" / "film_gltf.py"),
                             str(glb), str(fps), width, height, str(out), str(samples), ",".join(map(str, frames)),
                             *names, *(["--script", str(script)] if script else [])],
                            capture_output=True, text=True, timeout=600, check=True, cwd=glb.parent)
    return json.loads(next(line for line in result.stdout.splitlines() if line.startswith("READ-BACK "))[10:])


def _silhouettes(folder: Path, frame: int) -> tuple[np.ndarray, np.ndarray, float]:
    ours = np.asarray(Image.open(folder / f"frame_{frame:06d}.png"))
    theirs = np.asarray(Image.open(folder / f"blender_{frame:04d}.png"))
    both = (ours[..., 3] >= 128) & (theirs[..., 3] >= 128)
    colour = float(np.abs(ours[..., :3].astype(float) - theirs[..., :3])[both].mean())
    return ours[..., 3] >= 128, theirs[..., 3] >= 128, colour


def _centroid(mask: np.ndarray) -> np.ndarray:
    rows, columns = np.nonzero(mask)
    return np.array([columns.mean(), rows.mean()])


@pytest.mark.parametrize(("scene", "size", "least_iou"), [("street", "320x180", 0.995), ("car", "320x180", 0.98)])
def test_blender_films_the_pixels_flythrough_films(scene, size, least_iou, tmp_path: Path):
    text = (ROOT / "scenes" / "chase" / "chase.toml").read_text()
    if scene == "car":
        _car_alone(tmp_path / "car.glb")
        text = text.replace('builtin = "traffic"', 'mesh = "car.glb"')
    spec = tmp_path / "chase.toml"
    spec.write_text(text)
    out = tmp_path / "frames"
    assert main(["render", str(spec), "--alpha", "--frames", "0:81:40", "--size", size, "-o", str(out),
                 "--quiet"]) == 0
    # The glTF at the spec's own size: the camera's aspect ratio is the size's.
    assert main(["poses", str(spec), "-o", str(tmp_path / "shot.glb"), "--with-scene"]) == 0
    names = ["car", "blue sphere"] if scene == "street" else ["car"]
    found = _film(tmp_path / "shot.glb", 24, size, out, 16, FRAMES, names)
    for frame in FRAMES:
        ours, theirs, colour = _silhouettes(out, frame)
        iou = (ours & theirs).sum() / (ours | theirs).sum()
        shift = np.linalg.norm(_centroid(ours) - _centroid(theirs))
        print(f"{scene} frame {frame}: IoU {iou:.4f}, centroid {shift:.3f} px, mean |rgb| {colour:.1f}")
        assert iou >= least_iou and shift <= 0.25
        assert colour < 30  # the same look to start from (Cycles adds shadows)
    # Blender's camera and car at the filmed frames are the production's (turned to Blender's +Z up).
    production = produce(paced(load_spec(spec)))
    camera = np.abs([f["camera"] for f in found["frames"]] - Y_TO_Z @ production.camera_to_world[list(FRAMES)])
    car = np.abs([f["car"] for f in found["frames"]] - Y_TO_Z @ production.objects["car"][list(FRAMES)] @ Z_TO_Y)
    print(f"{scene}: camera matrix error {camera.max():.2e}, car matrix error {car.max():.2e}")
    assert camera.max() < 1e-5 and car.max() < 1e-5
    if "blue sphere" in found["corners"]:
        _assert_smooth(raw_gltf((tmp_path / "shot.glb").read_bytes()), np.array(found["corners"]["blue sphere"]))


def _assert_smooth(gltf: tuple[dict, bytes], corners: np.ndarray) -> None:
    """Blender shades the sphere with the glTF's vertex normals (each corner's normal is its vertex's, not its
    face's): smoothly, as flythrough draws it."""
    document, blob = gltf
    (primitive,) = next(m for m in document["meshes"] if m["name"] == "blue sphere")["primitives"]
    turn = Y_TO_Z[:3, :3]  # the importer turns mesh data from +Y up to +Z up
    positions = accessor(document, blob, primitive["attributes"]["POSITION"]) @ turn.T
    normals = accessor(document, blob, primitive["attributes"]["NORMAL"]) @ turn.T
    nearest = np.argmin(np.linalg.norm(corners[:, None, :3] - positions[None], axis=2), axis=1)
    assert np.linalg.norm(corners[:, :3] - positions[nearest], axis=1).max() < 1e-5
    error = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", corners[:, 3:6], normals[nearest]), -1, 1)))
    from_face = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", corners[:, 3:6], corners[:, 6:9]), -1, 1)))
    print(f"sphere: corner normals {error.max():.3f} deg from the file's, median {np.median(from_face):.2f} deg "
          f"from the face's")
    assert error.max() < 0.1
    assert np.median(from_face) > 2.0  # faceted shading would be 0


#: The car driving past a still camera at 6 fps, its shutter open the whole frame interval.
PASSING = """
[scene]
mesh = "car.glb"
[output]
width = 320
height = 180
fps = 6
duration = 8.0
[camera]
fov = 55.0
shutter = 1.0
motion_samples = 32
[path]
target = [0.0, 0.5, 0.0]
[path.position]
keys = [[0.0, 2.5, 9.0], [0.5, 2.5, 9.0]]
[[objects]]
name = "car"
forward_axis = "+x"
look = "ahead"
timing = "ease-in-out"
[objects.position]
keys = [[-9.0, 0.0, 1.2], [1.0, 0.0, -0.4], [1.0, 0.0, -0.4], [8.5, 0.0, 0.6]]
times = [0.0, 3.5, 5.0, 8.0]
"""


@pytest.mark.parametrize("blur", ["lens", "shutter"])
def test_blender_blurs_as_flythrough_does(blur, tmp_path: Path):
    """The Blender script's depth of field (the chase's car alone, out of focus through a 0.4-unit aperture) and
    motion blur (the car driving past a still camera): Cycles blurs the car's silhouette (its alpha) as
    flythrough's lens and shutter samples do, far closer to flythrough's blurred frame than its sharp one is."""
    _car_alone(tmp_path / "car.glb")
    if blur == "lens":
        text = (ROOT / "scenes" / "chase" / "chase.toml").read_text().replace('builtin = "traffic"', 'mesh = "car.glb"')
        text = text.replace("fov = 55.0", "fov = 55.0\naperture = 0.4\nfocus = 3.0\nlens_samples = 64")
        fps, frames, pattern = 24, (0, 80), "0:81:80"
    else:
        text, fps, frames, pattern = PASSING, 6, (12, 36), "12:37:24"
    spec = tmp_path / "shot.toml"
    spec.write_text(text)
    out, drafts = tmp_path / "frames", tmp_path / "draft"
    for folder, draft in ((out, []), (drafts, ["--draft"])):
        assert main(["render", str(spec), "--alpha", "--frames", pattern, "--size", "320x180", "-o", str(folder),
                     "--quiet", *draft]) == 0
    assert main(["poses", str(spec), "-o", str(tmp_path / "shot.glb"), "--with-scene"]) == 0
    assert main(["poses", str(spec), "-o", str(tmp_path / "shot.py")]) == 0
    _film(tmp_path / "shot.glb", fps, "320x180", out, 64, frames, script=tmp_path / "shot.py")
    for frame in frames:
        ours, sharp, theirs = (np.asarray(Image.open(path))[..., 3] / 255.0 for path in (
            out / f"frame_{frame:06d}.png", drafts / f"frame_{frame:06d}.png", out / f"blender_{frame:04d}.png"))
        soft = [int(((alpha > 0.05) & (alpha < 0.95)).sum()) for alpha in (ours, theirs, sharp)]
        apart, unblurred = np.abs(ours - theirs).mean(), np.abs(ours - sharp).mean()
        print(f"{blur} frame {frame}: mean |alpha - Blender's| {apart:.5f} (sharp: {unblurred:.5f}); "
              f"soft pixels {soft[0]} flythrough, {soft[1]} Blender, {soft[2]} sharp")
        assert apart < unblurred / 3
        assert abs(soft[1] - soft[0]) < 0.15 * soft[0] and soft[0] > 2 * soft[2]

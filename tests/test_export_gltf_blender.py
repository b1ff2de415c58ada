"""The glTF ``--with-scene`` filmed by real Blender (its glTF importer, Cycles on the CPU) frames the pixels
flythrough frames: silhouettes (alpha >= 1/2 of ``render --alpha`` and of Blender's transparent film) of the
chase shot (the street, the moving car, the camera following it) and of the car alone, at frames 0, 40, 80."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest
import trimesh
from PIL import Image
from render_helpers import needs_gl
from test_export_cameras import BPY_PYTHON

from flythrough.cli import main
from flythrough.scene.builtins import builtin_scene
from flythrough.scene.nodes import descendants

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
    width, height = size.split("x")
    subprocess.run([str(BPY_PYTHON), str(Path(__file__).parent / "data" / "blender" / "film_gltf.py"),
                    str(tmp_path / "shot.glb"), "24", width, height, str(out), "16", *map(str, FRAMES)],
                   capture_output=True, text=True, timeout=600, check=True, cwd=tmp_path)
    for frame in FRAMES:
        ours, theirs, colour = _silhouettes(out, frame)
        iou = (ours & theirs).sum() / (ours | theirs).sum()
        shift = np.linalg.norm(_centroid(ours) - _centroid(theirs))
        print(f"{scene} frame {frame}: IoU {iou:.4f}, centroid {shift:.3f} px, mean |rgb| {colour:.1f}")
        assert iou >= least_iou and shift <= 0.25
        assert colour < 30  # the same look to start from (Cycles adds shadows)

"""Objects on screen: a moving node (with its children and rest pose) is drawn where its projected origin says,
the shot's hash and bounds follow the objects, and bad node names are refused with a suggestion."""

from __future__ import annotations

import math
from pathlib import Path

import factory
import numpy as np
import pytest
import trimesh
from PIL import Image
from render_helpers import needs_gl, render_poses

from flythrough.animation.camera import shot_poses
from flythrough.animation.objects import object_transforms
from flythrough.errors import RenderError, SceneError
from flythrough.scene.load import object_rests
from flythrough.scene.scene import load_scene
from flythrough.spec import parse_spec

W, H = 320, 240
MARK = np.array([0.6, 0.0, 0.0])  # the child's offset in the ball node's frame


@pytest.fixture(scope="module")
def scene_file(tmp_path_factory) -> Path:
    """A glTF with a static grey slab far below and a node "ball" (turned 90 degrees about z at rest) holding
    a red ball at its origin and a child "mark", a blue cube at MARK in its frame."""
    scene = trimesh.Scene()
    slab = trimesh.creation.box((2.0, 0.1, 2.0))
    slab.visual.vertex_colors = [128, 128, 128, 255]
    scene.add_geometry(slab, node_name="slab", geom_name="slab",
                       transform=trimesh.transformations.translation_matrix([0.0, -3.0, 0.0]))
    rest = trimesh.transformations.rotation_matrix(math.pi / 2, [0, 0, 1])
    rest[:3, 3] = [5.0, 5.0, 5.0]  # replaced by the keys
    scene.graph.update(frame_to="ball", frame_from=scene.graph.base_frame, matrix=rest)
    ball = trimesh.creation.icosphere(subdivisions=3, radius=0.25)
    ball.visual.vertex_colors = [230, 20, 20, 255]
    scene.add_geometry(ball, node_name="ball_mesh", geom_name="ball", parent_node_name="ball")
    cube = trimesh.creation.box((0.16, 0.16, 0.16))
    cube.visual.vertex_colors = [20, 20, 230, 255]
    scene.add_geometry(cube, node_name="mark", geom_name="mark", parent_node_name="ball",
                       transform=trimesh.transformations.translation_matrix(MARK))
    path = tmp_path_factory.mktemp("objects") / "ball.glb"
    path.write_bytes(scene.export(file_type="glb"))
    return path


def _shot(scene_file: Path, keys: list, others: tuple = (), **extra):
    """The ball node moved along ``keys`` (and ``others`` objects), seen unlit from a fixed camera in 3 frames."""
    return factory.shot(
        {"target": [0.0, 0.0, 0.0], "position": {"kind": "linear", "keys": [[0.0, 0.5, 8.0], [0.5, 0.5, 8.0]]}},
        scene={"mesh": str(scene_file), "background": [0.0, 0.0, 0.0], "lights": False, "ambient": 1.0},
        output={"width": W, "height": H, "frames": 3, "fps": 1.0},
        camera={"fov": 50.0},
        objects=[{"name": "ball", "timing": "constant", "position": {"kind": "linear", "keys": keys}, **extra},
                 *others],
        source=scene_file.with_suffix(".toml"),
    )


def _project(point: np.ndarray, camera_to_world: np.ndarray, fov: float) -> np.ndarray:
    """Pixel (column, row) of a world point, pixel centres at +0.5."""
    x, y, z = (np.linalg.inv(camera_to_world) @ np.append(point, 1.0))[:3]
    focal = 0.5 * H / math.tan(math.radians(fov) / 2)
    return np.array([W / 2 + focal * x / -z, H / 2 - focal * y / -z])


def _centroid(mask: np.ndarray) -> np.ndarray:
    rows, cols = np.nonzero(mask)
    return np.array([cols.mean() + 0.5, rows.mean() + 0.5])


class TestOnScreen:
    pytestmark = needs_gl

    def test_moving_node_and_its_child_are_drawn_where_their_origins_project(self, scene_file, tmp_path):
        shot = _shot(scene_file, [[-2.0, 0.0, 0.0], [2.0, 0.8, -1.0]])
        poses = shot_poses(shot)
        scene = load_scene(shot.scene.mesh, None, background=(0, 0, 0), lights=False, ambient=1.0, objects=shot.objects)
        transforms = object_transforms(shot, poses.time, rest=scene.rests)
        render_poses(scene, poses.camera_to_world, poses.fov, width=W, height=H, out_dir=tmp_path, quiet=True,
                      objects=transforms)
        turned = np.array([0.0, MARK[0], 0.0])  # the rest pose's quarter turn about z takes +x to +y
        for index in range(3):
            image = np.asarray(Image.open(tmp_path / f"frame_{index:06d}.png")).astype(int)
            red = (image[..., 0] > 150) & (image[..., 1] < 120) & (image[..., 2] < 120)
            blue = (image[..., 2] > 150) & (image[..., 0] < 120) & (image[..., 1] < 120)
            origin = transforms["ball"][index, :3, 3]
            assert red.sum() > 100 and blue.sum() > 20, f"frame {index}: the ball or its mark is missing"
            assert np.linalg.norm(_centroid(red) - _project(origin, poses.camera_to_world[index], 50.0)) < 2.0
            assert np.linalg.norm(_centroid(blue) - _project(origin + turned, poses.camera_to_world[index], 50.0)) < 2.0
        first = np.asarray(Image.open(tmp_path / "frame_000000.png")).astype(int)
        last = np.asarray(Image.open(tmp_path / "frame_000002.png")).astype(int)
        assert _centroid(first[..., 0] > 200)[0] < W / 2 - 40 < W / 2 + 40 < _centroid(last[..., 0] > 200)[0]


    def test_object_poses_enter_the_hash_and_the_swept_bounds(self, scene_file, tmp_path):
        for keys in ([[-2.0, 0.0, 0.0], [2.0, 0.0, 0.0]], [[-2.0, 0.0, 0.0], [2.0, 0.5, 0.0]]):
            shot = _shot(scene_file, keys)
            poses = shot_poses(shot)
            scene = load_scene(shot.scene.mesh, None, objects=shot.objects)
            transforms = object_transforms(shot, poses.time, rest=scene.rests)
            if keys[1][1] == 0.0:
                render_poses(scene, poses.camera_to_world, poses.fov, width=32, height=24, out_dir=tmp_path,
                              quiet=True, objects=transforms)
            else:
                with pytest.raises(RenderError, match="holds 3 frame\\(s\\) of a different shot"):
                    render_poses(scene, poses.camera_to_world, poses.fov, width=32, height=24, out_dir=tmp_path,
                                  quiet=True, objects=transforms)
        swept = scene.swept_bounds(transforms)
        np.testing.assert_allclose(swept[0], [-2.25, -3.05, -1.0], atol=1e-6)  # slab below, ball at its far left
        np.testing.assert_allclose(swept[1, 0], 2.25, atol=1e-6)
        assert swept[1, 1] == pytest.approx(0.5 + MARK[0] + 0.08, abs=1e-6)  # the mark's top, the ball at its highest


    def test_an_added_mesh_file_moves_as_an_object(self, scene_file, tmp_path):
        cube = trimesh.creation.box((0.5, 0.5, 0.5))
        cube.visual.vertex_colors = [20, 220, 20, 255]
        mesh = tmp_path / "cube.ply"
        mesh.write_bytes(cube.export(file_type="ply"))
        added = {"name": "cube", "mesh": str(mesh), "position": {"kind": "linear",
                 "keys": [[0.0, -1.5, 0.0], [0.0, 1.5, 0.0]]}}
        shot = _shot(scene_file, [[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]], others=(added,))
        poses = shot_poses(shot)
        scene = load_scene(shot.scene.mesh, None, background=(0, 0, 0), lights=False, ambient=1.0,
                           objects=shot.objects)
        transforms = object_transforms(shot, poses.time, rest=scene.rests)
        render_poses(scene, poses.camera_to_world, poses.fov, width=W, height=H, out_dir=tmp_path / "out",
                      quiet=True, objects=transforms)
        for index in (0, 2):
            image = np.asarray(Image.open(tmp_path / "out" / f"frame_{index:06d}.png")).astype(int)
            green = (image[..., 1] > 150) & (image[..., 0] < 120) & (image[..., 2] < 120)
            expected = _project(transforms["cube"][index, :3, 3], poses.camera_to_world[index], 50.0)
            assert np.linalg.norm(_centroid(green) - expected) < 2.0


def test_unknown_node_gets_a_suggestion_from_the_scenes_node_names(scene_file):
    shot = _shot(scene_file, [[0, 0, 0], [1, 0, 0]], node="bal")
    with pytest.raises(SceneError, match=r"objects\[0\] \('ball'\): no node 'bal' in the scene \(did you mean "
                                         r"'ball'\?\); its nodes: 'ball', 'ball_mesh', 'mark', 'slab'"):
        object_rests(shot.scene.mesh, shot.objects)


def test_animating_a_node_and_a_child_of_it_is_refused(scene_file):
    data = _shot(scene_file, [[0, 0, 0], [1, 0, 0]]).objects[0].model_dump(exclude_none=True)
    shot = parse_spec({"scene": {"mesh": str(scene_file)}, "output": {"duration": 1.0},
                       "path": {"position": {"keys": [[0, 1, 8], [1, 1, 8]]}},
                       "objects": [data, {**data, "name": "mark"}]}, source=scene_file.with_suffix(".toml"))
    with pytest.raises(SceneError, match=r"objects\[1\] \('mark'\): node 'mark' holds 'mark', which objects\[0\]"):
        object_rests(shot.scene.mesh, shot.objects)


def test_rest_pose_of_a_node_is_read_from_the_file(scene_file):
    shot = _shot(scene_file, [[0, 0, 0], [1, 0, 0]])
    rest = object_rests(shot.scene.mesh, shot.objects)["ball"]
    np.testing.assert_allclose(rest[:3, :3] @ [1, 0, 0], [0, 1, 0], atol=1e-12)

"""Eye-dome lighting: its factor against the formula on a synthetic depth step, and a rendered point cloud of
two planes with a step, whose edge darkens while the flat areas keep their colour exactly."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh
from look_reference import eye_dome_factor
from render_helpers import needs_gl

from flythrough.gl.post import DOME_SCALE
from flythrough.spec.look import Look


def test_a_depth_step_darkens_the_far_side_of_its_edge_by_the_formula():
    depth = np.full((20, 20), 4.0, dtype=np.float32)
    depth[:, 10:] = 5.0  # the right half lies farther
    depth[:, 18:] = 0.0  # and past it the background
    factor = eye_dome_factor(depth, strength=1.0, radius=1.0)
    excess = math.log2(5.0 / 4.0)
    # column 10: its left neighbours (left, up-left, down-left at radius 1 rounded) are nearer, 3 of 8
    assert factor[5, 10] == pytest.approx(math.exp(-DOME_SCALE * 3 * excess / 8), rel=1e-5)
    assert np.all(factor[:, :10] == 1.0) and np.all(factor[:, 11:] == 1.0)  # near side, flat, background
    half = eye_dome_factor(depth, strength=0.5, radius=1.0)
    assert half[5, 10] == pytest.approx(math.sqrt(factor[5, 10]), rel=1e-5)
    wide = eye_dome_factor(depth, strength=1.0, radius=3.0)  # the rim is as wide as the radius
    assert np.all(wide[5, 10:13] < 1.0) and wide[5, 13] == 1.0
    assert eye_dome_factor(depth * 7.0, strength=1.0, radius=1.0).tobytes() == factor.tobytes()  # units


def test_eye_dome_fields_are_checked():
    from pydantic import ValidationError

    for bad in ({"eye_dome_strength": 0}, {"eye_dome_radius": 100}):
        with pytest.raises(ValidationError, match=next(iter(bad))):
            Look.model_validate(bad)


class TestRendered:
    pytestmark = needs_gl

    def test_a_point_cloud_step_darkens_at_its_edge_and_nowhere_else(self, tmp_path):
        from pathlib import Path

        from PIL import Image
        from render_helpers import render_poses

        from flythrough.scene.scene import load_scene

        xs, zs = np.meshgrid(np.linspace(-2, 2, 161), np.linspace(-2, 2, 161))
        ys = np.where(xs > 0, 0.5, 0.0)  # the right half half a unit higher: a step along x = 0
        path = tmp_path / "step.ply"
        colours = np.tile([200, 200, 200, 255], (xs.size, 1)).astype(np.uint8)
        trimesh.PointCloud(np.column_stack([xs.ravel(), ys.ravel(), zs.ravel()]), colors=colours).export(path)
        pose = np.eye(4)
        pose[:3, :3] = np.column_stack([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])  # down; image right +x
        pose[:3, 3] = (0.0, 5.0, 0.0)
        images = {}
        for name, look in (("plain", Look()), ("dome", Look(eye_dome=True))):
            scene = load_scene(path, None, look=look, point_size=8.0)
            render_poses(scene, pose[None], np.array([30.0]), width=160, height=160, out_dir=Path(tmp_path / name),
                         quiet=True, msaa=0)
            images[name] = np.asarray(Image.open(tmp_path / name / "frame_000000.png")).astype(int)
        plain, dome = images["plain"], images["dome"]
        darker = (plain - dome).max(axis=-1)
        # the step's edge in the image: x = 0 at the upper plane's depth 4.5, the lower plane's left of it
        rows = slice(40, 120)
        edge = darker[rows, 76:80]
        assert edge.max() > 40  # the lower plane just left of the step darkens
        assert np.array_equal(dome[rows, 10:70], plain[rows, 10:70])  # the flat lower plane: exactly unchanged
        assert np.array_equal(dome[rows, 84:150], plain[rows, 84:150])  # the flat upper plane too

"""The exact id pass: each pixel's instance, normal and depth follow the scene's nodes where they are now, so
objects that move between frames are drawn (and their normals turned) where the colour frame drew them."""

from __future__ import annotations

import math

import numpy as np
import pytest
from render_helpers import needs_gl
from scipy.spatial.transform import Rotation

from flythrough.gl.offscreen import Offscreen
from flythrough.render.passes import PassScene
from flythrough.scene.scene import load_scene

pytestmark = needs_gl

# Straight down from 8 units above the origin: right +X, up -Z, looking along -Y.
DOWN = np.array([[1.0, 0, 0, 0], [0, 0, 1, 8], [0, -1, 0, 0], [0, 0, 0, 1]])


@pytest.fixture(scope="module")
def shapes():
    scene = load_scene(None, "shapes")
    nodes = {node.name: node for node in scene.pyrender.mesh_nodes}
    return scene, nodes


def test_passes_follow_a_node_moved_after_loading(shapes):
    scene, nodes = shapes
    passes = PassScene(scene)
    ground, box = (passes.names.index(name) for name in ("ground", "red cube"))
    ground_node, box_node = nodes["ground"], nodes["red cube"]
    rest = {n: scene.pyrender.get_pose(n) for n in (ground_node, box_node)}
    with Offscreen(200, 200, msaa=0) as gl:
        before = passes.render(gl, DOWN, fov=60.0, near=0.5, far=20.0)
        moved = rest[box_node].copy()
        moved[0, 3] += 1.0
        tilt = np.eye(4)
        tilt[:3, :3] = Rotation.from_euler("z", 20, degrees=True).as_matrix()
        try:
            scene.pyrender.set_pose(box_node, moved)
            scene.pyrender.set_pose(ground_node, tilt @ rest[ground_node])
            after = passes.render(gl, DOWN, fov=60.0, near=0.5, far=20.0)
        finally:
            for node, pose in rest.items():
                scene.pyrender.set_pose(node, pose)
    # The box's top face (y = 1, 7 units below the camera) moves 1 unit right: focal 100 / tan 30° / 7 pixels.
    shift = 100 / math.tan(math.radians(30)) / 7
    tops = [np.nonzero((f.instance == box) & (f.normal[..., 1] > 0.999))[1] for f in (before, after)]
    assert min(len(tops[0]), len(tops[1])) > 100  # (a column more or less where an edge meets pixel centres)
    assert tops[1].mean() - tops[0].mean() == pytest.approx(shift, abs=0.75)
    # The tilted ground's top faces (-sin 20°, cos 20°, 0) wherever it is seen.
    seen = after.normal[after.instance == ground]
    expected = [-math.sin(math.radians(20)), math.cos(math.radians(20)), 0.0]
    assert len(seen) > 1000 and np.abs(seen - expected).max() < 1e-6
    np.testing.assert_allclose(before.normal[before.instance == ground], np.tile([0, 1, 0], (
        (before.instance == ground).sum(), 1)), atol=1e-12)


def test_depth_kinds_differ_by_the_ray_length(shapes):
    scene, _ = shapes
    passes = PassScene(scene)
    with Offscreen(120, 90, msaa=0) as gl:
        z = passes.render(gl, DOWN, fov=50.0, near=0.5, far=20.0, depth_kind="z")
        ray = passes.render(gl, DOWN, fov=50.0, near=0.5, far=20.0, depth_kind="ray")
    # The ray through pixel (i, j)'s centre, camera axes: ((i + 0.5 - 60) / f, -(j + 0.5 - 45) / f, -1).
    f = 45 / math.tan(math.radians(25))
    i, j = np.meshgrid(np.arange(120) + 0.5, np.arange(90) + 0.5)
    stretch = np.sqrt(((i - 60) / f) ** 2 + ((j - 45) / f) ** 2 + 1)
    np.testing.assert_allclose(ray.depth, z.depth * stretch, rtol=1e-6)
    assert ((z.depth == 0) == (z.instance == 0)).all()

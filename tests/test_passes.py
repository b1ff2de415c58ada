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


def test_passes_draw_a_moving_object_at_the_transform_given(shapes):
    """The traffic car moved 2 units along +x and turned 90° about y, seen from straight above: its parts (named
    after it) land where the transform puts them, and a missing or unknown transform is refused."""
    from types import SimpleNamespace

    from flythrough.errors import InputError

    car = SimpleNamespace(name="car", mesh=None, node_name="car")
    scene = load_scene(None, "traffic", objects=[car])
    passes = PassScene(scene)
    ids = [i for i, name in enumerate(passes.names) if name.startswith("car/")]
    assert sorted(passes.names[i] for i in ids) == ["car/car_body", "car/car_cabin", "car/wheel_fl",
                                                    "car/wheel_fr", "car/wheel_rl", "car/wheel_rr"]
    above = DOWN.copy()
    above[:3, 3] = [0.0, 8.0, 0.0]
    at = np.eye(4)
    at[:3, 3] = [2.0, 0.0, 0.0]
    turned = at.copy()
    turned[:3, :3] = Rotation.from_euler("y", 90, degrees=True).as_matrix()
    with Offscreen(200, 200, msaa=0) as gl:
        frames = [passes.render(gl, above, fov=60.0, near=0.5, far=20.0, objects={"car": t}) for t in (at, turned)]
        with pytest.raises(InputError, match="expected the transforms of the scene's moving objects"):
            passes.render(gl, above, fov=60.0, near=0.5, far=20.0)
        with pytest.raises(InputError, match="'bus'"):
            passes.render(gl, above, fov=60.0, near=0.5, far=20.0, objects={"car": at, "bus": at})
    # The cabin's roof (centre (-0.15, 1.075, 0) in the car's frame, 6.925 below the camera, parallel to the
    # image: its pixels' centroid is its centre's projection) at 100 / tan 30° / 6.925 px per unit from (100, 100).
    scale = 100 / math.tan(math.radians(30)) / 6.925
    cabin = passes.names.index("car/car_cabin")
    for frame, (x, z) in zip(frames, ((1.85, 0.0), (2.0, 0.15)), strict=True):
        rows, columns = np.nonzero((frame.instance == cabin) & (frame.normal[..., 1] > 0.999))
        assert len(rows) > 300
        assert columns.mean() + 0.5 == pytest.approx(100 + x * scale, abs=0.5)
        assert rows.mean() + 0.5 == pytest.approx(100 + z * scale, abs=0.5)  # image up is -z
    assert (frames[1].instance != frames[0].instance).sum() > 200  # the turn is drawn, not only the move

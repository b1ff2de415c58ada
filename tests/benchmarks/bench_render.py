"""Render throughput: `flythrough` against a bare pyrender loop and against rendering alone, same run, same poses.

The Stanford bunny, 90 frames of one orbit, at 1280x720 and 640x480:
  bare                      pyrender.OffscreenRenderer.render + imageio PNG write, sequential (a plain script)
  render                    pyrender.OffscreenRenderer.render, nothing written (the issue's ceiling)
  flythrough renderer only  flythrough.gl.offscreen.Offscreen.render, nothing written (flythrough's own ceiling)
  flythrough                render_frames: writer thread, atomic files, manifest, progress log
  flythrough 2 writers      the same with two writer threads (does a pool help?)
All use the same scene (flythrough's loader and light rig) and poses. "Whole processes" times the bare loop's
and render_frames' interpreters from start to exit (imports, scene loading, context creation included).
Peak RSS of a flythrough process after 10 and after 300 frames shows whether memory stays flat.
Prints numbers only; timings are never asserted.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from render_helpers import MESHES, orbit

BUNNY = MESHES / "bunny.ply"
FRAMES = 90
pytestmark = pytest.mark.skipif(not BUNNY.is_file(), reason=f"{BUNNY} is absent")


def _poses(n: int = FRAMES) -> np.ndarray:
    """(n, 4, 4) one orbit around the bunny, filling most of the frame."""
    import trimesh

    bounds = trimesh.load(BUNNY).bounds
    centre = bounds.mean(axis=0)
    radius = 0.5 * float(np.linalg.norm(bounds[1] - bounds[0]))
    return orbit(n, centre, 2.2 * radius, 0.8 * radius)


_BASELINE = textwrap.dedent(
    """
    import sys, time
    from pathlib import Path
    import imageio.v3 as iio
    from flythrough.gl.platform import load_pyrender
    from flythrough.scene.clip import clip_planes
    from flythrough.scene.scene import load_scene
    sys.path.insert(0, {tests!r})
    from bench_render import _poses
    pyrender = load_pyrender()
    width, height, out, write = {width}, {height}, {out!r}, {write}
    poses = _poses()
    scene = load_scene(Path({bunny!r}), None)  # the same scene and lights as flythrough renders
    near, far = clip_planes(scene.bounds, poses[:, :3, 3])
    renderer = pyrender.OffscreenRenderer(width, height)
    start = time.perf_counter()
    for index, pose in enumerate(poses):
        scene.set_camera(pose, fov=50.0, near=near[index], far=far[index], aspect=width / height)
        color, _ = renderer.render(scene.pyrender)
        if write:
            iio.imwrite(f"{{out}}/frame_{{index:06d}}.png", color)
    print(time.perf_counter() - start)
    """
)

_OFFSCREEN = textwrap.dedent(
    """
    import sys, time
    from pathlib import Path
    from flythrough.gl.offscreen import Offscreen
    from flythrough.scene.clip import clip_planes
    from flythrough.scene.scene import load_scene
    sys.path.insert(0, {tests!r})
    from bench_render import _poses
    width, height = {width}, {height}
    poses = _poses()
    scene = load_scene(Path({bunny!r}), None)
    near, far = clip_planes(scene.bounds, poses[:, :3, 3])
    with Offscreen(width, height) as gl:
        start = time.perf_counter()
        for index, pose in enumerate(poses):
            scene.set_camera(pose, fov=50.0, near=near[index], far=far[index], aspect=width / height)
            gl.render(scene.pyrender)
        print(time.perf_counter() - start)
    """
)

_FLYTHROUGH = textwrap.dedent(
    """
    import resource, sys, time
    sys.path.insert(0, {tests!r})
    from bench_render import _poses
    from flythrough.run.driver import RenderOptions, render_frames
    from flythrough.run.pipeline import Production
    from flythrough.scene.scene import load_scene
    poses = _poses({n})
    scene = load_scene(__import__("pathlib").Path({bunny!r}), None)
    start = time.perf_counter()
    render_frames(scene, Production.of_poses(poses, 50.0, width={width}, height={height}),
                  RenderOptions(out_dir=__import__("pathlib").Path({out!r}), quiet=True, workers={workers}))
    print(time.perf_counter() - start, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)
    """
)


def _python(code: str) -> tuple[list[float], float]:
    """Run code in a fresh interpreter; returns the numbers it prints and the wall time of the whole process."""
    start = time.perf_counter()
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=900)
    wall = time.perf_counter() - start
    assert done.returncode == 0, done.stderr
    return [float(v) for v in done.stdout.split()], wall


def _tests() -> str:
    return str(Path(__file__).resolve().parents[1] / "benchmarks")


def _baseline(width: int, height: int, *, write: bool) -> tuple[float, float]:
    with tempfile.TemporaryDirectory() as out:
        code = _BASELINE.format(tests=_tests(), width=width, height=height, out=out, write=write, bunny=str(BUNNY))
        (seconds,), wall = _python(code)
    return seconds, wall


def _offscreen(width: int, height: int) -> float:
    code = _OFFSCREEN.format(tests=_tests(), width=width, height=height, bunny=str(BUNNY))
    return _python(code)[0][0]


def _flythrough(width: int, height: int, *, n: int = FRAMES, workers: int = 1) -> tuple[float, float, float]:
    with tempfile.TemporaryDirectory() as out:
        code = _FLYTHROUGH.format(tests=_tests(), n=n, width=width, height=height, out=out, bunny=str(BUNNY),
                                  workers=workers)
        (seconds, rss), wall = _python(code)
    return seconds, wall, rss


@pytest.mark.parametrize(("width", "height", "repeats"), [(1280, 720, 2), (640, 480, 1)])
def test_throughput_against_bare_loop_and_render_alone(width, height, repeats, figures):
    runs = {"bare": [], "render": [], "flythrough renderer only": [], "flythrough": [], "flythrough 2 writers": []}
    walls = {"bare": [], "flythrough": []}
    for _ in range(repeats):  # interleaved, best of the repeats: the machine may be shared
        seconds, wall = _baseline(width, height, write=True)
        runs["bare"].append(seconds)
        walls["bare"].append(wall)
        runs["render"].append(_baseline(width, height, write=False)[0])
        runs["flythrough renderer only"].append(_offscreen(width, height))
        seconds, wall, _ = _flythrough(width, height)
        runs["flythrough"].append(seconds)
        walls["flythrough"].append(wall)
        runs["flythrough 2 writers"].append(_flythrough(width, height, workers=2)[0])
    fps = {name: FRAMES / min(times) for name, times in runs.items()}
    print(f"\n{width}x{height}, {FRAMES} frames of the bunny (best of {repeats}):")
    for name, value in fps.items():
        print(f"  {name:26s} {value:6.1f} fps   {value / fps['bare']:.2f}x bare   {value / fps['render']:.2f}x render")
        figures.add(f"render {width}x{height}: {name} fps", value, "fps")
    figures.add(f"render {width}x{height}: flythrough / bare loop", fps["flythrough"] / fps["bare"], "x", goal=">= 1.6")
    figures.add(f"render {width}x{height}: flythrough / render alone", fps["flythrough"] / fps["render"], "x",
                goal=">= 0.95")
    bare_wall, fly_wall = min(walls["bare"]), min(walls["flythrough"])
    print(f"  whole processes: bare {bare_wall:.2f} s, flythrough {fly_wall:.2f} s -> {bare_wall / fly_wall:.2f}x")
    figures.add(f"render {width}x{height}: whole process, bare / flythrough wall", bare_wall / fly_wall, "x",
                goal=">= 1.6")


def test_memory_is_flat_in_frame_count(figures):
    _, _, rss_10 = _flythrough(640, 480, n=10)
    _, _, rss_300 = _flythrough(640, 480, n=300)
    print(f"\npeak RSS at 640x480: {rss_10:.0f} MiB after 10 frames, {rss_300:.0f} MiB after 300 "
          f"({rss_300 / rss_10:.2f}x)")
    figures.add("render 640x480: peak RSS after 300 frames / after 10", rss_300 / rss_10, "x")

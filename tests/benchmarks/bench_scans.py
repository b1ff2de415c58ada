"""Large scans: flythrough's loading and rendering against the bare baseline, in the same run, one process each.

Two bumpy icospheres made here (subdivision 8: 1.3 M triangles, 9: 5.2 M), written as binary PLY:
  baseline   trimesh.load + pyrender.Mesh.from_trimesh + pyrender.OffscreenRenderer (a plain script), with
             four directional lights like flythrough's rig (the fragment work per triangle grows with them)
  flythrough load_scene + gl.Offscreen, the scene the `render` command draws
  draft      load_scene(max_triangles=500_000), the `render --draft` scene (a fresh cache each run)
Each runs in its own Python process, so its peak memory (ru_maxrss) is its own. Time to first frame runs
from after the imports to the first frame read back ("load": to the pyrender mesh, before the GPU upload);
per-frame time is the best of a few more frames, at 1280x720 with 4x MSAA, from one pose that fills most of
the frame. The ratios compare CPU seconds (of every thread, llvmpipe's included): on a shared machine wall
time drifts with the others' load by more than the differences measured (a load average of 8 on 2 cores
made the same baseline frame take 4 s in one run and 10 s in the next); wall times are printed beside them.
"draft again" reuses the first draft's cache; "CLI render" is ``flythrough render MESH --frames 0:1`` as a
user starts it (imports, the automatic orbit's framing and the scene checks included), "CLI again" the same
into another folder, the scene's geometry, framing points, orbit distance and crease split now in the user's
cache (a fresh folder per test run, tests/conftest.py). Target ratios (issue #17): first frame <= 1.2x, peak
memory <= 1.3x, per frame <= 1.05x; issue #25: CLI render <= 1.15x, CLI again <= 1.05x, at both sizes. The CLI
is charged what the baseline is not: its imports (1.3 s of CPU, 0.9 s of them the baseline's own pyrender,
trimesh and numpy) and the process's exit (0.4-0.5 s, most of it Mesa's teardown), about 0.5x of the 1.3 M
baseline. Measured (issue 25, 2 cores shared with four other sessions): CLI render 2.25-2.58x at 1.3 M,
1.82-2.11x at 5.2 M (2.61x and 2.22x before); CLI again 1.17-1.41x at 1.3 M (1.91x before; 3.6-4.6 s of CPU
against a baseline of 2.9-4.0 s), 0.55-0.77x at 5.2 M (1.43x before); per frame 0.87-1.00x (docs/scene.md,
"Speed of a scan's first frame", says what moved each). Prints numbers only; timings are never asserted.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

import numpy as np

TESTS = Path(__file__).resolve().parents[1]
SIZE = (1280, 720)
FRAMES = 2  # timed frames after the first (a 5.2 M-triangle frame takes seconds on llvmpipe)

_COMMON = """
import json, resource, sys, time
import numpy as np
sys.path.insert(0, {tests!r})
from render_helpers import look_at
from flythrough.gl.platform import load_pyrender
pyrender = load_pyrender()
import trimesh
path, (width, height), frames = {path!r}, {size!r}, {frames}
pose = look_at(np.array([0.0, 0.4, 2.7]), np.zeros(3))
def clock():
    return time.perf_counter(), time.process_time()  # wall, and CPU seconds of every thread of this process
def finish(start, loaded, first, render):
    walls, cpus = [], []
    for _ in range(frames):
        wall, cpu = clock(); render(); walls.append(clock()[0] - wall); cpus.append(clock()[1] - cpu)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(json.dumps({{"load": loaded[0] - start[0], "first": first[0] - start[0], "first_cpu": first[1] - start[1],
                      "frame": min(walls), "frame_cpu": min(cpus), "peak_mb": peak}}))
start = clock()
"""

_BASELINE = """
mesh = pyrender.Mesh.from_trimesh(trimesh.load(path))
loaded = clock()
scene = pyrender.Scene(bg_color=[0.1, 0.1, 0.1, 1.0], ambient_light=[0.3, 0.3, 0.3])
scene.add(mesh)
for angle in (0.0, 1.6, 3.2, 4.8):
    scene.add(pyrender.DirectionalLight(intensity=1.0), pose=look_at(np.array([np.cos(angle), 0.5, np.sin(angle)]),
                                                                      np.zeros(3)))
scene.add(pyrender.PerspectiveCamera(yfov=np.radians(50.0), znear=0.1, zfar=10.0, aspectRatio=width / height),
          pose=pose)
renderer = pyrender.OffscreenRenderer(width, height)
renderer.render(scene)
finish(start, loaded, clock(), lambda: renderer.render(scene))
"""

_FLYTHROUGH = """
from flythrough.gl.offscreen import Offscreen
from flythrough.scene.scene import load_scene
options = {options}
scene = load_scene(path, None, **options)
loaded = clock()
scene.set_camera(pose, fov=50.0, near=0.1, far=10.0, aspect=width / height)
with Offscreen(width, height) as gl:
    gl.render(scene.pyrender)
    finish(start, loaded, clock(), lambda: gl.render(scene.pyrender))
"""


def _bumpy_sphere(subdivisions: int, path: Path) -> int:
    """Write an icosphere with smooth bumps (radius 1 +- 3 %) as binary PLY; return its triangle count."""
    import trimesh

    sphere = trimesh.creation.icosphere(subdivisions=subdivisions)
    v = sphere.vertices
    radius = 1 + 0.03 * np.sin(9 * v[:, 0]) * np.sin(11 * v[:, 1]) * np.sin(13 * v[:, 2])
    trimesh.Trimesh(v * radius[:, None], sphere.faces, process=False).export(path)
    return len(sphere.faces)


def _run(body: str, path: Path, **fields: object) -> dict:
    code = textwrap.dedent(_COMMON.format(tests=str(TESTS), path=str(path), size=SIZE, frames=FRAMES)) + body.format(
        **fields
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=900, check=False)
    if result.returncode != 0:
        raise RuntimeError(result.stderr[-2000:])
    return json.loads(result.stdout.strip().splitlines()[-1])


def _cli_first_frame(path: Path, out: Path) -> dict:
    """Wall and CPU seconds of ``flythrough render MESH --frames 0:1`` (imports, the orbit's framing, the scene
    checks and the PNG included), as a user starts it."""
    import resource
    import time

    before, start = resource.getrusage(resource.RUSAGE_CHILDREN), time.perf_counter()
    command = [str(Path(sys.executable).with_name("flythrough")), "render", str(path), "-o", str(out),
               "--frames", "0:1", "--size", f"{SIZE[0]}x{SIZE[1]}", "--quiet"]
    subprocess.run(command, check=True, timeout=1800, capture_output=True)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
    return {"first": time.perf_counter() - start, "first_cpu": cpu}


def test_large_meshes_against_the_bare_baseline(figures):
    print()
    print(f"{'':>24} {'wall':>8} {'first frame':>17} {'per frame':>17}")
    print(f"{'mesh':>12} {'run':>11} {'load':>8} {'wall':>8} {'CPU':>8} {'wall':>8} {'CPU':>8} {'peak MB':>7}   "
          "ratios (CPU time)")
    with tempfile.TemporaryDirectory() as folder:
        for subdivisions in (8, 9):
            path = Path(folder) / f"bumpy{subdivisions}.ply"
            count = _bumpy_sphere(subdivisions, path)
            cache = Path(folder) / f"out{subdivisions}" / ".flythrough"
            draft = repr({"max_triangles": 500_000, "cache_dir": str(cache)})
            runs = {
                "baseline": _run(_BASELINE, path),
                "flythrough": _run(_FLYTHROUGH, path, options="{}"),
                "draft": _run(_FLYTHROUGH, path, options=draft),
                "draft again": _run(_FLYTHROUGH, path, options=draft),
            }
            base = runs["baseline"]
            for run_name, goal in (("CLI render", "<= 1.15"), ("CLI again", "<= 1.05")):  # again: the cache's
                cli = _cli_first_frame(path, Path(folder) / f"cli{subdivisions}-{len(goal)}-{run_name[-1]}")
                print(f"{count / 1e6:>10.1f} M {run_name:>11} {'':>8} {cli['first']:>6.2f} s "
                      f"{cli['first_cpu']:>6.2f} s {'':>17} {'':>7}   "
                      f"first {cli['first_cpu'] / base['first_cpu']:.2f}x (imports, framing, checks)")
                figures.add(f"scans {count / 1e6:.1f} M: {run_name} first frame / bare load + render (CPU)",
                            cli["first_cpu"] / base["first_cpu"], "x", goal=goal)
            for name, run in runs.items():
                ratios = ""
                if name == "flythrough":
                    figures.add(f"scans {count / 1e6:.1f} M: first frame / bare (CPU)",
                                run["first_cpu"] / base["first_cpu"], "x", goal="<= 1.2")
                    figures.add(f"scans {count / 1e6:.1f} M: per frame / bare (CPU)",
                                run["frame_cpu"] / base["frame_cpu"], "x", goal="<= 1.05")
                    ratios = (f"first {run['first_cpu'] / base['first_cpu']:.2f}x (<= 1.2)  "
                              f"peak {run['peak_mb'] / base['peak_mb']:.2f}x (<= 1.3)  "
                              f"frame {run['frame_cpu'] / base['frame_cpu']:.2f}x (<= 1.05)")
                elif name.startswith("draft"):
                    ratios = f"frame {run['frame_cpu'] / runs['flythrough']['frame_cpu']:.2f}x of full"
                print(f"{count / 1e6:>10.1f} M {name:>11} {run['load']:>6.2f} s {run['first']:>6.2f} s "
                      f"{run['first_cpu']:>6.2f} s {run['frame']:>6.2f} s {run['frame_cpu']:>6.2f} s "
                      f"{run['peak_mb']:>7.0f}   {ratios}")

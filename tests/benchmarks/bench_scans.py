"""Large scans: flythrough's loading and rendering against the bare baseline, in the same run, one process each.

Two bumpy icospheres made here (subdivision 8: 1.3 M triangles, 9: 5.2 M), written as binary PLY:
  baseline   trimesh.load + pyrender.Mesh.from_trimesh + pyrender.OffscreenRenderer (a plain script), with
             four directional lights like flythrough's rig (the fragment work per triangle grows with them)
  flythrough load_scene + gl.Offscreen, the scene the `render` command draws
  draft      load_scene(max_triangles=500_000), the `render --draft` scene (a fresh cache each run)
Each runs in its own Python process, so its peak memory (ru_maxrss) is its own. Time to first frame runs
from after the imports to the first frame read back ("load": to the pyrender mesh, before the GPU upload);
per-frame time is the best of a few more frames, at 1280x720 with 4x MSAA, from one pose that fills most of
the frame. The baseline and flythrough run twice, alternating, and keep their best times: the machine is
shared, and its load drifts by more than the differences measured. Target ratios (issue #17): first frame
<= 1.2x, peak memory <= 1.3x, per frame <= 1.05x. Prints numbers only; timings are never asserted.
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
from flythrough.gl import load_pyrender
pyrender = load_pyrender()
import trimesh
path, (width, height), frames = {path!r}, {size!r}, {frames}
pose = look_at(np.array([0.0, 0.4, 2.7]), np.zeros(3))
def finish(start, loaded, first, render):
    times = []
    for _ in range(frames):
        t = time.perf_counter(); render(); times.append(time.perf_counter() - t)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(json.dumps({{"load": loaded - start, "first": first - start, "frame": min(times), "peak_mb": peak}}))
start = time.perf_counter()
"""

_BASELINE = """
mesh = pyrender.Mesh.from_trimesh(trimesh.load(path))
loaded = time.perf_counter()
scene = pyrender.Scene(bg_color=[0.1, 0.1, 0.1, 1.0], ambient_light=[0.3, 0.3, 0.3])
scene.add(mesh)
for angle in (0.0, 1.6, 3.2, 4.8):
    scene.add(pyrender.DirectionalLight(intensity=1.0), pose=look_at(np.array([np.cos(angle), 0.5, np.sin(angle)]),
                                                                      np.zeros(3)))
scene.add(pyrender.PerspectiveCamera(yfov=np.radians(50.0), znear=0.1, zfar=10.0, aspectRatio=width / height),
          pose=pose)
renderer = pyrender.OffscreenRenderer(width, height)
renderer.render(scene)
finish(start, loaded, time.perf_counter(), lambda: renderer.render(scene))
"""

_FLYTHROUGH = """
from flythrough.gl import Offscreen
from flythrough.scene import load_scene
options = {options}
scene = load_scene(path, None, **options)
loaded = time.perf_counter()
scene.set_camera(pose, fov=50.0, near=0.1, far=10.0, aspect=width / height)
with Offscreen(width, height) as gl:
    gl.render(scene.pyrender)
    finish(start, loaded, time.perf_counter(), lambda: gl.render(scene.pyrender))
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


def _best(runs: list[dict]) -> dict:
    """Each measure's best (smallest) value over repeated runs of one kind."""
    return {key: min(run[key] for run in runs) for key in runs[0]}


def test_large_meshes_against_the_bare_baseline():
    print()
    print(f"{'mesh':>12} {'run':>11} {'load':>8} {'first frame':>12} {'per frame':>10} {'peak MB':>8}   ratios")
    with tempfile.TemporaryDirectory() as folder:
        for subdivisions in (8, 9):
            path = Path(folder) / f"bumpy{subdivisions}.ply"
            count = _bumpy_sphere(subdivisions, path)
            cache = Path(folder) / f"out{subdivisions}" / ".flythrough"
            draft = repr({"max_triangles": 500_000, "cache_dir": str(cache)})
            pairs = [(_run(_BASELINE, path), _run(_FLYTHROUGH, path, options="{}")) for _ in range(2)]
            runs = {
                "baseline": _best([a for a, _ in pairs]),
                "flythrough": _best([b for _, b in pairs]),
                "draft": _run(_FLYTHROUGH, path, options=draft),
                "draft again": _run(_FLYTHROUGH, path, options=draft),
            }
            base = runs["baseline"]
            for name, run in runs.items():
                ratios = ""
                if name == "flythrough":
                    ratios = (f"first {run['first'] / base['first']:.2f}x (<= 1.2)  "
                              f"peak {run['peak_mb'] / base['peak_mb']:.2f}x (<= 1.3)  "
                              f"frame {run['frame'] / base['frame']:.2f}x (<= 1.05)")
                elif name.startswith("draft"):
                    ratios = f"frame {run['frame'] / runs['flythrough']['frame']:.2f}x of full"
                print(f"{count / 1e6:>10.1f} M {name:>11} {run['load']:>6.2f} s {run['first']:>10.2f} s "
                      f"{run['frame']:>8.3f} s {run['peak_mb']:>8.0f}   {ratios}")

"""What the [look] costs a frame: each look against the plain frame of the same run, same poses, 1280x720.

The built-in "gallery" (the demo's street), 6 poses of one orbit, one sample a frame (MSAA 4), each frame as
the renderer makes it (flythrough.render.accumulate.render_exposure: the GL render and, with a look that
tone-maps, exposes, has an environment or eye-dome lighting, the post pass on the GPU, flythrough.gl.post: the
view resolved into textures, one full-screen pass to sRGB bytes, only those read back), the best of 3 rounds over
the looks in turn (a fresh context each, one warm-up frame then one timed pass over the poses), wall time and CPU
time (every thread of the process: llvmpipe's too; steadier on a shared machine, but numpy's one thread counts
once where llvmpipe's two count twice):
  plain      no [look]: the frames as they always were (the baseline of every ratio)
  rig        [look] with nothing on: the rebalanced rig only
  tone       tone_mapping = "aces" (half-float colour buffers, the curve and the sRGB encoding in the post pass)
  shadows    shadows = true (the key light's soft shadow: its map drawn once, the scene being static, and
             8 + 8 filter taps a pixel), no tone mapping
  studio     the studio preset (tone mapping, shadows and baked ambient occlusion, baked before the timing)
  occlusion  ambient_occlusion = "baked" alone (the factors are in the vertex colours: what it costs a frame
             is the triangles split for them, 89 k instead of 11 k)
  eyedome    eye_dome = true (the depth resolved into a texture, the 8-neighbour shading in the post pass on the
             8-bit colour)
  screen     ambient_occlusion = "screen" (the depth resolved into a texture, 16 directions of 6 steps a pixel
             and a bisection where one meets a surface, in the post pass on the 8-bit colour)
  environment  environment = "studio" (its diffuse light: three 4x4 quadratic forms per fragment, and its
             reflections: a trilinear look-up of the prefiltered map and a bilinear one of the BRDF table per
             fragment; half-float colour buffers and the post pass, as "tone")
  envback    environment = "studio" and background = "environment" (each pixel's view direction looked up in the
             map, a float texture, in the post pass too)
Also the reflections alone: the same environment-lit frames with and without them, the contexts interleaved,
wall and CPU time (steadier on shared cores). Also the crease split's cost on a 1.3 M-triangle sphere (normals
split at 30 degrees against none), and the baked ambient occlusion of a 1.3 M-triangle scene (a sphere on a
plane, read from a PLY) against loading it.
Prints numbers only; timings are never asserted. On a shared machine the wall-clock ratios are wide (at a load
of 7-11 on 2 cores the rig, which adds nothing, measured 1.04-1.75x); docs/look.md has the ratios measured with
the contexts interleaved, in CPU seconds of one rasteriser thread (shadows 1.46x, occlusion 3.24x, studio 5.96x).
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from render_helpers import orbit
from timer import best_time

LOOKS = {"plain": None, "rig": {}, "tone": {"tone_mapping": "aces"}, "shadows": {"shadows": True},
         "studio": {"preset": "studio"}, "occlusion": {"ambient_occlusion": "baked"}, "eyedome": {"eye_dome": True},
         "screen": {"ambient_occlusion": "screen"},
         "environment": {"environment": "studio"}, "envback": {"environment": "studio", "background": "environment"}}


def test_look_costs_against_the_plain_frame():
    from flythrough.render.frame import offscreen, render_frame
    from flythrough.render.job import RenderJob
    from flythrough.run.pipeline import Production
    from flythrough.scene.scene import load_scene
    from flythrough.spec.look import Look

    width, height = 1280, 720
    jobs = {}
    for name, fields in LOOKS.items():
        scene = load_scene(None, "gallery", look=None if fields is None else Look.model_validate(fields))
        centre = scene.bounds.mean(axis=0)
        poses = orbit(6, centre, 0.4 * float(np.ptp(scene.bounds[:, 0])), 4.0)
        production = Production.of_poses(poses, 55.0, width=width, height=height)
        jobs[name] = RenderJob(scene=scene, poses=poses, fov=production.fov, near=np.full(6, 0.1),
                               far=np.full(6, 200.0), width=width, height=height, exposure=production.exposure)
    seconds = {name: math.inf for name in LOOKS}
    cpu = dict(seconds)
    for _ in range(3):  # the looks taken in turn, so a burst of other load hits them alike
        for name, job in jobs.items():
            with offscreen(job) as gl:
                render_frame(job, gl, 0)  # warm-up: shaders compiled, buffers made
                wall, work = time.perf_counter(), time.process_time()
                for i in range(6):
                    render_frame(job, gl, i)
                seconds[name] = min(seconds[name], (time.perf_counter() - wall) / 6)
                cpu[name] = min(cpu[name], (time.process_time() - work) / 6)
    for name, value in seconds.items():
        print(f"{name:11s} {value * 1000:7.1f} ms/frame  {value / seconds['plain']:5.2f}x plain   CPU "
              f"{cpu[name] * 1000:7.1f} ms  {cpu[name] / cpu['plain']:5.2f}x")


def test_reflections_cost_against_the_diffuse_environment():
    import time

    from flythrough.gl.offscreen import Offscreen
    from flythrough.render.frame import render_frame
    from flythrough.render.job import RenderJob
    from flythrough.run.pipeline import Production
    from flythrough.scene.reflections import specular_light
    from flythrough.scene.scene import load_scene
    from flythrough.spec.look import Look

    width, height = 1280, 720
    scene = load_scene(None, "gallery", look=Look(environment="studio"))
    poses = orbit(6, scene.bounds.mean(axis=0), 0.4 * float(np.ptp(scene.bounds[:, 0])), 4.0)
    production = Production.of_poses(poses, 55.0, width=width, height=height)
    job = RenderJob(scene=scene, poses=poses, fov=production.fov, near=np.full(6, 0.1), far=np.full(6, 200.0),
                    width=width, height=height, exposure=production.exposure)
    start = time.process_time()
    light = specular_light.__wrapped__(scene.environment)
    print(f"prefiltering the studio and the BRDF table: {time.process_time() - start:.2f} s of CPU")
    lit = {"diffuse": {}, "reflected": {"specular": light}}
    seconds = {name: {"wall": [], "cpu": []} for name in lit}
    for _ in range(4):
        for name, extra in lit.items():
            with Offscreen(width, height, hdr=True, irradiance=scene.environment.irradiance, **extra) as gl:
                for clock, kind in ((time.perf_counter, "wall"), (time.process_time, "cpu")):
                    seconds[name][kind].append(best_time(lambda gl=gl: [render_frame(job, gl, i) for i in range(6)],
                                                         1, clock) / 6)
    for name, times in seconds.items():
        print(f"{name:9s} wall {min(times['wall']) * 1000:6.1f} ms/frame  cpu {min(times['cpu']) * 1000:6.1f} ms/frame")


def test_crease_split_cost():
    import trimesh

    from flythrough.scene.meshes import crease_split

    sphere = trimesh.creation.icosphere(subdivisions=8)  # 1.3 M triangles
    start = time.perf_counter()
    sphere.face_adjacency_angles  # noqa: B018  (trimesh's adjacency, cached on the mesh: timed on its own)
    adjacency = time.perf_counter() - start
    start = time.perf_counter()
    source, _ = crease_split(sphere, 30.0)
    split = time.perf_counter() - start
    print(f"crease split of {len(sphere.faces) / 1e6:.1f} M triangles: adjacency {adjacency:.2f} s, "
          f"split {split:.2f} s, {len(source)} vertices of {len(sphere.vertices)}")


def test_baked_occlusion_cost_against_the_load(tmp_path, monkeypatch):
    import trimesh

    from flythrough.scene.scene import load_scene
    from flythrough.spec.look import Look

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    sphere = trimesh.creation.icosphere(subdivisions=8, radius=1.0)  # 1.3 M triangles
    sphere.apply_translation((0.0, 1.0, 0.0))
    floor = trimesh.creation.box(extents=(6.0, 0.02, 6.0))
    floor.apply_translation((0.0, -0.01, 0.0))
    path = tmp_path / "scan.ply"
    trimesh.util.concatenate([sphere, floor]).export(path)
    seconds = {}
    for name, look in (("load", Look()), ("baked", Look(ambient_occlusion="baked")),
                       ("cached", Look(ambient_occlusion="baked"))):
        start = time.perf_counter()
        load_scene(path, None, look=look, crease_angle=30.0)
        seconds[name] = time.perf_counter() - start
    faces = len(sphere.faces) + len(floor.faces)
    print(f"baked occlusion of {faces / 1e6:.2f} M triangles: load {seconds['load']:.1f} s, with the bake "
          f"{seconds['baked']:.1f} s (the bake {seconds['baked'] - seconds['load']:.1f} s), from the cache "
          f"{seconds['cached']:.1f} s")

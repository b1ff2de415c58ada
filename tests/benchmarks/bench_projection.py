"""360° frames against perspective ones: the demo street at 3840x1920 equirectangular (six cube faces of 1227 px,
resampled) against 1920x1080 perspective, same process, same frames, through render_frames (PNGs written).

Goal (issue 27): an equirectangular 3840x1920 frame costs at most 6.5x a perspective 1920x1080 one. The frame's
plan (which face pixels make each frame pixel) is built once per shot and process and timed on its own; the
per-frame cost is split into the six face renders, the resampling and the rest (PNG encoding, writing).
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from flythrough.run.driver import RenderOptions, render_frames
from flythrough.run.pipeline import produce
from flythrough.scene.scene import load_scene
from flythrough.spec import load_spec

DEMO = Path(__file__).resolve().parents[2] / "scenes" / "demo" / "demo.toml"
FRAMES = "60:64"  # the street seen all round, mid-flight
COUNT = 4
GOAL = 6.5


def _shot(projection: str):
    written = load_spec(DEMO)
    return written.model_copy(update={"camera": written.camera.model_copy(update={"projection": projection})})


def _seconds(shot, size: tuple[int, int], scene) -> float:
    """Seconds per frame of render_frames over FRAMES (best of two runs into fresh directories)."""
    production = produce(shot, size=size)
    best = float("inf")
    for _ in range(2):
        with tempfile.TemporaryDirectory() as out:
            start = time.perf_counter()
            render_frames(scene, production, RenderOptions(out_dir=Path(out), frames=FRAMES, quiet=True))
            best = min(best, (time.perf_counter() - start) / COUNT)
    return best


def test_an_equirectangular_frame_costs_at_most_six_and_a_half_perspective_ones():
    from flythrough.render import projection

    shot = _shot("perspective")
    scene = load_scene(None, "gallery", background=shot.scene.background, ambient=shot.scene.ambient)
    perspective = _seconds(shot, (1920, 1080), scene)
    pano = _shot("equirectangular")
    lens = produce(pano, size=(3840, 1920)).lens
    start = time.perf_counter()
    made = projection.plan(lens, 3840, 1920)
    planning = time.perf_counter() - start
    timings = {"faces": 0.0, "resample": 0.0}
    render, resample = projection.Offscreen.render, made.weights.__class__.__matmul__

    def timed(name, function):
        def run(*args, **kwargs):
            begin = time.perf_counter()
            try:
                return function(*args, **kwargs)
            finally:
                timings[name] += time.perf_counter() - begin
        return run

    projection.Offscreen.render = timed("faces", render)
    made.weights.__class__.__matmul__ = timed("resample", resample)
    try:
        equirectangular = _seconds(pano, (3840, 1920), scene)
    finally:
        projection.Offscreen.render = render
        made.weights.__class__.__matmul__ = resample
    faces, resampling = (timings[name] / (2 * COUNT) for name in ("faces", "resample"))
    ratio = equirectangular / perspective
    print(f"\nperspective 1920x1080: {perspective:.3f} s/frame; equirectangular 3840x1920: {equirectangular:.3f} "
          f"s/frame = {ratio:.2f}x (goal <= {GOAL}x): six {made.size[0]} px faces {faces:.3f} s, resampling "
          f"{resampling:.3f} s, the rest {equirectangular - faces - resampling:.3f} s; the plan, once per shot: "
          f"{planning:.1f} s, {made.weights.nnz / 1e6:.0f} M weights")
    assert np.isfinite(ratio) and ratio <= GOAL

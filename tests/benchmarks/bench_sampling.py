"""Cost of the sample accumulator (run by `make bench`): K samples should cost about K single renders.

The demo shot (the built-in gallery, 1280x720) with a 180-degree shutter and 8 motion samples: FRAMES
frames rendered through the accumulator (8 renders averaged in linear light, one PNG per frame) against the same
8 x FRAMES sub-frame poses rendered as separate single-sample frames (8 PNGs per frame), both by render_frames
into fresh directories, interleaved, best of the repeats. Goal (issue 14): a ratio of at most 1.1.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from render_helpers import render_poses
from timer import best_time

from flythrough.animation.camera import shot_poses
from flythrough.animation.exposure import shot_exposure
from flythrough.scene.scene import load_scene
from flythrough.spec import load_spec

DEMO = Path(__file__).resolve().parents[2] / "scenes" / "demo" / "demo.toml"
FRAMES = 4
SAMPLES = 8


def test_eight_motion_samples_against_eight_single_renders(figures) -> None:
    shot = load_spec(DEMO)
    shot = shot.model_copy(update={"camera": shot.camera.model_copy(update={"shutter": 0.5,
                                                                               "motion_samples": SAMPLES})})
    middle = range(len(shot_poses(shot)) // 2, len(shot_poses(shot)) // 2 + FRAMES)
    exposure = shot_exposure(shot)
    assert exposure.samples == SAMPLES
    poses = shot_poses(shot)
    scene = load_scene(None, "gallery", background=shot.scene.background, ambient=shot.scene.ambient)
    size = {"width": shot.output.width, "height": shot.output.height, "quiet": True}
    frames = f"{middle.start}:{middle.stop}"
    singles = exposure.camera_to_world[middle.start:middle.stop].reshape(-1, 4, 4)
    single_fov = exposure.fov[middle.start:middle.stop].reshape(-1)

    def accumulated() -> None:
        with tempfile.TemporaryDirectory() as out:
            render_poses(scene, poses.camera_to_world, poses.fov, out_dir=Path(out), frames=frames,
                          exposure=exposure, **size)

    def separate() -> None:
        with tempfile.TemporaryDirectory() as out:
            render_poses(scene, singles, single_fov, out_dir=Path(out), **size)

    times = {"accumulated": [], "separate": []}
    for _ in range(2):  # interleaved: the machine may be shared
        times["accumulated"].append(best_time(accumulated, repeats=1))
        times["separate"].append(best_time(separate, repeats=1))
    accumulated_s, separate_s = min(times["accumulated"]), min(times["separate"])
    ratio = accumulated_s / separate_s
    print(f"\n{FRAMES} frames x {SAMPLES} motion samples at {shot.output.width}x{shot.output.height}: "
          f"accumulated {accumulated_s:.2f} s ({accumulated_s / (FRAMES * SAMPLES) * 1e3:.0f} ms a sample), "
          f"{FRAMES * SAMPLES} separate single-sample frames {separate_s:.2f} s: ratio {ratio:.2f} (goal <= 1.1)")
    figures.add("sampling: 8 accumulated samples / 8 single renders", ratio, "x", goal="<= 1.1")

"""Encoding 240 frames of 1280x720 to mp4: flythrough against imageio's writer in a plain loop (`make bench`).

Both use the same ffmpeg and settings (libx264, CRF 18, yuv420p, no rescaling), so the ratio measures the
pipeline: flythrough decodes the next PNGs in a thread while ffmpeg encodes, the plain loop decodes and
encodes in turn (ffmpeg, a separate process, already encodes while Python decodes; the thread adds decoding
while a full pipe would block). On 2 cores libx264 takes most of the CPU, so expect a ratio near 1. Each is
timed three times, alternating, and the best is kept (the machine is shared); CPU seconds (Python and ffmpeg)
are printed too, being less sensitive to other load. Goal (issue 6): ratio <= 1, flythrough not slower.
"""

from __future__ import annotations

import resource
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import cv2
import imageio.v2 as imageio
import numpy as np

from flythrough.output.video import encode_video

WIDTH, HEIGHT, COUNT, FPS, CRF = 1280, 720, 240, 30, 18


def write_frames(folder: Path) -> list[Path]:
    """COUNT render-like frames: a shaded, textured field moving across the view (smooth with edges)."""
    folder.mkdir()
    y, x = np.mgrid[0:HEIGHT, 0:WIDTH].astype(np.float32)
    rng = np.random.default_rng(3)
    texture = cv2.GaussianBlur(rng.random((HEIGHT, WIDTH * 2)).astype(np.float32), (0, 0), 3) * 60
    light = 120 + 60 * np.sin(x / 90) * np.cos(y / 70)
    paths = [folder / f"frame_{i:06d}.png" for i in range(COUNT)]

    def write(i: int) -> None:
        shade = light + texture[:, 4 * i : 4 * i + WIDTH]
        image = np.stack([shade, shade * 0.8 + 30, 200 - shade * 0.5], axis=-1).clip(0, 255).astype(np.uint8)
        cv2.imwrite(str(paths[i]), image)

    with ThreadPoolExecutor(2) as pool:
        list(pool.map(write, range(COUNT)))
    return paths


def plain_loop(paths: list[Path], output: Path) -> None:
    writer = imageio.get_writer(
        output, format="FFMPEG", fps=FPS, codec="libx264", quality=None, macro_block_size=1,
        pixelformat="yuv420p", output_params=["-crf", str(CRF), "-movflags", "+faststart"],
    )  # fmt: skip
    with writer:
        for path in paths:
            writer.append_data(imageio.imread(path))


def cpu_seconds() -> float:
    """CPU time of this process and its finished children (ffmpeg)."""
    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def timed(function) -> tuple[float, float]:
    """(wall, cpu) seconds of one call."""
    start, cpu = time.perf_counter(), cpu_seconds()
    function()
    return time.perf_counter() - start, cpu_seconds() - cpu


def test_encode_mp4_against_plain_imageio_loop(tmp_path, figures) -> None:
    paths = write_frames(tmp_path / "frames")
    decode, _ = timed(lambda: [imageio.imread(p) for p in paths])
    loop, ours = [], []
    for round_ in range(3):
        loop.append(timed(lambda r=round_: plain_loop(paths, tmp_path / f"loop{r}.mp4")))
        ours.append(timed(lambda r=round_: encode_video(tmp_path / "frames", tmp_path / f"ours{r}.mp4", crf=CRF)))
    with imageio.get_reader(tmp_path / "ours0.mp4") as reader:
        assert reader.get_meta_data()["size"] == (WIDTH, HEIGHT)
    (best_loop, _), (best_ours, _) = min(loop), min(ours)
    print(f"\n{COUNT} frames {WIDTH}x{HEIGHT} -> mp4 (libx264 CRF {CRF}); PNG decoding alone {decode:.2f} s")
    for name, runs in (("plain imageio loop", loop), ("flythrough", ours)):
        wall, cpu = min(runs)
        listed = ", ".join(f"{w:.1f}" for w, _ in runs)
        print(f"{name:<19} best {wall:6.2f} s wall ({COUNT / wall:5.1f} fps), {cpu:6.2f} s CPU; runs {listed}")
    print(f"ratio flythrough / plain loop: {best_ours / best_loop:.2f} wall (goal <= 1), "
          f"{min(ours)[1] / min(loop)[1]:.2f} CPU")
    figures.add("video: flythrough mp4 / plain imageio loop, wall", best_ours / best_loop, "x", goal="<= 1")

"""PNG encoders at equal output: the same rendered frames, each encoding decoded back to the same pixels.

Eight 1280x720 frames of the bunny orbit (flythrough's renderer) are encoded by each candidate; an encoding
counts only if it decodes to exactly the frame (lossless), and its size is printed beside its time:
  OpenCV default       cv2.imencode with no parameters: flythrough's encoder (SUB filter, zlib level 1, RLE)
  OpenCV level N       the same with IMWRITE_PNG_COMPRESSION N (its default filters and strategy)
  Pillow level N       PIL.Image.save(format="PNG", compress_level=N); 6 is Pillow's default
  imageio              imageio.v3.imwrite(extension=".png") (Pillow underneath, its defaults)
  imagecodecs          imagecodecs.png_encode / spng_encode, when that package is installed (it is not a
                       dependency; the benchmark says so and goes on without it)
Times are CPU seconds of this thread (process_time: steadier than wall time on a shared machine), best of
REPEATS; the ratio is to OpenCV's default. Prints numbers only; timings are never asserted.
"""

from __future__ import annotations

import io
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from bench_render import BUNNY, _poses

FRAMES = 8
SIZE = (1280, 720)
REPEATS = 3
pytestmark = pytest.mark.skipif(not BUNNY.is_file(), reason=f"{BUNNY} is absent")


def _frames() -> list[np.ndarray]:
    from flythrough.gl.offscreen import Offscreen
    from flythrough.scene.clip import clip_planes
    from flythrough.scene.scene import load_scene

    poses = _poses(FRAMES)
    scene = load_scene(BUNNY, None)
    near, far = clip_planes(scene.bounds, poses[:, :3, 3])
    width, height = SIZE
    with Offscreen(width, height) as gl:
        frames = []
        for index, pose in enumerate(poses):
            scene.set_camera(pose, fov=50.0, near=near[index], far=far[index], aspect=width / height)
            frames.append(np.ascontiguousarray(gl.render(scene.pyrender).color))
    return frames


def _encoders() -> dict[str, Callable[[np.ndarray], bytes]]:
    import cv2
    import imageio.v3 as iio
    from PIL import Image

    from flythrough.output.files import encode_png

    def opencv(level: int) -> Callable[[np.ndarray], bytes]:
        return lambda image: cv2.imencode(".png", cv2.cvtColor(image, cv2.COLOR_RGB2BGR),
                                          [cv2.IMWRITE_PNG_COMPRESSION, level])[1].tobytes()

    def pillow(level: int) -> Callable[[np.ndarray], bytes]:
        def encode(image: np.ndarray) -> bytes:
            buffer = io.BytesIO()
            Image.fromarray(image).save(buffer, format="PNG", compress_level=level)
            return buffer.getvalue()

        return encode

    encoders = {"OpenCV default (flythrough)": encode_png, "OpenCV level 0": opencv(0), "OpenCV level 1": opencv(1),
                "OpenCV level 3": opencv(3), "Pillow level 1": pillow(1), "Pillow level 6": pillow(6),
                "imageio": lambda image: iio.imwrite("<bytes>", image, extension=".png")}
    try:
        import imagecodecs
    except ImportError:
        print("imagecodecs is not installed: its encoders are not measured")
        return encoders
    encoders["imagecodecs png level 1"] = lambda image: bytes(imagecodecs.png_encode(image, level=1))
    if imagecodecs.SPNG.available:
        encoders["imagecodecs spng level 1"] = lambda image: bytes(imagecodecs.spng_encode(image, level=1))
    return encoders


def _decoded(data: bytes) -> np.ndarray:
    import cv2

    return cv2.cvtColor(cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_UNCHANGED), cv2.COLOR_BGR2RGB)


def test_png_encoders_at_equal_output(figures):
    frames = _frames()
    print(f"\n{FRAMES} frames {SIZE[0]}x{SIZE[1]} of the bunny, CPU ms a frame (best of {REPEATS}), kB a frame:")
    results = {}
    for name, encode in _encoders().items():
        encoded = [encode(frame) for frame in frames]
        lossless = all(np.array_equal(_decoded(data), frame) for data, frame in zip(encoded, frames, strict=True))
        best = float("inf")
        for _ in range(REPEATS):
            start = time.process_time()
            for frame in frames:
                encode(frame)
            best = min(best, (time.process_time() - start) / FRAMES)
        results[name] = (best, sum(map(len, encoded)) / FRAMES, lossless)
    base = results["OpenCV default (flythrough)"][0]
    for name, (seconds, size, lossless) in results.items():
        print(f"  {name:28s} {seconds * 1e3:7.1f} ms {size / 1e3:7.0f} kB   {seconds / base:5.2f}x the default"
              + ("" if lossless else "   NOT LOSSLESS"))
        figures.add(f"png: {name} CPU per frame / OpenCV default", seconds / base, "x")
        figures.add(f"png: {name} kB per frame", size / 1e3, "kB")
    figures.add("png: OpenCV default CPU per 1280x720 frame", base * 1e3, "ms")

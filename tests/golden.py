"""Golden files: images compared within a measured tolerance, pose tables compared to 1e-9, with reports.

Images
------
An image matches its golden when at most ``MAX_FRACTION`` of its pixels differ by more than ``THRESHOLD``
levels in their worst channel, its PSNR (over all channels) is at least ``MIN_PSNR`` dB, and the mean
absolute difference of the other pixels (those within the threshold, every channel) is at most
``MAX_MEAN_DIFFERENCE`` levels: the first two bound edge pixels flipping between rasterisers, the last a
shading change spread thinly over the whole image (a light a few percent brighter), which neither sees.

Measured on the four golden views (160x120 = 19200 pixels, MSAA and SSAA off, the flat-shaded ``shapes``
scene, tests/test_golden_images.py) on Debian 12, Mesa 22.3.6 llvmpipe (LLVM 15), 2 cores:

- run to run, 8 fresh processes: identical to the byte (max difference 0).
- ``LP_NUM_THREADS=1`` and ``=0`` (rasterising on one thread / in the calling thread) and
  ``LP_NATIVE_VECTOR_WIDTH=128`` (SSE instead of AVX2 shader code): identical to the byte.
- Mesa 25.0.7 llvmpipe (LLVM 19.1.7), Debian 13's, run from its packages unpacked beside Debian 12's (its
  ``ld-linux`` with ``--library-path``, ``LIBGL_DRIVERS_PATH`` and ``__EGL_VENDOR_LIBRARY_FILENAMES`` pointing
  there), default threads and ``LP_NUM_THREADS=1``: identical to Mesa 22.3.6, every byte, also for a view of
  the textured ``gallery``.
- ``GALLIUM_DRIVER=softpipe`` (with ``MESA_GL_VERSION_OVERRIDE=4.1``): Mesa's other software rasteriser, a
  different shader and raster implementation, as a harsher stand-in for driver changes to come: shading off
  by at most 4 levels, 1 edge pixel of 19200 (0.005%) on the other side of an edge (difference 189); PSNR
  >= 47.3 dB. (An earlier candidate view had 2 such pixels, 0.010%, PSNR 44.4 dB.)
- ``LP_PERF=no_mipmaps,no_linear`` (other texture filtering) leaves these views identical but moves 5.9% of a
  160x120 view of the textured ``gallery`` by more than 16 levels (PSNR 31.3 dB): so no golden shows textures
  or smooth shading, whose pixels depend on driver details.

Measured again after the rig moved to 0.7x with the headlight drawn (Debian 12, Mesa 22.3.6): softpipe
against llvmpipe moves one edge pixel (difference 175, shapes-low, PSNR 48.05 dB) and shades a few pixels of
shapes-front 2 levels off (PSNR 86.2 dB); the mean difference within the threshold is at most 0.0001 levels.
A light made brighter shifts every lit pixel by a level or less, which the threshold and PSNR let through
(max 3 levels, PSNR 43.9-50.0 dB, overlapping softpipe's 48.05) but the mean difference does not:

- the headlight 12% brighter: 0.33-1.37 levels (shapes-low the least); 5% brighter: 0.15-0.58;
- the key light 5% brighter: 0.68-0.85; the fill or back light 5% brighter: 0.12-0.20 and 0.17-0.32;
- the ambient light 5% brighter: 0.66-0.82.

``shapes-front-lens`` (the front view through a thin lens, 16 samples averaged in linear light on a 2 x 2
sub-pixel grid) matches its golden under softpipe as well.

So ``MAX_MEAN_DIFFERENCE = 0.1`` levels is 1000 times the rasterisers' difference and under every 5% light
change of every view; the tests assert that a 12% brighter headlight and a 5% brighter key light fail in every
view.

What must fail, measured on the same views against the correct render (the tests assert each is rejected):

- the camera moved right or up, or turned, by one pixel's worth: 1.7-3.9% of the pixels over the threshold,
  PSNR 21.6-25.5 dB (half a pixel still gives 0.9-2.0%);
- the fov 1 degree wider or narrower: 1.8-3.7%, PSNR 20.2-25.1 dB;
- one light of the rig off: key 49-76%, fill 2.7-5.8%, back 11.6-20.8%; the weak under light shows only on
  sides the low view sees, 0.60% there (difference up to 22 levels, PSNR 44.1 dB) (measured before the rig
  had the headlight as its fourth light);
- red and blue, or red and green, swapped: 10.6-19.3%, PSNR 15.0-21.5 dB.

So ``THRESHOLD = 16`` levels is four times the largest shading difference seen between rasterisers;
``MAX_FRACTION = 0.2%`` (38 pixels) is 19 times the most edge flips seen and a third of the smallest real
change (the under light); ``MIN_PSNR = 35`` dB lies between what rasterisers gave (>= 44.4 dB) and every
change but the under light (<= 30.8 dB), catching small changes spread over the whole image.

On a mismatch :func:`check_image` writes ``expected.png``, ``actual.png``, ``diff.png`` (the expected image
dimmed to grey, differences amplified 8x in yellow, red where over the threshold) and ``side_by_side.png`` into
``tests/golden-failures/<test name>/`` and names that folder in the failure.

Poses
-----
:func:`check_poses` compares a pose table (the JSON of ``flythrough poses``) entry by entry within
``POSE_TOLERANCE`` and names the first frame and field that differ.

Regenerating is explicit: ``pytest tests/test_golden_images.py tests/test_golden_flight.py --update-golden``
(``make golden-update`` runs it for the images) rewrites the golden files; a missing golden file fails and says so.
"""

from __future__ import annotations

import json
import math
import re
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

GOLDEN = Path(__file__).resolve().parent / "golden"
FAILURES = Path(__file__).resolve().parent / "golden-failures"

#: A pixel differs when its worst channel is off by more than this many levels (of 255).
THRESHOLD = 16
#: The fraction of pixels allowed to differ.
MAX_FRACTION = 0.002
#: The lowest PSNR (dB, over every channel) an image may have against its golden.
MIN_PSNR = 35.0
#: The largest mean absolute difference (levels) of the pixels within THRESHOLD, over their channels.
MAX_MEAN_DIFFERENCE = 0.1
#: Largest absolute difference allowed in any number of a golden pose table.
POSE_TOLERANCE = 1e-9

_UPDATE = "pytest tests/test_golden_images.py tests/test_golden_flight.py --update-golden"


@dataclass(frozen=True)
class Comparison:
    """How an image differs from its golden: pixel count, pixels over the threshold, worst difference, PSNR,
    mean difference of the pixels within the threshold."""

    pixels: int
    over: int
    max_difference: int
    psnr: float
    mean_difference: float

    @property
    def fraction(self) -> float:
        return self.over / self.pixels

    @property
    def ok(self) -> bool:
        return self.fraction <= MAX_FRACTION and self.psnr >= MIN_PSNR and self.mean_difference <= MAX_MEAN_DIFFERENCE

    def __str__(self) -> str:
        return (
            f"{self.over} of {self.pixels} pixels ({100 * self.fraction:.3f}%, allowed {100 * MAX_FRACTION:.3f}%) "
            f"differ by more than {THRESHOLD} levels, the most by {self.max_difference}; "
            f"PSNR {self.psnr:.2f} dB (floor {MIN_PSNR:.1f}); the others differ by {self.mean_difference:.3f} "
            f"levels on average (allowed {MAX_MEAN_DIFFERENCE})"
        )


def _difference(actual: np.ndarray, expected: np.ndarray) -> np.ndarray:
    """(h, w, c) int absolute difference of two uint8 images of one shape."""
    if actual.shape != expected.shape:
        raise ValueError(f"actual image has shape {actual.shape}, the golden {expected.shape}")
    return np.abs(actual.astype(np.int16) - expected.astype(np.int16))


def compare(actual: np.ndarray, expected: np.ndarray) -> Comparison:
    """Compare two (h, w, c) uint8 images of the same shape."""
    difference = _difference(actual, expected)
    worst = difference.max(axis=-1)
    mse = float(np.mean(difference.astype(np.float64) ** 2))
    psnr = math.inf if mse == 0 else 10.0 * math.log10(255.0**2 / mse)
    within = difference[worst <= THRESHOLD]
    return Comparison(
        pixels=worst.size, over=int((worst > THRESHOLD).sum()), max_difference=int(worst.max()), psnr=psnr,
        mean_difference=float(within.mean()) if within.size else 0.0,
    )


def diff_image(actual: np.ndarray, expected: np.ndarray) -> np.ndarray:
    """(h, w, 3) uint8 picture of the difference: the golden as dim grey, differences 8x in yellow, red where
    a pixel is over the threshold."""
    worst = _difference(actual, expected).max(axis=-1)
    grey = expected[..., :3].astype(np.float64).mean(axis=-1) / 3.0
    picture = np.repeat(grey[..., None], 3, axis=-1)
    amplified = np.minimum(8.0 * worst, 255.0)
    picture[..., 0] = np.maximum(picture[..., 0], amplified)
    picture[..., 1] = np.maximum(picture[..., 1], amplified)
    picture[worst > THRESHOLD] = (255.0, 0.0, 0.0)
    return np.rint(picture).astype(np.uint8)


def failure_dir(test_name: str) -> Path:
    """``tests/golden-failures/<test name>/``, emptied, with characters unsafe in file names replaced."""
    folder = FAILURES / re.sub(r"[^A-Za-z0-9_.=-]+", "_", test_name).strip("_")
    shutil.rmtree(folder, ignore_errors=True)
    folder.mkdir(parents=True)
    return folder


def _write_failure(folder: Path, actual: np.ndarray, expected: np.ndarray) -> None:
    Image.fromarray(actual).save(folder / "actual.png")
    Image.fromarray(expected).save(folder / "expected.png")
    if actual.shape == expected.shape:
        diff = diff_image(actual, expected)
        Image.fromarray(diff).save(folder / "diff.png")
        gap = np.full((actual.shape[0], 4, 3), 255, dtype=np.uint8)
        row = np.concatenate([expected[..., :3], gap, actual[..., :3], gap, diff], axis=1)
        Image.fromarray(row).save(folder / "side_by_side.png")


def read_png(path: Path) -> np.ndarray:
    """(h, w, c) uint8 pixels of a PNG."""
    with Image.open(path) as image:
        return np.asarray(image).copy()


def check_image(name: str, actual: np.ndarray, *, test_name: str, update: bool) -> None:
    """Fail the test unless `actual` ((h, w, c) uint8) matches ``tests/golden/<name>.png``; with `update`,
    write it as the new golden instead."""
    path = GOLDEN / f"{name}.png"
    if update:
        path.parent.mkdir(parents=True, exist_ok=True)
        Image.fromarray(actual).save(path)
        return
    if not path.is_file():
        pytest.fail(f"golden image {path} is missing: create it with {_UPDATE}, look at it, and commit it")
    expected = read_png(path)
    if actual.shape != expected.shape:
        folder = failure_dir(test_name)
        _write_failure(folder, actual, expected)
        pytest.fail(f"{name}: rendered an image of shape {actual.shape}, the golden has {expected.shape}; "
                    f"both written to {folder}")
    result = compare(actual, expected)
    if not result.ok:
        folder = failure_dir(test_name)
        _write_failure(folder, actual, expected)
        pytest.fail(f"{name} differs from {path}: {result}; expected, actual and diff written to {folder}")


def _first_difference(actual: object, expected: object, where: str) -> str | None:
    """Where and how two JSON values first differ (numbers within POSE_TOLERANCE count as equal), or None."""
    if isinstance(expected, dict) and isinstance(actual, dict):
        if actual.keys() != expected.keys():
            return f"{where or 'the table'}: fields {sorted(actual)} instead of {sorted(expected)}"
        for key in expected:
            found = _first_difference(actual[key], expected[key], f"{where}.{key}" if where else key)
            if found:
                return found
        return None
    if isinstance(expected, list) and isinstance(actual, list):
        if len(actual) != len(expected):
            return f"{where}: {len(actual)} entries instead of {len(expected)}"
        for i, (a, e) in enumerate(zip(actual, expected, strict=True)):
            found = _first_difference(a, e, f"{where}[{i}]")
            if found:
                return found
        return None
    numbers = (int, float)
    if isinstance(expected, numbers) and isinstance(actual, numbers) and not isinstance(actual, bool):
        if abs(actual - expected) <= POSE_TOLERANCE:
            return None
        return f"{where}: {actual!r} instead of {expected!r} (off by {abs(actual - expected):.3g})"
    return None if actual == expected else f"{where}: {actual!r} instead of {expected!r}"


def read_poses(name: str) -> dict:
    """The golden pose table ``tests/golden/<name>.json``; fails the test, saying how to make it, if missing."""
    path = GOLDEN / f"{name}.json"
    if not path.is_file():
        pytest.fail(f"golden pose table {path} is missing: create it with {_UPDATE}, check it, and commit it")
    return json.loads(path.read_text(encoding="utf-8"))


def check_poses(name: str, table: dict, *, update: bool) -> None:
    """Fail the test unless the pose table matches ``tests/golden/<name>.json`` within POSE_TOLERANCE, naming
    the first frame and field that differ and how many frames do; with `update`, write it instead."""
    path = GOLDEN / f"{name}.json"
    if update:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(table, indent=1) + "\n", encoding="utf-8")
        return
    expected = read_poses(name)
    found = _first_difference(table, expected, "")
    if found is None:
        return
    frames, golden_frames = table.get("frames"), expected.get("frames")
    count = ""
    if isinstance(frames, list) and isinstance(golden_frames, list) and len(frames) == len(golden_frames):
        differing = sum(_first_difference(a, e, "") is not None for a, e in zip(frames, golden_frames, strict=True))
        count = f" ({differing} of {len(frames)} frames differ)"
    pytest.fail(f"poses differ from {path} beyond {POSE_TOLERANCE:g}: first at {found}{count}; if the change "
                f"is intended, regenerate with {_UPDATE}")

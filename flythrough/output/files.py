"""Frame files: which frames to render (``--frames``, ``--shard``), encoding them and checking them on disk.

They are written by :mod:`flythrough.output.directory` through :func:`flythrough.safeio.write_atomic`. PNGs are encoded
with OpenCV: lossless, and of the well-kept encoders measured here the fastest (see tests/benchmarks).
"""

from __future__ import annotations

import contextlib
import io
import os
import re
import warnings
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from flythrough.errors import InputError, RenderError, VideoError, quoted
from flythrough.limits import MAX_FRAME_SIDE, max_frame_bytes
from flythrough.safeio import hash_regular, open_regular, read_regular

#: Numbers have at most 18 digits, so int() never meets its 4300-digit limit (a ValueError traceback).
_SLICE = re.compile(r"^\s*(-?\d{0,18})\s*(?::\s*(-?\d{0,18})\s*(?::\s*(-?\d{0,18})\s*)?)?$")
_IEND = b"\x00\x00\x00\x00IEND\xaeB`\x82"  # the last chunk of every PNG: length 0, type, CRC
_SHARD = re.compile(r"^\s*(\d{1,18})\s*/\s*(\d{1,18})\s*$")
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_LARGEST_FRAME = max_frame_bytes(MAX_FRAME_SIDE, MAX_FRAME_SIDE)


def parse_frames(text: str, count: int) -> range:
    """The frames of a shot of `count` frames chosen by `text`, Python slice syntax: "0:240:10", "100:", "42".

    A single index selects that frame alone; negative values count from the end; the end is exclusive. A
    selection of no frame is refused: "10:5" or "500:600" on 180 frames is a typo, not a request for nothing.
    """
    match = _SLICE.match(text)
    if match is None or not text.strip():
        raise InputError(f"--frames {text!r}: expected START:STOP[:STEP] (Python slice, end exclusive) or INDEX")
    start, stop, step = (int(g) if g else None for g in match.groups())
    if ":" not in text:
        if not -count <= start < count:
            raise InputError(f"--frames {text!r}: frame {start} is outside the shot's {count} frames")
        return range(count)[start : start + 1 or None]
    if step is not None and step <= 0:
        raise InputError(f"--frames {text!r}: the step must be a positive integer, got {step}")
    chosen = range(count)[start:stop:step]
    if not chosen:
        raise InputError(f"--frames {text!r} selects no frame: the shot's frames are 0:{count} (0 to {count - 1})")
    return chosen


def parse_shard(text: str) -> tuple[int, int]:
    """``I/N`` (I 0-based, e.g. ``$SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT``) -> (I, N)."""
    match = _SHARD.match(text)
    if match is None:
        raise InputError(f"--shard {text!r}: expected I/N with 0 <= I < N, e.g. 0/4")
    index, total = int(match[1]), int(match[2])
    if not 0 <= index < total:
        raise InputError(f"--shard {text!r}: need 0 <= I < N, got I={index}, N={total}")
    return index, total


def select_frames(
    count: int, *, frames: str | range | None = None, shard: str | tuple[int, int] | None = None
) -> np.ndarray:
    """(k,) int indices to render: `frames` (a slice string or range) first, then this shard's share of them.

    Shard I of N takes every N-th selected frame starting at the I-th, so the shares are disjoint, their
    union is the selection, and each shard gets frames from the whole shot (similar work per shard).
    """
    chosen = range(count) if frames is None else parse_frames(frames, count) if isinstance(frames, str) else frames
    indices = np.asarray(chosen, dtype=np.int64)
    if indices.size and (indices.min() < 0 or indices.max() >= count):
        raise InputError(f"frames {frames!r}: indices must lie in [0, {count})")
    shard = as_shard(shard)
    return indices if shard is None else indices[shard[0] :: shard[1]]


def as_shard(shard: str | tuple[int, int] | None) -> tuple[int, int] | None:
    """A shard given as "I/N" or (I, N), checked: (I, N) with 0 <= I < N; None stays None."""
    if shard is None or isinstance(shard, str):
        return None if shard is None else parse_shard(shard)
    index, total = (int(v) for v in shard)
    if not 0 <= index < total:
        raise InputError(f"shard {shard!r}: need 0 <= I < N")
    return index, total


# ---------------------------------------------------------------------------------------------------------------
# Encoding and writing


def encode_png(image: np.ndarray) -> bytes:
    """Lossless PNG of (h, w, 3) RGB or (h, w, 4) RGBA uint8, or (h, w) uint16 grey."""
    import cv2

    if image.ndim == 3:
        image = cv2.cvtColor(image, cv2.COLOR_RGB2BGR if image.shape[2] == 3 else cv2.COLOR_RGBA2BGRA)
    ok, data = cv2.imencode(".png", image)
    if not ok:
        raise RenderError(f"PNG encoding failed for an image of shape {image.shape}")
    return data.tobytes()


def encode_npy(array: np.ndarray) -> bytes:
    """The .npy file bytes of an array."""
    buffer = io.BytesIO()
    np.save(buffer, array)
    return buffer.getvalue()


def sha256_file(path: Path, limit: int) -> str | None:
    """Hex sha256 of a frame file's bytes read in chunks, None when it is not a regular file of at most
    ``limit`` bytes that can be read (it is then not a complete frame)."""
    try:
        return hash_regular(path, "frame", limit=limit)
    except (OSError, InputError):
        return None


@contextlib.contextmanager
def open_image(source: Path | io.BytesIO, what: str, *, limit: int | None = None) -> Iterator[object]:
    """A Pillow image opened from a file that may come from anyone: a path is opened as an untrusted file
    (:func:`flythrough.safeio.open_regular`: no symlink, no FIFO or device, at most ``limit`` bytes, default
    :func:`~flythrough.limits.max_frame_bytes` of the largest frame); one larger than Pillow's
    decompression-bomb limit is an InputError naming ``what``, one that cannot be read a VideoError."""
    from PIL import Image

    with contextlib.ExitStack() as stack:
        if not isinstance(source, io.BytesIO):
            try:
                source = stack.enter_context(open_regular(source, what, limit=limit or _LARGEST_FRAME))
            except FileNotFoundError:
                raise VideoError(f"cannot read {what}: it does not exist") from None
            _check_png_size(source, what)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", Image.DecompressionBombWarning)
                image = Image.open(source)
        except Image.DecompressionBombError as error:
            raise InputError(f"{what} is too large to decode safely ({error})") from None
        except OSError as error:
            raise VideoError(f"cannot read {what}: {error}") from None
        with image:
            yield image


def _check_png_size(handle: object, what: str) -> None:
    """InputError when an open PNG file is larger than a PNG of the size its IHDR chunk declares can be (a
    huge chunk, or a sparse file, would be read whole by Pillow); other files are left to Pillow."""
    head = handle.read(24)
    handle.seek(0)
    if len(head) < 24 or not head.startswith(_PNG_SIGNATURE) or head[12:16] != b"IHDR":
        return
    width, height = int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")
    size = os.fstat(handle.fileno()).st_size
    if size > max_frame_bytes(width, height):
        raise InputError(f"{what} is too large: {size} bytes, more than a {width}x{height} PNG can hold "
                         f"({max_frame_bytes(width, height)}); not a frame flythrough wrote (remove it)")


def png_complete(path: Path, width: int, height: int) -> bool:
    """Whether `path` is a whole PNG of `width` x `height` pixels: a regular file of at most
    :func:`~flythrough.limits.max_frame_bytes` that ends with the IEND chunk and every chunk's CRC checks out
    (a file cut anywhere, even in its last byte, fails; a FIFO, a symlink or a sparse giant is never read)."""
    try:
        data = read_regular(path, "frame", limit=max_frame_bytes(width, height))
        if not data.endswith(_IEND):
            return False
        with open_image(io.BytesIO(data), quoted(str(path))) as image:
            if image.format != "PNG" or image.size != (width, height):
                return False
            image.verify()
    except (OSError, SyntaxError, ValueError, VideoError):  # InputError is a ValueError
        return False
    return True


def npy_complete(path: Path, shape: tuple[int, ...]) -> bool:
    """Whether `path` is a whole .npy file whose array's shape starts with `shape`: a regular file (never
    followed, never a FIFO) whose header parses and whose size is exactly the header plus the data it declares.
    Only the header is read."""
    try:
        with open_regular(path, "pass file", limit=max_frame_bytes(shape[1], shape[0])) as handle:
            version = np.lib.format.read_magic(handle)
            if version not in ((1, 0), (2, 0), (3, 0)):
                return False
            read_header = (np.lib.format.read_array_header_1_0 if version == (1, 0)
                           else np.lib.format.read_array_header_2_0)
            found, _, dtype = read_header(handle, max_header_size=10_000)
            if dtype.hasobject or tuple(found[: len(shape)]) != tuple(shape):
                return False
            return os.fstat(handle.fileno()).st_size == handle.tell() + int(np.prod(found)) * dtype.itemsize
    except (OSError, ValueError, SyntaxError, TypeError):
        return False

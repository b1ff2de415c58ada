"""Frame directory -> video (mp4, webm, gif) and contact sheet.

Every format goes through the one ffmpeg that the ``imageio-ffmpeg`` wheel ships: raw RGB frames are piped
to it while a thread decodes the next PNGs, so decoding overlaps encoding. The video keeps the frames' size
exactly (no rescaling to macro blocks); odd sizes are padded to even on the right and bottom edge by
repeating the last column/row, because yuv420p stores chroma per 2x2 block. Outputs are written under a
temporary name in the same folder and renamed at the end, so a failed encode never leaves a half-written
file under the final name.
"""

from __future__ import annotations

import contextlib
import errno
import math
import numbers
import os
import re
import select
import signal
import stat
import subprocess
import sys
import tempfile
import time
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import numpy as np

from flythrough.errors import InputError, VideoError, quoted
from flythrough.output.directory import RenderDirectory
from flythrough.output.files import open_image
from flythrough.output.spherical import write_spherical
from flythrough.safeio import atomic_output, check_output, remove_stale_temps, scratch_file

DEFAULT_FPS = 30.0
MANIFEST = "manifest.json"
VIDEO_FORMATS = (".mp4", ".webm", ".gif")
_CRF_RANGE = {".mp4": 51, ".webm": 63}  # libx264 and libvpx-vp9 CRF scales both start at 0 (lossless/best)
_FRAME_NAME = re.compile(r"^(?P<prefix>.+)_(?P<index>\d{1,18})\.png$", re.IGNORECASE)
_PREFETCH = 4  # decoded frames kept ahead of the encoder
_PALETTE_SAMPLES = 64  # frames the GIF palette is computed from
SHEET_GAP = 4  # pixels between and around the thumbnails
SHEET_LABEL = 16  # pixels of label strip under each thumbnail
SHEET_DEFAULT_COUNT = 16


@dataclass(frozen=True)
class Frames:
    """The frames of one rendered shot, in playback order.

    paths : the PNG files, sorted by index
    indices : (n,) int, the frame number of each path
    fps : the render manifest's frame rate, None without a manifest
    size : (width, height) of every frame
    sphere : the stereo mode ("mono", "top-bottom") when the manifest says the frames are equirectangular
    panoramas, else None
    """

    paths: tuple[Path, ...]
    indices: np.ndarray
    fps: float | None
    size: tuple[int, int]
    sphere: str | None = None


def find_frames(frames_dir: Path | str, *, allow_gaps: bool = False) -> Frames:
    """The frames of ``frames_dir``, checked: none missing (unless ``allow_gaps``), all of one size.

    With a ``manifest.json`` the frames are the manifest's ``frame_count`` files named by its
    ``frame_pattern``; without one, every ``<prefix>_<digits>.png`` file, and a gap between the lowest and
    the highest number counts as missing.
    """
    frames_dir = Path(frames_dir)
    if not frames_dir.is_dir():
        raise InputError(f"frames directory {quoted(str(frames_dir))} does not exist or is not a directory")
    manifest = frames_dir / MANIFEST
    data = RenderDirectory(frames_dir).read_manifest(require_hash=False)
    if data is not None:
        present, fps = RenderDirectory(frames_dir).present_frames(data), data.get("fps")
        wanted = np.arange(data["frame_count"], dtype=np.int64)
    else:
        present, fps = _scan_frames(frames_dir), None
        keys = sorted(present)
        wanted = np.arange(keys[0], keys[-1] + 1, dtype=np.int64) if keys else np.zeros(0, dtype=np.int64)
    if not present:
        where = f"named by {manifest}" if data is not None else "matching '<prefix>_<digits>.png'"
        raise InputError(f"no frames {where} in {str(frames_dir)!r}")
    missing = wanted[~np.isin(wanted, np.fromiter(present, dtype=np.int64))]
    if missing.size and not allow_gaps:
        raise InputError(
            f"{missing.size} of {wanted.size} frames missing in {str(frames_dir)!r}: indices "
            f"{_ranges(missing)} (pass --allow-gaps to encode the frames that exist)"
        )
    indices = np.array(sorted(present), dtype=np.int64)
    paths = tuple(present[int(i)] for i in indices)
    return Frames(paths=paths, indices=indices, fps=fps, size=_common_size(paths), sphere=_sphere(data))


def _sphere(manifest: dict | None) -> str | None:
    """The stereo mode of a manifest whose lens is equirectangular (the manifest is untrusted: anything else
    in its lens is not a panorama)."""
    lens = (manifest or {}).get("lens")
    if not isinstance(lens, dict) or lens.get("projection") != "equirectangular":
        return None
    return "top-bottom" if lens.get("stereo") == "top-bottom" else "mono"


def encode_video(
    frames_dir: Path | str,
    output: Path | str,
    *,
    fps: float | None = None,
    crf: int = 18,
    repeat: int = 1,
    overwrite: bool = False,
    allow_gaps: bool = False,
    progress: bool = False,
    scale: float | None = None,
    width: int | None = None,
    spherical: bool | None = None,
) -> Path:
    """Encode the frames of ``frames_dir`` into ``output`` (.mp4 H.264, .webm VP9, .gif); returns its path.

    fps : frames per second; None takes the render manifest's fps, else 30. When the manifest gives the
        render's rate, another fps keeps the shot's duration: frames are skipped (or held) to the new rate,
        so ``fps=10`` of a 30 fps render is a third of the frames. Without a manifest the frames play at fps.
        A GIF stores per-frame delays in hundredths of a second, so it plays at 100 / round(100 / fps).
    scale, width : shrink (or grow) the video: by a factor, or to a width with the aspect kept (one of the
        two; Lanczos). mp4/webm sizes are rounded to even; the frames on disk are untouched.
    spherical : mark an mp4 as a 360° video (:mod:`flythrough.output.spherical`); None: when the render's
        manifest says its frames are equirectangular (the stereo mode comes from it too).
    crf : constant rate factor, lower is better (libx264 0..51, VP9 0..63); not used for GIF.
    repeat : play the sequence this many times (for short loops); a GIF loops forever in any case.
    progress : show a progress bar on stderr.
    """
    output = Path(output)
    suffix = output.suffix.lower()
    if suffix not in VIDEO_FORMATS:
        raise InputError(f"output {str(output)!r}: unknown video format {suffix!r}, expected one of "
                         f"{', '.join(VIDEO_FORMATS)}")
    if fps is not None and not (isinstance(fps, numbers.Real) and math.isfinite(fps) and fps > 0):
        raise InputError(f"fps must be a positive number, got {fps!r}")
    if suffix in _CRF_RANGE and not (isinstance(crf, int) and 0 <= crf <= _CRF_RANGE[suffix]):
        raise InputError(f"crf must be an integer in 0..{_CRF_RANGE[suffix]} for {suffix}, got {crf!r}")
    if not (isinstance(repeat, int) and repeat >= 1):
        raise InputError(f"repeat must be an integer >= 1, got {repeat!r}")
    if spherical and suffix != ".mp4":
        raise InputError(f"output {str(output)!r}: spherical-video metadata is written into mp4 files only")
    _check_output(output, overwrite=overwrite)
    frames = find_frames(frames_dir, allow_gaps=allow_gaps)
    gif = suffix == ".gif"
    resize = _resize(frames.size, scale=scale, width=width, even=not gif)
    rate = _rate(fps if fps is not None else frames.fps or DEFAULT_FPS, gif=gif)
    picked = frames.paths if fps is None or frames.fps is None else _resample(frames, float(rate))
    paths = picked * repeat
    with atomic_output(output, overwrite=overwrite) as partial:
        if gif:
            with scratch_file(output.with_name(f"{output.stem}-palette.png")) as palette:
                step = max(1, len(picked) // _PALETTE_SAMPLES)
                _ffmpeg(picked[::step], frames.size, rate, palette,
                        ["-vf", f"{resize}palettegen=stats_mode=full:reserve_transparent=0", "-update", "1",
                         "-f", "image2", "-c:v", "png"])
                _ffmpeg(paths, frames.size, rate, partial,
                        ["-lavfi", f"[0:v]{resize}null[v];[v][1:v]paletteuse=diff_mode=rectangle", "-loop", "0",
                         "-f", "gif"], extra_input=palette, progress=progress)
        else:
            codec = (["-c:v", "libvpx-vp9", "-crf", str(crf), "-b:v", "0", "-row-mt", "1", "-f", "webm"]
                     if suffix == ".webm" else
                     ["-c:v", "libx264", "-crf", str(crf), "-movflags", "+faststart", "-f", "mp4"])
            _ffmpeg(paths, frames.size, rate, partial, [*(["-vf", resize.rstrip(",")] if resize else []),
                                                        "-pix_fmt", "yuv420p", *codec],
                    even=not resize, progress=progress)
            if suffix == ".mp4" and (spherical or (spherical is None and frames.sphere is not None)):
                write_spherical(partial, stereo=frames.sphere or "mono")
    return output


def _resize(size: tuple[int, int], *, scale: float | None, width: int | None, even: bool) -> str:
    """The ffmpeg filter (``"scale=W:H:flags=lanczos,"``) for --scale or --width, or "" to keep the size."""
    if scale is not None and width is not None:
        raise InputError(f"give scale or width, not both (got scale={scale!r}, width={width!r})")
    if scale is None and width is None:
        return ""
    if scale is not None and not (isinstance(scale, numbers.Real) and math.isfinite(scale) and 0 < scale <= 8):
        raise InputError(f"scale must be a number in (0, 8], got {scale!r}")
    if width is not None and not (isinstance(width, int) and 2 <= width <= 16384):
        raise InputError(f"width must be an integer number of pixels in [2, 16384], got {width!r}")
    factor = scale if scale is not None else width / size[0]
    step = 2 if even else 1
    new_w, new_h = (max(step, round(side * factor / step) * step) for side in size)
    return f"scale={new_w}:{new_h}:flags=lanczos,"


def _resample(frames: Frames, fps: float) -> tuple[Path, ...]:
    """The frames shown at ``fps`` over the shot's duration at its render rate: at output time k / fps the
    latest frame rendered by then (frames skipped when slower, held when faster)."""
    duration = (int(frames.indices[-1]) + 1) / frames.fps
    count = max(1, round(duration * fps))
    wanted = np.floor(np.arange(count) * frames.fps / fps + 1e-9).astype(np.int64)
    positions = np.clip(np.searchsorted(frames.indices, wanted, side="right") - 1, 0, len(frames.paths) - 1)
    return tuple(frames.paths[int(i)] for i in positions)


def contact_sheet(
    frames_dir: Path | str,
    output: Path | str,
    *,
    every: int | None = None,
    count: int | None = None,
    thumb: int = 256,
    overwrite: bool = False,
) -> Path:
    """A grid of thumbnails labelled with their frame numbers (and times), for a quick look at a shot.

    every : take every k-th frame; count : take n frames evenly spaced from the first to the last
    (at most one of the two; neither: ``SHEET_DEFAULT_COUNT`` frames).
    thumb : thumbnail width in pixels; the height keeps the frames' aspect ratio.
    The grid has ceil(sqrt(n)) columns and as many rows as needed; each cell is ``thumb`` x (thumb height +
    ``SHEET_LABEL``) with a ``SHEET_GAP`` pixel gap around it. Missing frames are skipped (the labels show
    the gaps).
    """
    from PIL import Image, ImageDraw

    output = Path(output)
    if every is not None and count is not None:
        raise InputError(f"give every or count, not both (got every={every!r}, count={count!r})")
    for name, value in (("every", every), ("count", count)):
        if value is not None and not (isinstance(value, int) and value >= 1):
            raise InputError(f"{name} must be an integer >= 1, got {value!r}")
    if not (isinstance(thumb, int) and thumb >= 16):
        raise InputError(f"thumb must be an integer width >= 16 pixels, got {thumb!r}")
    if output.suffix.lower() not in (".png", ".jpg", ".jpeg"):
        raise InputError(f"contact sheet {str(output)!r}: expected a .png or .jpg file")
    _check_output(output, overwrite=overwrite)
    frames = find_frames(frames_dir, allow_gaps=True)
    picks = sheet_picks(len(frames.paths), every=every, count=count)
    width, height = frames.size
    thumb_h = max(1, round(thumb * height / width))
    columns, rows = sheet_grid(picks.size)
    cell_h = thumb_h + SHEET_LABEL
    sheet = Image.new("RGB", (columns * (thumb + SHEET_GAP) + SHEET_GAP, rows * (cell_h + SHEET_GAP) + SHEET_GAP),
                      (24, 24, 24))
    draw = ImageDraw.Draw(sheet)
    for cell, pick in enumerate(picks):
        x = SHEET_GAP + (cell % columns) * (thumb + SHEET_GAP)
        y = SHEET_GAP + (cell // columns) * (cell_h + SHEET_GAP)
        with open_image(frames.paths[pick], f"frame {quoted(str(frames.paths[pick]))}") as image:
            sheet.paste(image.convert("RGB").resize((thumb, thumb_h), Image.Resampling.LANCZOS), (x, y))
        index = int(frames.indices[pick])
        label = f"{index}" if frames.fps is None else f"{index}   {index / frames.fps:.2f} s"
        draw.text((x + 2, y + thumb_h + 2), label, fill=(230, 230, 230))
    with atomic_output(output, overwrite=overwrite) as partial:
        try:
            sheet.save(partial, format="PNG" if output.suffix.lower() == ".png" else "JPEG")
        except OSError as error:
            raise VideoError(f"cannot write contact sheet {str(output)!r}: {error}") from error
    return output


def sheet_picks(n: int, *, every: int | None = None, count: int | None = None) -> np.ndarray:
    """Positions (k,) int into a sequence of n frames for the contact sheet (see :func:`contact_sheet`)."""
    if every is not None:
        return np.arange(0, n, every)
    count = SHEET_DEFAULT_COUNT if count is None else count
    return np.unique(np.round(np.linspace(0, n - 1, min(count, n))).astype(np.int64))


def sheet_grid(k: int) -> tuple[int, int]:
    """(columns, rows) of a contact sheet of k thumbnails: ceil(sqrt(k)) columns."""
    columns = math.ceil(math.sqrt(k))
    return columns, math.ceil(k / columns)


def read_frame(path: Path, size: tuple[int, int], *, even: bool = False) -> np.ndarray:
    """(h', w', 3) uint8 RGB of one PNG of ``size`` (w, h); ``even``: padded to even h', w' by edge repetition.

    Alpha is dropped (the renderer writes the scene's colour under transparent pixels); 16-bit grey is
    reduced to 8 bits.
    """
    try:
        with open_image(path, f"frame {quoted(str(path))}") as image:
            if image.mode in ("I", "I;16", "I;16B", "I;16L"):
                grey = (np.asarray(image, dtype=np.uint32) >> 8).clip(0, 255).astype(np.uint8)
                rgb = np.repeat(grey[..., None], 3, axis=2)
            else:
                rgb = np.asarray(image.convert("RGB"))
    except OSError as error:
        raise VideoError(f"cannot read frame {quoted(str(path))}: {error}") from error
    if (rgb.shape[1], rgb.shape[0]) != size:
        raise InputError(f"frame {str(path)!r} is {rgb.shape[1]}x{rgb.shape[0]}, expected {size[0]}x{size[1]}")
    if not even or (size[0] % 2 == 0 and size[1] % 2 == 0):
        return rgb
    return np.pad(rgb, ((0, size[1] % 2), (0, size[0] % 2), (0, 0)), mode="edge")


#: The signals that stop a command: only the main thread takes them (it alone runs Python's handlers).
_STOPS = {signal.SIGINT, signal.SIGTERM}
#: Seconds a blocked write to ffmpeg waits before the main thread looks at pending signals again.
_POLL = 0.1
#: Seconds ffmpeg may take no frame data at all before it is taken for hung.
STALL_AFTER = 300.0


def _main_thread_only() -> None:
    """Block the stop signals in a worker thread, so the kernel always hands them to the main thread: a
    signal taken by a worker would leave the main thread blocked in a write, its handler waiting."""
    signal.pthread_sigmask(signal.SIG_BLOCK, _STOPS)


def prefetch(function: Callable, items: Iterable, *, depth: int = _PREFETCH) -> Iterator:
    """``map(function, items)`` computed up to ``depth`` items ahead in a worker thread, in order."""
    with ThreadPoolExecutor(max_workers=1, initializer=_main_thread_only) as pool:
        pending: deque = deque()
        try:
            for item in items:
                pending.append(pool.submit(function, item))
                if len(pending) > depth:
                    yield pending.popleft().result()
            while pending:
                yield pending.popleft().result()
        finally:
            for future in pending:
                future.cancel()


def _feed(process: subprocess.Popen, data: memoryview, *, stall_after: float = STALL_AFTER) -> None:
    """Write ``data`` to ffmpeg's stdin (non-blocking) in waits of at most ``_POLL`` seconds, so a signal is
    handled within that time however slowly ffmpeg reads; BrokenPipeError when ffmpeg quits, VideoError when
    it takes nothing for ``stall_after`` seconds."""
    fd = process.stdin.fileno()
    last = time.monotonic()
    while data:
        try:
            written = os.write(fd, data)
        except BlockingIOError:
            written = 0
        if written:
            data, last = data[written:], time.monotonic()
            continue
        if process.poll() is not None:
            raise BrokenPipeError(errno.EPIPE, "ffmpeg exited")
        if time.monotonic() - last > stall_after:
            raise VideoError(f"ffmpeg took no frame data for {stall_after:g} s; stopped it")
        select.select([], [fd], [], _POLL)


def _ffmpeg(
    paths: tuple[Path, ...],
    size: tuple[int, int],
    rate: Fraction,
    output: Path,
    output_args: list[str],
    *,
    extra_input: Path | None = None,
    even: bool = False,
    progress: bool = False,
) -> None:
    """Pipe the frames ``paths`` as raw RGB into one ffmpeg run writing ``output``; ``even``: pad to even size."""
    import imageio_ffmpeg
    from tqdm import tqdm

    width, height = (size[0] + size[0] % 2, size[1] + size[1] % 2) if even else size
    command = [imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-nostats", "-loglevel", "error", "-y",
               "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", f"{width}x{height}", "-r", str(rate), "-i", "-"]
    if extra_input is not None:
        command += ["-i", str(extra_input)]
    command += [*output_args, str(output)]
    with tempfile.TemporaryFile() as log:
        with _stops_deferred() as stopped:  # a stop inside Popen would leave an ffmpeg nobody ends
            process = subprocess.Popen(command, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=log,
                                       preexec_fn=_die_with_parent(os.getpid()))
        try:
            for signum in stopped:  # raised here, where ffmpeg is ended with the rest
                signal.raise_signal(signum)
            os.set_blocking(process.stdin.fileno(), False)
            frames = contextlib.closing(prefetch(lambda path: read_frame(path, size, even=even), paths))
            with frames as decoded:
                for frame in tqdm(decoded, total=len(paths), unit="frame", disable=not progress, leave=False):
                    _feed(process, memoryview(np.ascontiguousarray(frame)).cast("B"))
            process.stdin.close()
        except BrokenPipeError:
            pass  # ffmpeg quit early; its log below says why
        except BaseException:
            process.kill()
            process.wait()
            raise
        finally:
            with contextlib.suppress(BrokenPipeError):
                process.stdin.close()
        try:
            status = process.wait()
        except BaseException:  # stopped while ffmpeg finishes: it ends with this process
            process.kill()
            process.wait()
            raise
        if status != 0:
            log.seek(0)
            message = log.read().decode(errors="replace").strip()[-2000:]
            raise VideoError(f"ffmpeg failed (exit status {status}) writing {str(output)!r}:\n{message}")


@contextlib.contextmanager
def _stops_deferred() -> Iterator[list[int]]:
    """Within the block, SIGINT and SIGTERM are only noted (in the list it yields), their handlers put back
    after it; outside the main thread (where handlers cannot be set) nothing changes."""
    import threading

    noted: list[int] = []
    if threading.current_thread() is not threading.main_thread():
        yield noted
        return
    previous = {signum: signal.getsignal(signum) for signum in _STOPS}
    deferred = [signum for signum, handler in previous.items() if callable(handler)]
    for signum in deferred:
        signal.signal(signum, lambda number, frame: noted.append(number))
    try:
        yield noted
    finally:
        for signum in deferred:
            signal.signal(signum, previous[signum])


def _die_with_parent(parent: int) -> Callable[[], None] | None:
    """A ``preexec_fn`` that makes the child (ffmpeg) get SIGKILL when this process dies, however it dies
    (Linux ``PR_SET_PDEATHSIG``), so no encoder runs on, orphaned; None where prctl is not available."""
    if not sys.platform.startswith("linux"):
        return None
    import ctypes

    libc = ctypes.CDLL(None, use_errno=True)
    pr_set_pdeathsig = 1

    def arm() -> None:
        libc.prctl(pr_set_pdeathsig, signal.SIGKILL)
        if os.getppid() != parent:  # the parent died before the signal was armed
            os._exit(1)

    return arm


def _scan_frames(frames_dir: Path) -> dict[int, Path]:
    """{index: path} of the ``<prefix>_<digits>.png`` files; one prefix (``frame`` wins among several)."""
    by_prefix: dict[str, dict[int, Path]] = {}
    for path in frames_dir.iterdir():
        match = _FRAME_NAME.match(path.name)
        if match is None or not stat.S_ISREG(os.lstat(path).st_mode):  # a symlink may point anywhere
            continue
        group = by_prefix.setdefault(match["prefix"], {})
        index = int(match["index"])
        if index in group:
            raise InputError(f"frames {group[index].name!r} and {path.name!r} both have number {index}")
        group[index] = path
    if len(by_prefix) > 1 and "frame" not in by_prefix:
        raise InputError(f"{str(frames_dir)!r} holds several frame sequences ({', '.join(sorted(by_prefix))}); "
                         f"expected one, or one named 'frame_<digits>.png'")
    return by_prefix.get("frame", next(iter(by_prefix.values()), {})) if by_prefix else {}


def _common_size(paths: tuple[Path, ...]) -> tuple[int, int]:
    """(width, height) shared by every frame (read from the headers); names the first frame that differs."""
    def size_of(path: Path) -> tuple[int, int]:
        with open_image(path, f"frame {quoted(str(path))}") as image:
            return image.size

    first = size_of(paths[0])
    for path in paths[1:]:
        size = size_of(path)
        if size != first:
            raise InputError(f"frame {str(path)!r} is {size[0]}x{size[1]}, but {paths[0].name!r} and the "
                             f"frames before it are {first[0]}x{first[1]}; all frames must have one size")
    return first


def _rate(fps: float, *, gif: bool) -> Fraction:
    """The exact frame rate handed to ffmpeg; for GIF the one its 1/100 s delays can express."""
    if not gif:
        return Fraction(fps).limit_denominator(1001)
    delay = round(100 / fps)
    if delay < 1:
        raise InputError(f"fps {fps!r} is too high for GIF, whose frame delays are whole hundredths of a "
                         f"second (at most 200 fps)")
    return Fraction(100, delay)


def _ranges(indices: np.ndarray, *, limit: int = 20) -> str:
    """'3, 7-9, 12' for sorted ints, cut after ``limit`` runs."""
    breaks = np.flatnonzero(np.diff(indices) != 1) + 1
    runs = [(int(r[0]), int(r[-1])) for r in np.split(indices, breaks)]
    text = ", ".join(f"{a}" if a == b else f"{a}-{b}" for a, b in runs[:limit])
    return text + (f", ... ({len(runs) - limit} more runs)" if len(runs) > limit else "")


def _check_output(output: Path, *, overwrite: bool) -> None:
    """Refuse an existing output unless ``overwrite`` (and always a symlink); create the output's folder."""
    check_output(output, overwrite=overwrite)
    try:
        output.parent.mkdir(parents=True, exist_ok=True)
        remove_stale_temps(output.parent)  # partial videos and palettes of killed runs
    except OSError as error:
        raise VideoError(f"cannot create the folder of {quoted(str(output))}: {error}") from error

"""Read any supported capture file, the format found from its content (see :mod:`flythrough.capture`).

A capture is someone else's file: it is opened as a regular file (never a FIFO or device), JSON within
:data:`~flythrough.limits.MAX_CAPTURE_JSON_BYTES`, parsed with huge integers as floats (a 5000-digit number or a
100 000-deep nesting is an error naming the file, not a traceback); a COLMAP images.txt is read line by line, its
2-D point lines skipped as they come, so memory follows the cameras, not the file.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any, BinaryIO

from flythrough.capture import Capture
from flythrough.capture.colmap import read_colmap
from flythrough.capture.nerfstudio import read_camera_path
from flythrough.capture.transforms import read_transforms
from flythrough.errors import InputError
from flythrough.limits import MAX_CAPTURE_JSON_BYTES, MAX_COLMAP_BYTES, MAX_COLMAP_LINE, MAX_STATE_BYTES
from flythrough.safeio import open_regular, read_regular

#: What the readers accept, for the error on anything else.
EXPECTED = ("a nerfstudio camera_path.json (an object with camera_path), a transforms.json (an object with "
            "frames[].transform_matrix) or a COLMAP text model (images.txt, or its folder)")


def read_capture(path: Path) -> Capture:
    """The cameras of ``path``: a JSON file, a COLMAP ``images.txt`` or a folder holding one."""
    path = Path(path)
    if path.is_dir():
        path = path / "images.txt"
    binary = path.with_name("images.bin")
    if path.suffix == ".bin" or (not path.exists() and binary.is_file()):
        raise InputError(f"{binary}: a COLMAP binary model; convert it to text first: colmap model_converter "
                         f"--input_path {binary.parent} --output_path {binary.parent} --output_type TXT")
    try:
        handle = open_regular(path, "cameras", limit=MAX_COLMAP_BYTES, follow=True)
    except FileNotFoundError:
        raise InputError(f"{path}: cannot read cameras: no such file") from None
    with handle:
        start = handle.read(4096).lstrip()
        handle.seek(0)
        if start.startswith((b"{", b"[")):
            if os.fstat(handle.fileno()).st_size > MAX_CAPTURE_JSON_BYTES:
                raise InputError(f"{path}: a JSON file of more than {MAX_CAPTURE_JSON_BYTES} bytes; expected "
                                 f"{EXPECTED}")
            data = parse_json(handle.read(MAX_CAPTURE_JSON_BYTES + 1), path)
            if isinstance(data, dict) and "camera_path" in data:
                return _named(path, lambda: read_camera_path(data))
            if isinstance(data, dict) and "frames" in data:
                return _named(path, lambda: read_transforms(data))
            keys = ", ".join(sorted(data)[:6]) if isinstance(data, dict) else type(data).__name__
            raise InputError(f"{path}: JSON with {keys or 'nothing'}; expected {EXPECTED}")
        return _named(path, lambda: read_colmap(_lines(handle, path), cameras=_sibling(path, "cameras.txt")))


def parse_json(data: bytes, path: Path) -> Any:
    """JSON of someone else's file: integers of more than 18 digits read as floats (inf past float's range,
    which every field's check refuses), any failure an InputError naming ``path``."""
    if len(data) > MAX_CAPTURE_JSON_BYTES:
        raise InputError(f"{path}: more than {MAX_CAPTURE_JSON_BYTES} bytes of JSON (it grew while read)")
    try:
        return json.loads(data, parse_int=lambda text: int(text) if len(text) <= 18 else float(text))
    except RecursionError:
        raise InputError(f"{path}: JSON nested too deeply; expected {EXPECTED}") from None
    except (UnicodeDecodeError, ValueError) as error:  # JSONDecodeError is a ValueError
        raise InputError(f"{path}: not valid JSON ({error}); expected {EXPECTED}") from None


def _lines(handle: BinaryIO, path: Path) -> Iterator[str]:
    """The text lines of a COLMAP file, each at most :data:`MAX_COLMAP_LINE` bytes."""
    for number, line in enumerate(iter(lambda: handle.readline(MAX_COLMAP_LINE + 1), b""), start=1):
        if len(line) > MAX_COLMAP_LINE:
            raise InputError(f"{path}: line {number} is longer than {MAX_COLMAP_LINE} bytes (not a COLMAP "
                             "images.txt?)")
        try:
            yield line.decode("utf-8")
        except UnicodeDecodeError as error:
            raise InputError(f"{path}: line {number} is not UTF-8 text ({error})") from None


def read_viewer_file(path: Path) -> dict:
    """A nerfstudio viewer camera_path.json as JSON data, refused unless it holds ``keyframes``."""
    path = Path(path)
    try:
        data = parse_json(read_regular(path, "camera path", limit=MAX_CAPTURE_JSON_BYTES, follow=True), path)
    except FileNotFoundError:
        raise InputError(f"{path}: cannot read a camera path: no such file") from None
    if not isinstance(data, dict) or "keyframes" not in data:
        raise InputError(f"{path}: --keyframes needs a nerfstudio viewer camera_path.json with keyframes (the "
                         "viewer writes them); this file has none")
    return data


def _sibling(path: Path, name: str) -> str | None:
    """The text of a file beside ``path``, or None when there is none."""
    other = path.with_name(name)
    try:
        return read_regular(other, name, limit=MAX_STATE_BYTES, follow=True).decode("utf-8")
    except FileNotFoundError:
        return None
    except UnicodeDecodeError as error:
        raise InputError(f"{other}: cannot read it: {error}") from None


def _named(path: Path, read) -> Capture:
    """Run a reader; its InputError gets the file's name in front."""
    try:
        return read()
    except InputError as error:
        raise InputError(f"{path}: {error}") from None

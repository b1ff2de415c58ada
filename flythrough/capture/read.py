"""Read any supported capture file, the format found from its content (see :mod:`flythrough.capture`)."""

from __future__ import annotations

import json
from pathlib import Path

from flythrough.capture import Capture
from flythrough.capture.colmap import read_colmap
from flythrough.capture.nerfstudio import read_camera_path
from flythrough.capture.transforms import read_transforms
from flythrough.errors import InputError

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
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise InputError(f"{path}: cannot read cameras: {error}") from None
    if text.lstrip().startswith(("{", "[")):
        try:
            data = json.loads(text)
        except json.JSONDecodeError as error:
            raise InputError(f"{path}: not valid JSON ({error}); expected {EXPECTED}") from None
        if isinstance(data, dict) and "camera_path" in data:
            return _named(path, lambda: read_camera_path(data))
        if isinstance(data, dict) and "frames" in data:
            return _named(path, lambda: read_transforms(data))
        keys = ", ".join(sorted(data)[:6]) if isinstance(data, dict) else type(data).__name__
        raise InputError(f"{path}: JSON with {keys or 'nothing'}; expected {EXPECTED}")
    return _named(path, lambda: read_colmap(text, cameras=_sibling(path, "cameras.txt")))


def read_viewer_file(path: Path) -> dict:
    """A nerfstudio viewer camera_path.json as JSON data, refused unless it holds ``keyframes``."""
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise InputError(f"{path}: cannot read a camera path: {error}") from None
    if not isinstance(data, dict) or "keyframes" not in data:
        raise InputError(f"{path}: --keyframes needs a nerfstudio viewer camera_path.json with keyframes (the "
                         "viewer writes them); this file has none")
    return data


def _sibling(path: Path, name: str) -> str | None:
    """The text of a file beside ``path``, or None when there is none."""
    other = path.with_name(name)
    try:
        return other.read_text(encoding="utf-8") if other.is_file() else None
    except (OSError, UnicodeDecodeError) as error:
        raise InputError(f"{other}: cannot read it: {error}") from None


def _named(path: Path, read) -> Capture:
    """Run a reader; its InputError gets the file's name in front."""
    try:
        return read()
    except InputError as error:
        raise InputError(f"{path}: {error}") from None

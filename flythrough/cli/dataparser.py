"""``--dataparser-transforms FILE``, shared by ``poses`` (a path into a trained model's frame) and ``import``
(a path from it back to the mesh's world): reading ns-train's dataparser_transforms.json once, one way."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

from flythrough.errors import InputError

if TYPE_CHECKING:  # --help of poses and import loads no numpy (tests/test_cli_startup.py)
    import numpy as np


def read_json(path: Path, what: str) -> object:
    """The JSON data of ``path``; a file that cannot be read is an InputError naming it and ``what`` it is."""
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise InputError(f"{path}: cannot read a {what}: {error}") from None


def read_dataparser(path: Path | None) -> tuple[np.ndarray, float] | None:
    """(transform (4, 4), scale) of a dataparser_transforms.json, or None without the option."""
    if path is None:
        return None
    from flythrough.export.nerfstudio import dataparser_transform

    return dataparser_transform(read_json(path, "dataparser_transforms.json"), where=str(path))

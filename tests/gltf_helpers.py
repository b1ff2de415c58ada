"""Reading glTF files back without trusting pygltflib (a raw reader of the format), and the Khronos validator."""

from __future__ import annotations

import base64
import json
import os
import shutil
import struct
import subprocess
from pathlib import Path

import numpy as np
import pytest

VALIDATOR = Path(os.environ.get("FLYTHROUGH_GLTF_VALIDATOR", Path(__file__).parents[1] / ".venv" / "node"))
_COMPONENTS = {5126: "<f4", 5121: "u1", 5123: "<u2", 5125: "<u4"}
_WIDTHS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}


def raw_gltf(data: bytes) -> tuple[dict, bytes]:
    """The JSON and the binary buffer of a GLB or a glTF with a data-URI buffer (per the glTF 2.0 spec)."""
    if data[:4] == b"glTF":
        length = struct.unpack_from("<I", data, 12)[0]
        document = json.loads(data[20 : 20 + length])
        start = 20 + length
        size, kind = struct.unpack_from("<II", data, start)
        assert kind == 0x004E4942  # "BIN\0"
        return document, data[start + 8 : start + 8 + size]
    document = json.loads(data)
    return document, base64.b64decode(document["buffers"][0]["uri"].split(",", 1)[1])


def accessor(document: dict, blob: bytes, index: int) -> np.ndarray:
    """(count, width) values of an accessor (tightly packed views), normalised integers as floats in [0, 1]."""
    entry = document["accessors"][index]
    view = document["bufferViews"][entry["bufferView"]]
    dtype = np.dtype(_COMPONENTS[entry["componentType"]])
    width = _WIDTHS[entry["type"]]
    offset = view.get("byteOffset", 0) + entry.get("byteOffset", 0)
    values = np.frombuffer(blob, dtype, entry["count"] * width, offset).reshape(entry["count"], width)
    if entry.get("normalized"):
        return values / float(np.iinfo(dtype).max)
    return values


def validate(data: bytes) -> dict:
    """The Khronos glTF validator's report (npm gltf-validator, run by node)."""
    script = ("const v = require('gltf-validator'); const d = require('fs').readFileSync(0);"
              "v.validateBytes(new Uint8Array(d)).then(r => console.log(JSON.stringify(r.issues)))"
              ".catch(e => { console.error(e); process.exit(3); });")
    result = subprocess.run(["node", "-e", script], input=data, capture_output=True, check=True, timeout=60,
                            env={**os.environ, "NODE_PATH": str(VALIDATOR / "node_modules")})
    return json.loads(result.stdout)


needs_validator = pytest.mark.skipif(
    shutil.which("node") is None or not (VALIDATOR / "node_modules" / "gltf-validator").is_dir(),
    reason=f"the Khronos glTF validator is not installed (npm install --prefix {VALIDATOR} gltf-validator)",
)

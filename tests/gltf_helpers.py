"""Reading glTF files back without trusting pygltflib (a raw reader of the format: accessors, node transforms,
animation channels), and the Khronos validator."""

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
from scipy.spatial.transform import Rotation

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


def trs(translation: np.ndarray, rotation: np.ndarray, scale: np.ndarray | None = None) -> np.ndarray:
    """(N, 4, 4) transforms from (N, 3) translations, (N, 4) quaternions (x, y, z, w) and (N, 3) scales."""
    out = np.tile(np.eye(4), (len(translation), 1, 1))
    out[:, :3, :3] = Rotation.from_quat(rotation).as_matrix()
    if scale is not None:
        out[:, :3, :3] *= np.asarray(scale)[:, None, :]
    out[:, :3, 3] = translation
    return out


def local(node: dict) -> np.ndarray:
    """(4, 4) a node's transform relative to its parent: its matrix (column-major) or its TRS."""
    if "matrix" in node:
        return np.reshape(node["matrix"], (4, 4)).T
    return trs(np.array([node.get("translation", [0, 0, 0])]), np.array([node.get("rotation", [0, 0, 0, 1])]),
               np.array([node.get("scale", [1, 1, 1])]))[0]


def parent_world(document: dict, index: int) -> np.ndarray:
    """(4, 4) the world transform of a node's parent (the identity for a root node), from the nodes' own TRS."""
    parents = {child: i for i, node in enumerate(document["nodes"]) for child in node.get("children", [])}
    world = np.eye(4)
    while index in parents:
        index = parents[index]
        world = local(document["nodes"][index]) @ world
    return world


def keyed(document: dict, blob: bytes, node: int) -> tuple[np.ndarray, np.ndarray]:
    """(key times (K,), (K, 4, 4) world transforms) of a node animated in the file's one animation (LINEAR
    translation and rotation samplers on one input, scale optional; its parents static)."""
    (animation,) = document["animations"]
    values, inputs = {}, set()
    for channel in animation["channels"]:
        if channel["target"].get("node") == node:
            sampler = animation["samplers"][channel["sampler"]]
            assert sampler["interpolation"] == "LINEAR"
            inputs.add(sampler["input"])
            values[channel["target"]["path"]] = accessor(document, blob, sampler["output"])
    (times,) = inputs
    moved = trs(values["translation"], values["rotation"], values.get("scale"))
    return accessor(document, blob, times)[:, 0], parent_world(document, node) @ moved


def node_index(document: dict, name: str) -> int:
    """The index of the one node called ``name``."""
    (index,) = [i for i, node in enumerate(document["nodes"]) if node.get("name") == name]
    return index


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

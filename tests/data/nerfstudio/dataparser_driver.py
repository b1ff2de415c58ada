"""Runs nerfstudio's real pose normalisation (``nerfstudio/cameras/camera_utils.py``, not part of this project) on
``dataset_transforms.json`` (flythrough's ``--dataset nerfstudio`` transforms.json of ``dataset_shot.toml``,
without images) as its ``nerfstudio-data`` dataparser does at ``ns-train`` with its defaults, and writes what
``ns-train`` writes and uses:

- ``dataparser_transforms.json``: ``transform`` (original data world -> the model's frame, 3 x 4) and ``scale``,
  as ``DataParser.save_dataparser_transform`` writes them;
- ``dataparser_poses.json``: the training cameras in the model's frame (float32, as the dataparser holds them).

The dataparser's own steps are the few lines of ``Nerfstudio._generate_dataparser_outputs`` (commit 50e0e3c)
that touch poses: ``orientation_override`` (else "up"), ``center_method`` "poses", ``auto_scale_poses`` (1 / the
largest absolute coordinate), ``transform_matrix @ applied_transform``. Needs a separate environment with
``torch`` (CPU; CI uses Debian's python3-torch 1.13) and ``jaxtyping``, and ``NERFSTUDIO_CAMERA_UTILS`` naming
nerfstudio's camera_utils.py (CI: PyPI's nerfstudio 1.1.5, whose normalisation is the commit's)::

    NERFSTUDIO_CAMERA_UTILS=.../nerfstudio/cameras/camera_utils.py venv-ns/bin/python dataparser_driver.py [FOLDER]

FOLDER (default: this script's) holds the dataset_transforms.json read and gets the two files written.
"""

from __future__ import annotations

import importlib.util
import json
import os
import sys
from pathlib import Path

import numpy as np
import torch

HERE = Path(__file__).parent


def _camera_utils():
    path = os.environ.get("NERFSTUDIO_CAMERA_UTILS")
    if not path or not Path(path).is_file():
        raise SystemExit("set NERFSTUDIO_CAMERA_UTILS to nerfstudio's cameras/camera_utils.py")
    spec = importlib.util.spec_from_file_location("camera_utils", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def main(folder: Path = HERE) -> None:
    camera_utils = _camera_utils()
    meta = json.loads((folder / "dataset_transforms.json").read_text())
    frames = sorted(meta["frames"], key=lambda frame: frame["file_path"])  # the dataparser sorts by file name
    poses = torch.from_numpy(np.array([frame["transform_matrix"] for frame in frames]).astype(np.float32))
    method = meta.get("orientation_override", "up")
    poses, transform_matrix = camera_utils.auto_orient_and_center_poses(poses, method=method, center_method="poses")
    scale_factor = 1.0 / float(torch.max(torch.abs(poses[:, :3, 3])))
    poses[:, :3, 3] *= scale_factor
    applied = torch.tensor(meta["applied_transform"], dtype=transform_matrix.dtype)
    dataparser_transform = transform_matrix @ torch.cat([applied, torch.tensor([[0, 0, 0, 1]],
                                                                               dtype=transform_matrix.dtype)], 0)
    (folder / "dataparser_transforms.json").write_text(json.dumps(
        {"transform": dataparser_transform.tolist(), "scale": float(scale_factor)}, indent=4))
    (folder / "dataparser_poses.json").write_text(json.dumps(
        {"file_path": [frame["file_path"] for frame in frames], "camera_to_world": poses[:, :3, :4].tolist()}))
    print(f"{len(frames)} poses, orientation {method!r}, scale {scale_factor:.6g}")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else HERE)

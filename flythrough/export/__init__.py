"""Pose and dataset formats as plain data: each function returns a dict, a string or bytes and the caller writes it.

Matrices are camera-to-world, OpenGL axes (the camera looks along -Z, +Y up); fov is vertical, degrees.
One module per format: ``tables`` (JSON, CSV), ``nerfstudio`` (camera paths; their import is
:mod:`flythrough.capture`), ``spec_text`` (TOML), ``gltf``, ``blender``, ``open3d`` and ``dataset`` (transforms.json).
"""

from flythrough.export.nerfstudio import nerfstudio_path
from flythrough.export.spec_text import shot_data, to_toml
from flythrough.export.tables import objects_csv, poses_csv, poses_table

#: Export formats of ``flythrough poses``.
FORMATS = ("json", "csv", "nerfstudio", "gltf", "blender", "open3d")

__all__ = [
    "FORMATS", "nerfstudio_path", "objects_csv", "poses_csv", "poses_table", "shot_data", "to_toml",
]

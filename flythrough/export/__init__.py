"""Pose and dataset formats as plain data: each function returns a dict, a string or bytes and the caller writes it.

Matrices are camera-to-world, OpenGL axes (the camera looks along -Z, +Y up); fov is vertical, degrees.
One module per format: ``tables`` (JSON, CSV), ``nerfstudio`` (camera paths; their import is
:mod:`flythrough.capture`), ``spec_text`` (TOML), ``gltf``, ``blender``, ``open3d`` and ``dataset`` (transforms.json).
"""

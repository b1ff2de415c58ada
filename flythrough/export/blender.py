"""A Blender Python script that recreates the shot's camera: ``blender --background --python shot.py`` (or run it
in Blender's text editor), then add the scene, render or save.

The script makes a camera object ``flythrough``, sets ``sensor_fit = 'VERTICAL'`` with the vertical fov, the
clip planes, the resolution, fps (``fps``/``fps_base`` for fractional rates) and the frame range (flythrough's
frame k is Blender's frame k, from 0), and keys ``matrix_world`` on every frame with ``rotation_mode =
'QUATERNION'`` (no ±180° euler wraps), each quaternion made compatible with the one before, every key LINEAR.
A varying fov keys the lens. Blender's world is +Z up: a spec whose up is another axis is turned by the smallest
rotation taking it to +Z (the default +Y up: (x, y, z) -> (x, -z, y), as Blender's glTF importer does).
"""

from __future__ import annotations

import json

import numpy as np

from flythrough.animation.camera import Poses
from flythrough.export.axes import rotation_to

BLENDER_UP = (0.0, 0.0, 1.0)

_SCRIPT = '''{docstring}
import math

import bpy
from mathutils import Matrix

WIDTH, HEIGHT, FPS = {width}, {height}, {fps!r}
NEAR, FAR = {near!r}, {far!r}
ANIMATE_FOV = {animate_fov}
# frame, camera-to-world rows (Blender world, +Z up), vertical fov in degrees
FRAMES = {frames}

scene = bpy.context.scene
scene.render.resolution_x, scene.render.resolution_y = WIDTH, HEIGHT
scene.render.resolution_percentage = 100
scene.render.fps = max(1, round(FPS))
scene.render.fps_base = scene.render.fps / FPS
scene.frame_start, scene.frame_end = FRAMES[0][0], FRAMES[-1][0]

data = bpy.data.cameras.new("flythrough")
data.sensor_fit = "VERTICAL"
data.lens_unit = "FOV"
data.clip_start, data.clip_end = NEAR, FAR
camera = bpy.data.objects.new("flythrough", data)
scene.collection.objects.link(camera)
scene.camera = camera
camera.rotation_mode = "QUATERNION"

previous = None
for frame, rows, fov in FRAMES:
    camera.matrix_world = Matrix(rows)
    if previous is not None:
        camera.rotation_quaternion.make_compatible(previous)
    previous = camera.rotation_quaternion.copy()
    camera.keyframe_insert(data_path="location", frame=frame)
    camera.keyframe_insert(data_path="rotation_quaternion", frame=frame)
    data.angle_y = math.radians(fov)
    if ANIMATE_FOV:
        data.keyframe_insert(data_path="lens", frame=frame)


def keyframe_points(owner):
    """Every key of an animated block: Blender 4.4+ keeps them in layered actions, older ones in action.fcurves."""
    action = owner.animation_data.action
    if getattr(action, "layers", None):
        slot = owner.animation_data.action_slot
        bags = [strip.channelbag(slot) for layer in action.layers for strip in layer.strips]
        curves = [curve for bag in bags if bag is not None for curve in bag.fcurves]
    else:
        curves = action.fcurves
    return [point for curve in curves for point in curve.keyframe_points]


for owner in (camera, data) if ANIMATE_FOV else (camera,):
    for point in keyframe_points(owner):
        point.interpolation = "LINEAR"
scene.frame_set(scene.frame_start)
'''


def blender_script(poses: Poses, *, width: int, height: int, fps: float, near: float, far: float,
                   up: tuple[float, float, float] = (0.0, 1.0, 0.0), name: str = "shot.py") -> str:
    """The script's text. near, far : clip planes (scene units); up : the spec's world up."""
    matrices = rotation_to(up, BLENDER_UP) @ poses.camera_to_world
    frames = ",\n    ".join(
        json.dumps([index, matrix.tolist(), float(fov)])
        for index, (matrix, fov) in enumerate(zip(matrices, poses.fov, strict=True))
    )
    return _SCRIPT.format(
        docstring=repr(f"flythrough shot for Blender: blender --background --python {name}"),  # a name is data
        width=int(width), height=int(height), fps=float(fps), near=float(near), far=float(far),
        frames=f"[\n    {frames},\n]", animate_fov=bool(np.ptp(poses.fov) > 0),
    )

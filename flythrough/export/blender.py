"""A Blender Python script that recreates the shot's camera: ``blender --background --python shot.py`` (or run it
in Blender's text editor), then add the scene, render or save.

The script makes a camera object ``flythrough``, sets ``sensor_fit = 'VERTICAL'`` with the vertical fov, the
clip planes, the resolution, fps (``fps``/``fps_base`` for fractional rates) and the frame range (flythrough's
frame k is Blender's frame k, from 0), and keys ``matrix_world`` on every frame with ``rotation_mode =
'QUATERNION'`` (no ±180° euler wraps), each quaternion made compatible with the one before, every key LINEAR.
A varying fov keys the lens. Blender's world is +Z up: a spec whose up is another axis is turned by the smallest
rotation taking it to +Z (the default +Y up: (x, y, z) -> (x, -z, y), as Blender's glTF importer does).

The fps and the frame range 0 .. N - 1 are set before anything is keyed, so every key lands on its frame.
Each moving object is keyed the same way (``matrix_world`` per frame, location, quaternion and scale, LINEAR)
on the object of its node's name (the scene node it animates, an added mesh file's object name), or on a new
empty of that name when the Blender scene has none. Its matrix is the one Blender's glTF importer gives that
node: import the scene (``flythrough poses --with-scene``'s glTF, or a +Y-up spec's own glTF) and run the script,
and the objects move as flythrough filmed them (the importer turns the mesh data from +Y up to +Z up, so the
matrix is world turn · transform · that turn's inverse).

The shutter and the lens are Blender's own: motion blur with the spec's shutter, centred on the frame (Blender
blurs along the LINEAR keys between frames, flythrough along the curves: on a bend Blender takes the chord); depth
of field keyed per frame, focus distance and the f-stop at which Cycles opens the spec's aperture (Cycles'
aperture diameter is lens mm / 1000 / f-stop Blender units; the sensor height is the spec's).
"""

from __future__ import annotations

import json
from collections.abc import Mapping

import numpy as np

from flythrough.animation.camera import Poses
from flythrough.animation.lens import MM_PER_UNIT
from flythrough.export.axes import rotation_to
from flythrough.export.gltf import GLTF_UP

BLENDER_UP = (0.0, 0.0, 1.0)

_SCRIPT = '''{doc}
import math

import bpy
from mathutils import Matrix

WIDTH, HEIGHT, FPS = {width}, {height}, {fps!r}
NEAR, FAR = {near!r}, {far!r}
ANIMATE_FOV = {animate_fov}
# frame, camera-to-world rows (Blender world, +Z up), vertical fov in degrees
FRAMES = {frames}
# object (node) name -> its matrix_world rows at every frame
OBJECTS = {objects}
# the fraction of the frame interval the shutter is open, centred on the frame (0: no motion blur)
SHUTTER = {shutter!r}
SENSOR_HEIGHT = {sensor_height!r}
# frame -> (focus distance, f-stop) with depth of field; empty for a pinhole
DEPTH_OF_FIELD = {depth_of_field}

scene = bpy.context.scene
scene.render.resolution_x, scene.render.resolution_y = WIDTH, HEIGHT
scene.render.resolution_percentage = 100
scene.render.fps = max(1, round(FPS))
scene.render.fps_base = scene.render.fps / FPS
scene.frame_start, scene.frame_end = FRAMES[0][0], FRAMES[-1][0]
if SHUTTER > 0:
    scene.render.use_motion_blur = True
    scene.render.motion_blur_shutter = SHUTTER
    scene.render.motion_blur_position = "CENTER"

data = bpy.data.cameras.new("flythrough")
data.sensor_fit = "VERTICAL"
data.sensor_height = SENSOR_HEIGHT
data.dof.use_dof = bool(DEPTH_OF_FIELD)
data.lens_unit = "FOV"
data.clip_start, data.clip_end = NEAR, FAR
camera = bpy.data.objects.new("flythrough", data)
scene.collection.objects.link(camera)
scene.camera = camera
camera.rotation_mode = "QUATERNION"



def key(owner, frame, rows, previous, paths):
    """Key owner's matrix_world at frame (its quaternion made compatible with the previous key's)."""
    owner.matrix_world = Matrix(rows)
    if previous is not None:
        owner.rotation_quaternion.make_compatible(previous)
    for path in paths:
        owner.keyframe_insert(data_path=path, frame=frame)
    return owner.rotation_quaternion.copy()


previous = None
for frame, rows, fov in FRAMES:
    previous = key(camera, frame, rows, previous, ("location", "rotation_quaternion"))
    data.angle_y = math.radians(fov)
    if ANIMATE_FOV:
        data.keyframe_insert(data_path="lens", frame=frame)
    if DEPTH_OF_FIELD:
        data.dof.focus_distance, data.dof.aperture_fstop = DEPTH_OF_FIELD[frame]
        data.keyframe_insert(data_path="dof.focus_distance", frame=frame)
        data.keyframe_insert(data_path="dof.aperture_fstop", frame=frame)

animated = [camera, data] if ANIMATE_FOV or DEPTH_OF_FIELD else [camera]
for name, matrices in OBJECTS.items():
    moving = bpy.data.objects.get(name)
    if moving is None:
        moving = bpy.data.objects.new(name, None)
        moving.empty_display_type = "ARROWS"
        scene.collection.objects.link(moving)
    moving.rotation_mode = "QUATERNION"
    previous = None
    for (frame, _, _), rows in zip(FRAMES, matrices):
        previous = key(moving, frame, rows, previous, ("location", "rotation_quaternion", "scale"))
    animated.append(moving)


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


for owner in animated:
    for point in keyframe_points(owner):
        point.interpolation = "LINEAR"
scene.frame_set(scene.frame_start)
'''


def blender_script(poses: Poses, *, width: int, height: int, fps: float, near: float, far: float,
                   up: tuple[float, float, float] = (0.0, 1.0, 0.0), name: str = "shot.py",
                   objects: Mapping[str, np.ndarray] | None = None, shutter: float = 0.0,
                   sensor_height: float = 24.0, focus: np.ndarray | None = None,
                   aperture: np.ndarray | None = None) -> str:
    """The script's text. near, far : clip planes (scene units); up : the spec's world up;
    objects : node name -> (N, 4, 4) world transforms (the spec's world) at the frames;
    shutter : the open fraction of the frame interval (Blender's motion blur, centred on the frame);
    sensor_height : mm (the lens Blender shows is the focal length for the fov on it);
    focus, aperture : (N,) focus distances and aperture diameters (scene units) of an open lens, or None."""
    world = rotation_to(up, BLENDER_UP)
    matrices = world @ poses.camera_to_world
    frames = ",\n    ".join(
        json.dumps([index, matrix.tolist(), float(fov)])
        for index, (matrix, fov) in enumerate(zip(matrices, poses.fov, strict=True))
    )
    imported = np.linalg.inv(rotation_to(GLTF_UP, BLENDER_UP))  # undoes the importer's turn of the mesh data
    moving = {node: (world @ np.asarray(transforms, dtype=np.float64) @ imported).tolist()
              for node, transforms in (objects or {}).items()}
    # Names as Python literals (repr): a file or node name may hold quotes, backslashes, any character.
    listed = "".join(f"\n    {node!r}: {json.dumps(rows)}," for node, rows in moving.items())
    return _SCRIPT.format(
        doc=repr(f"flythrough shot for Blender: blender --background --python {name}"), width=int(width),
        height=int(height), fps=float(fps), near=float(near), far=float(far),
        frames=f"[\n    {frames},\n]", animate_fov=bool(np.ptp(poses.fov) > 0),
        objects="{" + listed + ("\n}" if listed else "}"), shutter=float(shutter),
        sensor_height=float(sensor_height), depth_of_field=_depth_of_field(poses.fov, sensor_height, focus, aperture),
    )


def _depth_of_field(fov: np.ndarray, sensor_height: float, focus: np.ndarray | None,
                    aperture: np.ndarray | None) -> str:
    """The script's frame -> (focus distance, f-stop) literal. Cycles opens an aperture of diameter
    lens (mm) / 1000 / f-stop Blender units: the f-stop giving each frame's diameter at its lens."""
    if focus is None or aperture is None:
        return "{}"
    lens = sensor_height / (2.0 * np.tan(np.radians(fov) / 2.0))
    f_stops = lens / MM_PER_UNIT / np.asarray(aperture, dtype=np.float64)
    pairs = enumerate(zip(focus, f_stops, strict=True))
    rows = "".join(f"\n    {k}: ({float(d)!r}, {float(n)!r})," for k, (d, n) in pairs)
    return "{" + rows + "\n}"

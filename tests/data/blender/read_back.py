"""Run a flythrough Blender script inside real Blender (the ``bpy`` module) and print what the scene holds:
``python read_back.py shot.py`` prints one JSON line with the render settings (motion blur too), the camera's
world matrix, fov, focus distance and f-stop at every frame, and its matrix half-way between frames 0 and 1 (the
interpolation between keys)."""

import json
import math
import sys
from pathlib import Path

import bpy

exec(compile(Path(sys.argv[1]).read_text(), sys.argv[1], "exec"), {"__name__": "__main__"})
scene = bpy.context.scene
camera = scene.camera
found = {
    "fps": scene.render.fps / scene.render.fps_base,
    "range": [scene.frame_start, scene.frame_end],
    "size": [scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage],
    "sensor_fit": camera.data.sensor_fit,
    "rotation_mode": camera.rotation_mode,
    "clip": [camera.data.clip_start, camera.data.clip_end],
    "motion_blur": [scene.render.use_motion_blur, scene.render.motion_blur_shutter,
                    scene.render.motion_blur_position],
    "dof": camera.data.dof.use_dof,
    "sensor_height": camera.data.sensor_height,
    "frames": [],
}
for frame in range(scene.frame_start, scene.frame_end + 1):
    scene.frame_set(frame)
    found["frames"].append({"matrix": [list(row) for row in camera.matrix_world],
                            "fov": math.degrees(camera.data.angle_y), "lens": camera.data.lens,
                            "focus": camera.data.dof.focus_distance, "f_stop": camera.data.dof.aperture_fstop})
scene.frame_set(0, subframe=0.5)
found["half"] = [list(row) for row in camera.matrix_world]
print("READ-BACK " + json.dumps(found))

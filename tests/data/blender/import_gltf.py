"""Import a glTF with Blender's own importer (the ``bpy`` module) at a given frame rate and print what it made:
``python import_gltf.py shot.glb FPS FRAMES [OBJECT]`` prints one JSON line with the mesh and camera counts, the
camera's world matrix and vertical fov at frames 0 .. FRAMES - 1, and the world matrix of the object named."""

import json
import math
import sys

import bpy

bpy.ops.wm.read_factory_settings(use_empty=True)
scene = bpy.context.scene
scene.render.fps, scene.render.fps_base = round(float(sys.argv[2])), round(float(sys.argv[2])) / float(sys.argv[2])
bpy.ops.import_scene.gltf(filepath=sys.argv[1])
cameras = [o for o in bpy.data.objects if o.type == "CAMERA"]
found = {"meshes": sum(o.type == "MESH" for o in bpy.data.objects), "cameras": len(cameras), "frames": []}
for frame in range(int(sys.argv[3])):
    scene.frame_set(frame)
    found["frames"].append({"matrix": [list(row) for row in cameras[0].matrix_world],
                            "fov": math.degrees(cameras[0].data.angle_y)})
    if len(sys.argv) > 4:
        found["frames"][-1]["object"] = [list(row) for row in bpy.data.objects[sys.argv[4]].matrix_world]
print("READ-BACK " + json.dumps(found))

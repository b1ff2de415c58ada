"""Import a glTF scene with Blender's own importer, run a flythrough Blender script over it and print where the
objects are: ``python script_objects.py scene.glb shot.py MESH [OBJECT ...]`` prints one JSON line with, at every
frame of the script's range, each OBJECT's world matrix and the world position of the centre of MESH's bounding box."""

import json
import sys
from pathlib import Path

import bpy
from mathutils import Vector

bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_scene.gltf(filepath=sys.argv[1])
for thing in bpy.data.objects:  # the importer's own animation, if any, is not what is tested
    thing.animation_data_clear()
exec(compile(Path(sys.argv[2]).read_text(), sys.argv[2], "exec"), {"__name__": "__main__"})
scene = bpy.context.scene
mesh = bpy.data.objects[sys.argv[3]]
found = {"range": [scene.frame_start, scene.frame_end], "fps": scene.render.fps / scene.render.fps_base,
         "frames": []}
for frame in range(scene.frame_start, scene.frame_end + 1):
    scene.frame_set(frame)
    centre = sum((Vector(corner) for corner in mesh.bound_box), Vector()) / 8
    found["frames"].append({"centre": list(mesh.matrix_world @ centre),
                            **{name: [list(row) for row in bpy.data.objects[name].matrix_world]
                               for name in sys.argv[4:]}})
print("READ-BACK " + json.dumps(found))

"""Film a glTF with Blender's own importer and Cycles on the CPU: ``python film_gltf.py shot.glb FPS WIDTH HEIGHT
OUT_DIR SAMPLES FRAMES [OBJECT ...] [--script shot.py]`` imports the file at FPS (set before the import, so its keys
land on frames), runs flythrough's Blender script if one is given (its camera, objects, shutter and lens), looks
through the camera and writes each of FRAMES (comma-separated) as OUT_DIR/blender_FRAME.png, RGBA with a
transparent background. It prints one JSON line, ``READ-BACK {...}``: at each frame the camera's world matrix and
each OBJECT's, and for each OBJECT with a mesh its corners as Blender shades them (vertex position and corner
normal in the mesh's space, and the face normal), which says whether Blender shades it smoothly.

The pixel filter is narrowed to about one pixel, as a rasteriser's coverage is. The look starts from the file's:
its lights imported unitless (flythrough's intensities are pyrender's radiance factors, not lux), the scene's
ambient level (its extras) as a uniform world light, the "Standard" view transform (plain sRGB, as flythrough
writes its frames)."""

import json
import sys
from pathlib import Path

import bpy

arguments = sys.argv[1:]
script = None
if "--script" in arguments:
    at = arguments.index("--script")
    script, arguments = arguments[at + 1], arguments[:at] + arguments[at + 2 :]
path, fps, width, height, out, samples, frames, *names = arguments
frames = [int(frame) for frame in frames.split(",")]
bpy.ops.wm.read_factory_settings(use_empty=True)
scene = bpy.context.scene
scene.render.fps, scene.render.fps_base = round(float(fps)), round(float(fps)) / float(fps)
bpy.ops.import_scene.gltf(filepath=path, export_import_convert_lighting_mode="COMPAT")
ambient = float(scene.get("ambient", 0.0))
world = bpy.data.worlds.new("flythrough ambient")
world.use_nodes = True
world.node_tree.nodes["Background"].inputs["Color"].default_value = (ambient, ambient, ambient, 1.0)
scene.world = world
scene.view_settings.view_transform = "Standard"
scene.camera = next(o for o in bpy.data.objects if o.type == "CAMERA")
if script is not None:  # it makes its own camera the scene's
    exec(compile(Path(script).read_text(), script, "exec"), {"__name__": "__main__"})
scene.render.engine = "CYCLES"
scene.cycles.device = "CPU"
scene.cycles.samples = int(samples)
scene.cycles.use_denoising = False
scene.cycles.filter_width = 0.01
scene.render.film_transparent = True
scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = int(width), int(height), 100
scene.render.image_settings.file_format = "PNG"
scene.render.image_settings.color_mode = "RGBA"
found = {"frames": [], "corners": {}}
for frame in frames:
    scene.frame_set(frame)
    found["frames"].append({"camera": [list(row) for row in scene.camera.matrix_world],
                            **{name: [list(row) for row in bpy.data.objects[name].matrix_world] for name in names}})
    scene.render.filepath = str(Path(out) / f"blender_{frame:04d}.png")
    bpy.ops.render.render(write_still=True)
for name in names:
    mesh = bpy.data.objects[name].data
    if getattr(mesh, "polygons", None) is None:
        continue
    corners = []
    for polygon in mesh.polygons:
        for corner in polygon.loop_indices:
            vertex = mesh.loops[corner].vertex_index
            corners.append([*mesh.vertices[vertex].co, *mesh.corner_normals[corner].vector, *polygon.normal])
    found["corners"][name] = corners
print("READ-BACK " + json.dumps(found))

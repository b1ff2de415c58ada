"""``flythrough poses SPEC -o FILE``: write every frame's camera pose: JSON, CSV, a nerfstudio camera path, glTF,
a Blender script or an Open3D trajectory.

JSON and CSV also give each frame's clearance: the camera's distance to the nearest surface of the scene.
With ``[[objects]]`` the JSON gains ``"objects": {name: [4x4 per frame]}`` (world transforms) and a CSV gets
``objects.csv`` beside it (object, index, time, m00..m33); the glTF's object nodes (with the scene) and the
Blender script's objects are keyed on the camera's keys. Every transform is the production's
(:func:`~flythrough.run.pipeline.produce`), the same the renderer films.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from flythrough.cli.dataparser import read_dataparser
from flythrough.cli.files import write_bytes
from flythrough.errors import InputError
from flythrough.safeio import check_output

#: The formats a pose file can have.
FORMATS = ("json", "csv", "nerfstudio", "gltf", "blender", "open3d")
#: The format a file name asks for when --format is not given.
_BY_SUFFIX = {".json": "json", ".csv": "csv", ".glb": "gltf", ".gltf": "gltf", ".py": "blender"}
#: The formats that hold a pinhole camera only (a vertical fov, no projection or distortion), and why.
_PINHOLE_ONLY = {"csv": "its one fov column", "blender": "the script keys a perspective lens",
                 "open3d": "a PinholeCameraTrajectory holds pinhole intrinsics"}


def register(subparsers: argparse._SubParsersAction, summary: str) -> None:
    parser = subparsers.add_parser("poses", help=summary,
                                   description=__doc__.split(":", 1)[1].strip())
    parser.add_argument("spec", type=Path, help="the shot's TOML file")
    parser.add_argument("-o", "--output", type=Path, required=True, help="the file to write")
    parser.add_argument("--format", choices=FORMATS, default=None,
                        help="json (default), csv, nerfstudio (camera_path.json), gltf (.glb or .gltf), blender "
                             "(a .py script), open3d (PinholeCameraTrajectory); by default from the file's suffix")
    parser.add_argument("--with-scene", action="store_true",
                        help="gltf: include the scene as flythrough draws it (meshes with normals and materials, "
                             "the moving objects animated, the default lights, the background in the extras)")
    parser.add_argument("--dataparser-transforms", type=Path, metavar="FILE",
                        help="nerfstudio: write the path in a trained model's frame, from the "
                             "dataparser_transforms.json ns-train wrote beside it (default: the dataset's +Z-up "
                             "world, with applied_transform)")
    parser.add_argument("--keyframes", choices=("frames", "keys"), default=None,
                        help="nerfstudio: the viewer's keyframes are every frame (default: Load Path gives them "
                             "back exactly) or the spec's own keys (editable in the viewer; the file says whether "
                             "the viewer's spline through them is the spec's path)")
    parser.add_argument("--overwrite", action="store_true", help="replace the file if it exists")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from flythrough.spec import load_spec

    kind = args.format or _format_of(args.output)
    if args.with_scene and kind != "gltf":
        raise InputError(f"--with-scene only applies to --format gltf, not {kind}")
    if args.dataparser_transforms is not None and kind != "nerfstudio":
        raise InputError(f"--dataparser-transforms only applies to --format nerfstudio, not {kind}")
    if args.keyframes is not None and kind != "nerfstudio":
        raise InputError(f"--keyframes only applies to --format nerfstudio, not {kind}")
    dataparser = read_dataparser(args.dataparser_transforms)
    check_output(args.output, overwrite=args.overwrite)  # before the work, not after
    shot = load_spec(args.spec)  # refused before the pipeline is imported
    from flythrough.animation.lens import lens_of
    from flythrough.animation.turning import paced
    from flythrough.run.pipeline import produce

    _check_lens(kind, lens_of(shot.camera))
    production = produce(paced(shot))
    poses = production.poses
    objects = production.objects if kind in ("csv", "json") else {}
    beside = args.output.with_name("objects.csv")
    if kind == "csv" and objects:  # checked before anything is written
        if beside == args.output:
            raise InputError(f"{args.output}: the camera poses need another name (objects.csv holds the objects')")
        check_output(beside, overwrite=args.overwrite, what="objects file")
    write_bytes(args.output, _encode(kind, production, args, objects, dataparser), overwrite=args.overwrite)
    print(f"wrote {len(poses)} poses ({kind}) to {args.output}")
    if args.keyframes == "keys":
        print(f"keyframes: {json.loads(args.output.read_text())['flythrough']['viewer']}")
    if kind == "csv" and objects:
        from flythrough.export.tables import objects_csv

        write_bytes(beside, objects_csv(poses.time, objects).encode(), overwrite=args.overwrite)
        print(f"wrote {len(objects)} object(s) x {len(poses)} transforms to {beside}")
    return 0


def _check_lens(kind: str, lens: object) -> None:
    """Refuse a format that would write a lens it cannot hold as a pinhole (json and gltf hold every lens)."""
    if lens.pinhole or kind not in _PINHOLE_ONLY:
        return
    field, what = lens.spec_field
    raise InputError(f"{field}: --format {kind} holds pinhole cameras only ({_PINHOLE_ONLY[kind]}), not {what}; "
                     f"use --format json or gltf, which carry the lens")


def _format_of(output: Path) -> str:
    """The format a file name asks for; a name that asks for none is refused (a .txt silently full of JSON
    would be a surprise later)."""
    kind = _BY_SUFFIX.get(output.suffix.lower())
    if kind is None:
        asked = repr(output.suffix) if output.suffix else "a name without a suffix"
        raise InputError(f"-o {str(output)!r}: cannot tell the format from {asked}; name it"
                         f" {', '.join(_BY_SUFFIX)} or pass --format ({', '.join(FORMATS)})")
    return kind


def _encode(kind: str, production: object, args: argparse.Namespace, objects: dict, dataparser: tuple | None) -> bytes:
    """The file's bytes in the format asked for."""
    shot, poses, clearance = production.shot, production.poses, production.clearance
    out = shot.output
    if kind == "csv":
        from flythrough.export.tables import poses_csv

        return poses_csv(poses, clearance=clearance).encode()
    if kind in ("json", "nerfstudio", "open3d"):
        from flythrough.export.nerfstudio import nerfstudio_path
        from flythrough.export.open3d import open3d_trajectory
        from flythrough.export.tables import poses_table
        from flythrough.export.viewer_keys import viewer_keys

        data = {
            "json": lambda: poses_table(poses, width=out.width, height=out.height, fps=out.fps, clearance=clearance,
                                        objects=objects, lens=production.lens, ortho_height=production.ortho_height),
            "nerfstudio": lambda: nerfstudio_path(poses, width=out.width, height=out.height, fps=out.fps,
                                                  duration=out.duration, closed=shot.path.closed, up=shot.scene.up,
                                                  dataparser=dataparser,
                                                  keys=viewer_keys(shot) if args.keyframes == "keys" else None,
                                                  lens=production.lens),
            "open3d": lambda: open3d_trajectory(poses, width=out.width, height=out.height),
        }[kind]()
        return (json.dumps(data, indent=1) + "\n").encode()
    near, far = _clip_range(shot, production)
    nodes = _object_nodes(shot, production.objects)
    if kind == "blender":
        from flythrough.animation.exposure import aperture_diameters, focus_distances, open_shutter
        from flythrough.export.blender import blender_script

        camera = shot.camera
        lens = ({"focus": focus_distances(shot, poses), "aperture": aperture_diameters(camera, poses.fov)}
                if camera.lens_open else {})
        return blender_script(poses, width=out.width, height=out.height, fps=out.fps, near=near, far=far,
                              up=shot.scene.up, name=args.output.name, objects=nodes, shutter=open_shutter(shot),
                              sensor_height=camera.sensor_height, **lens).encode()
    from flythrough.export.gltf import gltf_bytes

    scene = shot.scene
    look = shot.look
    if args.with_scene and look is not None:
        _refuse_what_gltf_cannot_carry(args.spec, look)
    from flythrough.scene.scene import rig_lights

    extras = {"lights": scene.lights, "background": scene.background,
              "ambient": scene.ambient * rig_lights(look is not None)[1], "look_rig": look is not None,
              "shadow_softness": look.shadow_softness if look is not None and look.shadows else None}
    return gltf_bytes(poses, width=out.width, height=out.height, fps=out.fps, near=near, far=far, up=scene.up,
                      binary=args.output.suffix.lower() != ".gltf", scene=_meshes(shot) if args.with_scene else None,
                      objects=nodes if args.with_scene else None, lens=production.lens,
                      ortho_height=production.ortho_height, crease=scene.crease,
                      **(extras if args.with_scene else {}))


def _refuse_what_gltf_cannot_carry(spec: object, look: object) -> None:
    """InputError naming the [look] fields a glTF scene has no place for; its rebalanced rig and the key
    light's shadow it carries (as lights and a note on the key light)."""
    uncarried = [name for name, given in (("tone_mapping", look.tone_mapping != "none"),
                                          ("exposure", look.exposure != 0.0),
                                          ("ambient_occlusion", look.ambient_occlusion != "off"),
                                          ("environment", look.environment is not None),
                                          ("eye_dome", look.eye_dome)) if given]
    if uncarried:
        fields = ", ".join(f"look.{name}" for name in uncarried)
        raise InputError(f"{spec}: {fields} cannot be carried into glTF (it has no tone mapping, exposure, baked "
                         "occlusion, environment or eye-dome); export --with-scene without them (the rig and "
                         "shadows of a [look] are carried), or the camera alone")


def _object_nodes(shot: object, objects: dict) -> dict:
    """The production's object transforms by the name of the node that carries each: the scene node it animates,
    or for an added mesh file the object's own name (:func:`_meshes` adds it as a node of that name)."""
    return {item.node_name or item.name: objects[item.name] for item in shot.objects}


def _clip_range(shot: object, production: object) -> tuple[float, float]:
    """The nearest near and farthest far plane of the shot (the spec's, else automatic from the scene's bounds
    with every moving object at every one of its transforms)."""
    from flythrough.scene.clip import clip_planes
    from flythrough.scene.load import scene_bounds, swept_scene_bounds

    source = shot.scene.builtin or shot.scene.mesh
    if production.objects:
        bounds = swept_scene_bounds(source, shot.objects, lambda _rests: dict(production.objects))
    else:
        bounds = scene_bounds(source)
    near, far = clip_planes(bounds, production.poses.position, near=shot.camera.near, far=shot.camera.far)
    return float(near.min()), float(far.max())


def _meshes(shot: object) -> object:
    """The scene as the renderer reads it, with each object that adds a mesh file as a node of the object's name
    (its rest pose the identity, as the renderer places it) holding the file's nodes."""
    from flythrough.scene.load import read_mesh, source_scene

    loaded = source_scene(shot.scene.builtin or shot.scene.mesh)[0]
    for item in shot.objects:
        if item.node_name is not None:
            continue
        if item.name in loaded.graph.nodes:
            raise InputError(f"object {item.name!r} adds a mesh file, but the scene has a node of that name; "
                             "rename the object to export it with the scene")
        added, _ = read_mesh(item.mesh)
        loaded.graph.update(frame_to=item.name, frame_from=loaded.graph.base_frame)
        for node in added.graph.nodes_geometry:
            transform, key = added.graph[node]
            loaded.add_geometry(added.geometry[key], node_name=f"{item.name}/{node}", geom_name=f"{item.name}/{key}",
                                parent_node_name=item.name, transform=transform)
    return loaded

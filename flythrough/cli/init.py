"""``flythrough init MESH -o SPEC``: write a commented starter spec orbiting a mesh (or a built-in scene)."""

from __future__ import annotations

import argparse
from pathlib import Path

from flythrough.cli.files import write_text
from flythrough.errors import SceneError
from flythrough.safeio import check_name, check_output

#: The starter spec's comments, by field path.
COMMENTS = {
    "scene.mesh": "Mesh or scene file, relative to this file (or builtin = \"gallery\" instead).",
    "scene.builtin": "A built-in procedural scene (or mesh = \"file.glb\" instead).",
    "scene.background": "Clear colour [r, g, b], floats in [0, 1].",
    "scene.ambient": "Ambient light level in [0, 1].",
    "scene.lights": "Add the default light rig when the scene brings no lights.",
    "scene.up": "World up: the camera stays level with it. Z-up scenes use [0, 0, 1].",
    "output.width": "Frame size in pixels (render --size WxH or --scale F is a quick look beside it).",
    "output.height": "",
    "output.fps": "Frames per second.",
    "output.duration": "Seconds (or frames = N instead).",
    "output.dir": "Where the frames go, relative to this file.",
    "output.pattern": "Frame file names: str.format with index.",
    "camera.fov": "Vertical field of view, degrees. Add near = / far = to fix the clip planes (default: "
    "from the scene bounds).",
    "camera.clearance": "Distance to keep from every surface (scene units); closer is reported like a collision.",
    "path.closed": "A loop: the path returns to its first key.",
    "path.collisions": "\"error\": crossing a surface or being inside a closed mesh stops validate and render;\n"
    "\"warn\": only reported; \"allow\": silent.",
    "path.timing": "\"constant\" speed, an easing (\"ease-in-out\", \"smoothstep\", ...), \"cubic-bezier(x1, y1, "
    "x2, y2)\",\nor distance-time keys [[t, d], ...] normalised to [0, 1].",
    "path.sync": "\"keys\": every channel passes key i with the position; \"independent\": each on its own timing.",
    "path.retime": "With max_turn_rate = degrees per second: slow down where the view would turn faster\n"
    "(keeping the duration where running up to 2x faster elsewhere pays for it).",
    "path.target": "The point looked at. Or [path.look_at] keys = [...], or look = \"ahead\" (along the path).",
    "path.position.kind": "Curve family: linear, polynomial, piecewise-cubic, bezier, bspline, natural, "
    "catmull-rom,\nkochanek-bartels, least-squares. Family options (alpha, tension, ...) go here too.",
    "path.position.keys": "Camera positions [x, y, z]; add times = [...] (seconds) to pass each at a given time.",
    "look.shadows": "The key light's soft shadow, fixed in the world (about 1.5x the time of a frame without;\n"
    "false, or no [look] section, for the plain light).",
}


def register(subparsers: argparse._SubParsersAction, summary: str) -> None:
    parser = subparsers.add_parser("init", help=summary,
                                   description=__doc__.split(":", 1)[1].strip())
    parser.add_argument("mesh", help="a mesh file, or the name of a built-in scene")
    parser.add_argument("-o", "--output", type=Path, required=True, help="the spec file to write")
    parser.add_argument("--overwrite", action="store_true", help="replace the spec if it exists")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from flythrough.animation.orbit import framed_orbit, object_points
    from flythrough.export.spec_text import shot_data, to_toml
    from flythrough.scene.builtins import BUILTIN_SCENES
    from flythrough.scene.load import scene_meshes
    from flythrough.spec.look import Look

    check_name(args.output, "spec file")
    mesh = Path(args.mesh)
    check_name(mesh, "mesh file")
    check_output(args.output, overwrite=args.overwrite)
    spec = args.output.resolve()
    if mesh.is_file():
        scene = {"mesh": mesh.resolve()}
        meshes = scene_meshes(mesh)
    elif args.mesh in BUILTIN_SCENES:
        scene = {"builtin": args.mesh}
        meshes = scene_meshes(args.mesh)
    else:
        raise SceneError(f"mesh {args.mesh!r} is neither a file nor a built-in scene ({', '.join(BUILTIN_SCENES)})")
    shot = framed_orbit(object_points(meshes), source=spec, scene=scene).model_copy(
        update={"look": Look(shadows=True)})
    header = (f"flythrough shot: an orbit around {args.mesh}.\nCheck it with `flythrough validate {args.output}`, "
              f"render it with `flythrough render {args.output}`.\n"
              "Its [look] casts soft shadows: about 1.5x the time of a plain frame. For the finished look (tone\n"
              "mapping and baked ambient occlusion too) set preset = \"studio\" in it, or render with --look studio:\n"
              "about 6x (1280x720 on 2 CPU cores, tests/benchmarks/bench_look.py).")
    points = object_points(meshes)
    size = float(np.linalg.norm(np.ptp(points, axis=0))) if len(points) else 1.0
    data = shot_data(shot, folder=spec.parent, keep=COMMENTS, precision=1e-6 * (size or 1.0))
    write_text(spec, to_toml(data, comments=COMMENTS, header=header), overwrite=args.overwrite)
    print(f"wrote {args.output}: an orbit of {len(shot.path.position.keys)} keys, {shot.output.duration:g} s")
    return 0

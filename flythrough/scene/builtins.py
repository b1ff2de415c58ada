"""The built-in procedural scenes (gallery, shapes, traffic): meshes made here, no file to read.

Each is a trimesh scene, y up, ground at y = 0, whose nodes carry names (collision reports and animated
objects use them); :data:`BUILTIN_SCENES` lists them and :func:`builtin_scene` builds one.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import trimesh
from PIL import Image


def _piece(
    mesh: trimesh.Trimesh,
    at: tuple[float, float, float],
    rgb: tuple[int, int, int],
    *,
    spin: float = 0.0,
    upright: bool = False,
    flat: bool = False,
) -> trimesh.Trimesh:
    """A primitive in one colour, moved to `at`.

    upright turns trimesh's z axis (of cylinders, cones, capsules, tori) to y; spin (degrees) is about y;
    flat gives every face its own vertices, so it is shaded with the face's normal.
    """
    if upright:
        mesh.apply_transform(trimesh.transformations.rotation_matrix(-np.pi / 2, [1, 0, 0]))
    transform = trimesh.transformations.rotation_matrix(np.radians(spin), [0, 1, 0])
    transform[:3, 3] = at
    mesh.apply_transform(transform)
    if flat:
        mesh.unmerge_vertices()
    mesh.visual.vertex_colors = np.array([*rgb, 255], dtype=np.uint8)
    return mesh


def _checker_ground(size: tuple[float, float], *, cell: float, colours: tuple) -> trimesh.Trimesh:
    """A textured quad on y = 0 centred at the origin: (x, z) extent `size`, checker squares of `cell` units."""
    sx, sz = size
    nx, nz = round(sx / cell), round(sz / cell)
    pixels = 16
    ix, iz = np.meshgrid(np.arange(nx * pixels) // pixels, np.arange(nz * pixels) // pixels)
    image = np.asarray(colours, dtype=np.uint8)[(ix + iz) % 2]
    vertices = np.array([[-sx / 2, 0, -sz / 2], [sx / 2, 0, -sz / 2], [sx / 2, 0, sz / 2], [-sx / 2, 0, sz / 2]])
    uv = np.array([[0, 1], [1, 1], [1, 0], [0, 0]], dtype=np.float64)
    faces = np.array([[0, 2, 1], [0, 3, 2]])
    material = trimesh.visual.material.PBRMaterial(
        baseColorTexture=Image.fromarray(image), metallicFactor=0.0, roughnessFactor=0.9
    )
    visual = trimesh.visual.TextureVisuals(uv=uv, material=material)
    return trimesh.Trimesh(vertices=vertices, faces=faces, visual=visual, process=False)


def _gallery() -> trimesh.Scene:
    """A little street along x (x in [-10, 10]) between two rows of varied objects, y up, ground at y = 0."""
    c = trimesh.creation
    ground = _checker_ground((24.0, 10.0), cell=1.0, colours=((196, 190, 178), (122, 118, 112)))
    walls = [_piece(c.box((24.0, 1.2, 0.3)), (0, 0.6, side * 4.6), (170, 150, 130), flat=True) for side in (-1, 1)]
    objects = [
        _piece(c.box((1.2, 1.2, 1.2)), (-8.5, 0.6, -2.4), (200, 60, 50), spin=20, flat=True),
        _piece(c.icosphere(subdivisions=3, radius=0.8), (-7.0, 0.8, 2.5), (60, 120, 210)),
        _piece(c.cylinder(radius=0.5, height=2.4, sections=48), (-5.2, 1.2, -2.6), (230, 180, 40), upright=True),
        _piece(c.cone(radius=0.8, height=2.0, sections=48), (-3.4, 0.0, 2.3), (80, 170, 90), upright=True),
        _piece(c.torus(major_radius=0.8, minor_radius=0.25), (-1.5, 1.4, -2.5), (180, 70, 170), spin=35),
        _piece(c.box((0.8, 3.0, 0.8)), (0.3, 1.5, 2.6), (240, 240, 235), spin=45, flat=True),
        _piece(c.capsule(height=1.2, radius=0.45), (2.0, 1.05, -2.3), (240, 120, 40), upright=True),
        _piece(c.icosphere(subdivisions=1, radius=0.9), (3.8, 0.9, 2.4), (40, 180, 190), flat=True),
        _piece(c.box((2.0, 0.6, 1.0)), (5.6, 0.3, -2.5), (110, 80, 60), spin=-15, flat=True),
        _piece(c.icosphere(subdivisions=3, radius=0.5), (5.6, 1.1, -2.5), (220, 40, 90)),
        _piece(c.cylinder(radius=0.9, height=0.5, sections=6), (7.4, 0.25, 2.4), (90, 90, 200), upright=True),
        _piece(c.cone(radius=0.6, height=1.8, sections=5), (7.4, 0.5, 2.4), (250, 210, 60), upright=True, flat=True),
        _piece(c.torus(major_radius=1.6, minor_radius=0.2), (10.5, 1.8, 0.0), (210, 170, 60), spin=90),
    ]
    names = ["ground", "wall -z", "wall +z", "red cube", "blue sphere", "yellow cylinder", "green cone",
             "purple torus", "white pillar", "orange capsule", "teal icosahedron", "brown block", "pink sphere",
             "blue hexagon", "yellow pyramid", "ring"]
    return _named([ground, *walls, *objects], names)


def _named(meshes: list[trimesh.Trimesh], names: list[str]) -> trimesh.Scene:
    """A scene whose nodes carry the given names (collision reports name them)."""
    for mesh, name in zip(meshes, names, strict=True):
        mesh.metadata["name"] = name
    return trimesh.Scene(meshes)


def _shapes() -> trimesh.Scene:
    """Four flat-shaded solid-coloured primitives on a grey plane: pixels that do not depend on smoothing."""
    c = trimesh.creation
    return _named(
        [
            _piece(c.box((6.0, 0.1, 6.0)), (0, -0.05, 0), (128, 128, 128), flat=True),
            _piece(c.box((1.0, 1.0, 1.0)), (-1.5, 0.5, 0), (220, 30, 30), flat=True),
            _piece(c.icosphere(subdivisions=1, radius=0.6), (0, 0.6, -1.2), (30, 200, 40), flat=True),
            _piece(
                c.cylinder(radius=0.5, height=1.2, sections=8), (1.5, 0.6, 0), (30, 60, 220), upright=True, flat=True
            ),
            _piece(c.cone(radius=0.5, height=1.0, sections=6), (0, 0, 1.4), (240, 220, 20), upright=True, flat=True),
        ],
        ["ground", "red cube", "green sphere", "blue cylinder", "yellow cone"],
    )


def _traffic() -> trimesh.Scene:
    """The gallery's street with a little car parked at its west end: node "car" (facing +x, origin on the
    ground between its wheels) holding "car_body", "car_cabin" and four wheels "wheel_fl", "wheel_fr", ...,
    so a spec can animate it by name."""
    c = trimesh.creation
    scene = _gallery()
    car = trimesh.transformations.translation_matrix([-9.0, 0.0, 0.0])
    scene.graph.update(frame_to="car", frame_from=scene.graph.base_frame, matrix=car)
    parts = {
        "car_body": _piece(c.box((1.7, 0.45, 0.9)), (0.0, 0.45, 0.0), (240, 200, 30), flat=True),
        "car_cabin": _piece(c.box((0.85, 0.4, 0.8)), (-0.15, 0.875, 0.0), (60, 70, 90), flat=True),
    }
    for name, x, z in (("wheel_fl", 0.55, 0.42), ("wheel_fr", 0.55, -0.42), ("wheel_rl", -0.55, 0.42),
                       ("wheel_rr", -0.55, -0.42)):
        parts[name] = _piece(c.cylinder(radius=0.24, height=0.16, sections=16), (x, 0.24, z), (30, 30, 30),
                             flat=True)
    for name, mesh in parts.items():
        scene.add_geometry(mesh, node_name=name, geom_name=name, parent_node_name="car")
    return scene


_BUILDERS: dict[str, Callable[[], trimesh.Scene]] = {"gallery": _gallery, "shapes": _shapes, "traffic": _traffic}
BUILTIN_SCENES = tuple(_BUILDERS)


def builtin_scene(name: str) -> trimesh.Scene:
    """A fresh trimesh scene of the built-in `name` (one of :data:`BUILTIN_SCENES`)."""
    return _BUILDERS[name]()

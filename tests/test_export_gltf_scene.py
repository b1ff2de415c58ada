"""The scene in the glTF export as flythrough draws it: normals, materials (factors as floats), textures stored
once with their sampler, point clouds, the lights and background; read back raw, by pygltflib and by trimesh,
checked by the Khronos validator, and compared with the meshes the renderer builds (pyrender)."""

from __future__ import annotations

import io
import itertools

import numpy as np
import pytest
import trimesh
from gltf_helpers import accessor, needs_validator, raw_gltf, validate
from PIL import Image
from render_helpers import with_gl

from flythrough.animation.camera import shot_poses
from flythrough.export.gltf import gltf_bytes
from flythrough.export.gltf_scene import COLOURED_MATERIAL, SAMPLER
from flythrough.scene.load import scene_meshes
from flythrough.scene.meshes import vertex_normals
from flythrough.scene.scene import HEADLIGHT, PLAIN_MATERIAL, rig_poses
from flythrough.spec.scene import Scene as SceneSection

CHECKER = Image.fromarray(np.kron(np.array([[0, 255], [255, 0]], dtype=np.uint8), np.ones((8, 8), np.uint8)))


def _mixed() -> trimesh.Scene:
    """Every kind of geometry the renderer draws: vertex colours (smooth), face colours, nothing (plain), two
    PBR materials and an OBJ material sharing one texture, a coloured point cloud, a path (not drawn), a child
    node under a turned parent."""
    c = trimesh.creation
    smooth = c.icosphere(subdivisions=2, radius=0.5)
    smooth.visual.vertex_colors = np.array([30, 120, 200, 255], dtype=np.uint8)
    faces = c.box((1.0, 1.0, 1.0))
    faces.visual.face_colors = np.column_stack([np.arange(12) * 20, np.full(12, 90), np.full(12, 40), np.full(12, 255)])
    plain = c.cylinder(radius=0.3, height=1.0, sections=12)
    quad = trimesh.Trimesh(vertices=[[0, 0, 0], [1, 0, 0], [1, 0, -1], [0, 0, -1]], faces=[[0, 1, 2], [0, 2, 3]],
                           process=False)
    uv = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=np.float64)
    textured = []
    for colour, roughness in (((0.5, 0.25, 0.75, 1.0), 0.4), ((1.0, 1.0, 1.0, 1.0), 0.9)):
        material = trimesh.visual.material.PBRMaterial(baseColorTexture=CHECKER, baseColorFactor=colour,
                                                       metallicFactor=0.0, roughnessFactor=roughness)
        textured.append(trimesh.Trimesh(vertices=quad.vertices, faces=quad.faces, process=False,
                                        visual=trimesh.visual.TextureVisuals(uv=uv, material=material)))
    obj = trimesh.Trimesh(vertices=quad.vertices, faces=quad.faces, process=False, visual=trimesh.visual.TextureVisuals(
        uv=uv, material=trimesh.visual.material.SimpleMaterial(image=CHECKER, diffuse=(200, 180, 160, 255), Ns=30.0)))
    cloud = trimesh.PointCloud(np.random.default_rng(3).uniform(-1, 1, (50, 3)),
                               colors=np.tile([250, 10, 128, 255], (50, 1)).astype(np.uint8))
    scene = trimesh.Scene()
    scene.add_geometry(smooth, node_name="smooth", geom_name="smooth")
    shift = trimesh.transformations.translation_matrix([2, 0, 0])
    scene.add_geometry(faces, node_name="faces", geom_name="faces", transform=shift)
    parent = trimesh.transformations.rotation_matrix(0.3, [0, 1, 0])
    parent[:3, 3] = [0, 0, 3]
    scene.graph.update(frame_to="parent", frame_from=scene.graph.base_frame, matrix=parent)
    scene.add_geometry(plain, node_name="plain", geom_name="plain", parent_node_name="parent",
                       transform=trimesh.transformations.translation_matrix([0, 1, 0]))
    for index, mesh in enumerate(textured):
        scene.add_geometry(mesh, node_name=f"textured {index}", geom_name=f"textured {index}")
    scene.add_geometry(obj, node_name="obj", geom_name="obj")
    scene.add_geometry(cloud, node_name="cloud", geom_name="cloud")
    scene.add_geometry(trimesh.load_path([[0, 0, 0], [1, 1, 1]]), node_name="path", geom_name="path")
    return scene


@pytest.fixture(scope="module")
def poses():
    from test_export_cameras import _shot

    return shot_poses(_shot())


@pytest.fixture(scope="module")
def mixed(poses) -> tuple[trimesh.Scene, bytes]:
    scene = _mixed()
    return scene, gltf_bytes(poses, width=320, height=180, fps=12.0, near=0.1, far=50.0, scene=scene, lights=True,
                             background=(0.62, 0.73, 0.86), ambient=0.3)


def _mesh_named(document: dict, name: str) -> dict:
    return next(mesh for mesh in document["meshes"] if mesh["name"] == name)["primitives"][0]


def _material(document: dict, primitive: dict) -> dict:
    return document["materials"][primitive["material"]]


def test_normals_are_the_renderers(mixed):
    scene, data = mixed
    document, blob = raw_gltf(data)
    for name in ("smooth", "plain", "textured 0"):
        primitive = _mesh_named(document, name)
        mesh = scene.geometry[name]
        np.testing.assert_array_equal(accessor(document, blob, primitive["attributes"]["POSITION"]),
                                      mesh.vertices.astype(np.float32))
        np.testing.assert_allclose(accessor(document, blob, primitive["attributes"]["NORMAL"]),
                                   vertex_normals(mesh.vertices, mesh.faces), atol=1e-7)
    # One colour per face: faceted, as the renderer draws it (three vertices of its own per face, its normal).
    primitive, box = _mesh_named(document, "faces"), scene.geometry["faces"]
    assert "indices" not in primitive
    np.testing.assert_allclose(accessor(document, blob, primitive["attributes"]["NORMAL"]),
                               np.repeat(box.face_normals, 3, axis=0), atol=1e-7)
    colours = accessor(document, blob, primitive["attributes"]["COLOR_0"])
    np.testing.assert_allclose(colours * 255, np.repeat(box.visual.face_colors, 3, axis=0), atol=1e-9)


def test_materials_as_drawn_with_float_factors(mixed):
    document, _ = raw_gltf(mixed[1])
    coloured = _material(document, _mesh_named(document, "smooth"))
    assert coloured["pbrMetallicRoughness"] == {"baseColorFactor": [1.0, 1.0, 1.0, 1.0], "metallicFactor": 0.2,
                                                "roughnessFactor": 0.8}
    assert _material(document, _mesh_named(document, "faces")) == coloured  # one material for both
    plain = _material(document, _mesh_named(document, "plain"))["pbrMetallicRoughness"]
    assert plain == {"baseColorFactor": [0.78, 0.78, 0.76, 1.0], "metallicFactor": 0.0, "roughnessFactor": 0.65}
    assert {m["alphaMode"] for m in document["materials"]} == {"OPAQUE"}  # nothing is translucent
    # The OBJ material as pyrender reads it: roughness from Ns, metallic 1 (pyrender's default).
    obj = _material(document, _mesh_named(document, "obj"))["pbrMetallicRoughness"]
    assert obj["roughnessFactor"] == pytest.approx((2 / 32) ** 0.25) and obj["metallicFactor"] == 1.0
    np.testing.assert_allclose(obj["baseColorFactor"], np.array([200, 180, 160, 255]) / 255, atol=1e-15)


def test_a_shared_texture_is_stored_once_with_the_renderers_sampler(mixed):
    document, blob = raw_gltf(mixed[1])
    assert len(document["images"]) == len(document["textures"]) == len(document["samplers"]) == 1
    assert document["samplers"][0] == SAMPLER and document["textures"][0] == {"sampler": 0, "source": 0}
    users = [_material(document, _mesh_named(document, name)) for name in ("textured 0", "textured 1", "obj")]
    assert [m["pbrMetallicRoughness"]["baseColorTexture"] for m in users] == [{"index": 0}] * 3
    assert len({repr(m) for m in users}) == 3  # three materials, one texture
    view = document["bufferViews"][document["images"][0]["bufferView"]]
    stored = Image.open(io.BytesIO(blob[view["byteOffset"] : view["byteOffset"] + view["byteLength"]]))
    np.testing.assert_array_equal(np.asarray(stored), np.asarray(CHECKER))  # the pixels, losslessly
    # trimesh's v runs up the image, glTF's down.
    uv = accessor(document, blob, _mesh_named(document, "textured 0")["attributes"]["TEXCOORD_0"])
    np.testing.assert_array_equal(uv, [[0, 1], [1, 1], [1, 0], [0, 0]])


def test_points_are_unlit_with_linear_colours_and_paths_left_out(mixed):
    document, blob = raw_gltf(mixed[1])
    primitive = _mesh_named(document, "cloud")
    assert primitive["mode"] == 0 and _material(document, primitive)["extensions"] == {"KHR_materials_unlit": {}}
    colour = accessor(document, blob, primitive["attributes"]["COLOR_0"])[0]
    np.testing.assert_allclose(colour, [(250 / 255 + 0.055) ** 2.4 / 1.055**2.4, 10 / 255 / 12.92,
                                        ((128 / 255 + 0.055) / 1.055) ** 2.4, 1.0], rtol=1e-6)
    assert "path" not in {m["name"] for m in document["meshes"]}
    assert "KHR_materials_unlit" in document["extensionsUsed"]


def test_lights_and_background(mixed):
    document, _ = raw_gltf(mixed[1])
    lights = document["extensions"]["KHR_lights_punctual"]["lights"]
    rig = rig_poses(np.array([0.0, 1.0, 0.0]))
    assert [light["intensity"] for light in lights] == [*(float(i) for _, i in rig), HEADLIGHT]
    assert {light["type"] for light in lights} == {"directional"}
    for index, (pose, _) in enumerate(rig):
        (node,) = [n for n in document["nodes"] if n.get("extensions", {}).get("KHR_lights_punctual") == {
            "light": index}]
        np.testing.assert_allclose(np.reshape(node["matrix"], (4, 4)).T, pose, atol=1e-12)
    camera = next(n for n in document["nodes"] if "camera" in n)
    (headlight,) = camera["children"]
    assert document["nodes"][headlight]["extensions"] == {"KHR_lights_punctual": {"light": 3}}
    assert "matrix" not in document["nodes"][headlight]  # it shines where the camera looks
    assert document["scenes"][0]["extras"] == {"background": [0.62, 0.73, 0.86], "ambient": 0.3}


def test_trimesh_and_pygltflib_read_it_back(mixed):
    import pygltflib

    scene, data = mixed
    loaded = trimesh.load(trimesh.util.wrap_as_stream(data), file_type="glb", force="scene", process=False)
    for name in ("smooth", "plain", "textured 1"):
        world, key = loaded.graph[name]
        np.testing.assert_allclose(world, scene.graph[name][0], atol=1e-12)
        np.testing.assert_allclose(loaded.geometry[key].vertices, scene.geometry[name].vertices, atol=1e-6)
        np.testing.assert_allclose(loaded.geometry[key].vertex_normals,
                                   vertex_normals(scene.geometry[name].vertices, scene.geometry[name].faces), atol=1e-6)
    assert loaded.geometry["textured 0"].visual.material.baseColorTexture.size == (16, 16)
    gltf = pygltflib.GLTF2.load_from_bytes(data)
    assert gltf.materials[gltf.meshes[0].primitives[0].material].pbrMetallicRoughness.metallicFactor == 0.2
    assert len(gltf.meshes) == 7 and gltf.samplers[0].minFilter == SAMPLER["minFilter"]


@needs_validator
@pytest.mark.parametrize("name", ["mixed", "traffic"])
def test_khronos_validator_finds_nothing(name, poses, mixed):
    scene = mixed[0] if name == "mixed" else scene_meshes("traffic")
    for binary in (True, False):
        data = gltf_bytes(poses, width=320, height=180, fps=12.0, near=0.1, far=50.0, scene=scene, binary=binary,
                          lights=True, background=(0.1, 0.1, 0.1), objects={"car": _moving(len(poses))} if
                          name == "traffic" else None)
        report = validate(data)
        assert (report["numErrors"], report["numWarnings"], report["numHints"]) == (0, 0, 0), report["messages"]
        # Infos: the validator's incomplete support of KHR_animation_pointer, the street's 384 x 160 texture.
        assert {m["code"] for m in report["messages"]} <= {"INCOMPLETE_EXTENSION_SUPPORT", "IMAGE_NPOT_DIMENSIONS"}


def _moving(count: int) -> np.ndarray:
    transforms = np.tile(np.eye(4), (count, 1, 1))
    transforms[:, 0, 3] = np.linspace(-9, 9, count)
    return transforms


@with_gl
def test_the_export_draws_what_the_renderer_draws(mixed):
    """Drift check: for every geometry of the built-ins and the mixed scene, the glTF's normals and material
    factors are those of the pyrender mesh flythrough's renderer builds (flythrough.scene.scene)."""
    from flythrough.gl.platform import load_pyrender
    from flythrough.gl.scenes import PointStyle
    from flythrough.scene.scene import _pyrender_mesh

    pyrender = load_pyrender()
    up = np.array([0.0, 1.0, 0.0])
    scenes = (mixed[0], scene_meshes("gallery"), scene_meshes("shapes"))
    creases = (SceneSection.model_fields["crease_angle"].default, 0.0, 180.0)  # the default, flat, smooth
    for scene, crease in itertools.product(scenes, creases):
        document, blob = raw_gltf(gltf_bytes(shot_poses(_camera()), width=64, height=48, fps=12.0, near=0.1,
                                             far=50.0, scene=scene, crease=crease))
        for key, geometry in scene.geometry.items():
            drawn = _pyrender_mesh(pyrender, geometry, PointStyle(), up, crease)
            if drawn is None:
                assert key not in {m["name"] for m in document["meshes"]}
                continue
            if not isinstance(geometry, trimesh.Trimesh) or not len(geometry.faces):
                continue  # a point cloud: its own shader
            (primitive,) = drawn[0].primitives
            written = _mesh_named(document, key)
            np.testing.assert_allclose(accessor(document, blob, written["attributes"]["NORMAL"]), primitive.normals,
                                       atol=1e-6)
            np.testing.assert_allclose(accessor(document, blob, written["attributes"]["POSITION"]),
                                       primitive.positions, atol=1e-6)
            pbr = _material(document, written)["pbrMetallicRoughness"]
            material = primitive.material
            np.testing.assert_allclose(pbr["baseColorFactor"], material.baseColorFactor, atol=1e-7)
            assert (pbr["metallicFactor"], pbr["roughnessFactor"]) == pytest.approx(
                (material.metallicFactor, material.roughnessFactor))
            assert ("baseColorTexture" in pbr) == (material.baseColorTexture is not None)
    assert COLOURED_MATERIAL["metallicFactor"] == 0.2 and PLAIN_MATERIAL["roughnessFactor"] == 0.65


def _camera():
    from test_export_cameras import _shot

    return _shot()

"""The scene's meshes in a glTF document as flythrough draws them (:mod:`flythrough.scene.scene`), and the writer
every part of the glTF export shares (:class:`GltfWriter`: one binary buffer, typed views, accessors).

What is drawn is written, not what trimesh's own exporter would write:

- Vertex normals as the renderer shades with them (:func:`~flythrough.scene.meshes.vertex_normals`, angle
  weighted); a mesh with one colour per face gets its own vertices per face and the face's normal, as drawn.
- Materials as drawn: a mesh with vertex or face colours gets pyrender's material for them (white, metallic
  0.2, roughness 0.8: glTF multiplies COLOR_0 in), a mesh that brings nothing flythrough's plain grey
  (:data:`~flythrough.scene.scene.PLAIN_MATERIAL`), a textured one its own factors as pyrender reads them (an
  OBJ's material: roughness from its Ns, metallic 1). Factors are written as the floats the renderer uses.
  ``alphaMode`` is BLEND only where something is translucent (pyrender blends every coloured mesh, which draws
  the same where everything is opaque).
- Textures stored once however many materials use them (the same image, by its pixels), PNG (the decoded
  pixels the renderer samples), each with pyrender's sampler: linear, mipmapped, repeating.
- Point clouds are POINTS primitives with KHR_materials_unlit, their colours as flythrough draws them (the
  file's or the height ramp's; glTF's COLOR_0 is linear, so the sRGB colours are linearised). Their size on
  screen is not a glTF notion.
- The node tree and names of the scene are kept (the objects the spec animates are nodes of it); geometry
  pyrender cannot draw (paths) is left out, as it is from the frames.
"""

from __future__ import annotations

import hashlib
import io
from collections.abc import Collection

import numpy as np

FLOAT, UNSIGNED_BYTE, UNSIGNED_INT = 5126, 5121, 5125
ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963
POINTS, TRIANGLES = 0, 4
UNLIT = "KHR_materials_unlit"
#: pyrender's sampler for every texture it draws: LINEAR magnification, LINEAR_MIPMAP_LINEAR minification, REPEAT.
SAMPLER = {"magFilter": 9729, "minFilter": 9987, "wrapS": 10497, "wrapT": 10497}
#: pyrender's material for a mesh with vertex or face colours (its Mesh._get_trimesh_props): COLOR_0 tints it.
COLOURED_MATERIAL = {"baseColorFactor": (1.0, 1.0, 1.0, 1.0), "metallicFactor": 0.2, "roughnessFactor": 0.8}
_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}
_TEXTURES = ("baseColorTexture", "metallicRoughnessTexture", "normalTexture", "occlusionTexture", "emissiveTexture")


class GltfWriter:
    """A glTF document being written: ``gltf`` (a pygltflib.GLTF2 with one scene) and the bytes of its one buffer."""

    def __init__(self, pygltflib: object, *, generator: str = "flythrough") -> None:
        self.pygltflib = pygltflib
        self.gltf = pygltflib.GLTF2(asset=pygltflib.Asset(generator=generator, version="2.0"),
                                    scenes=[pygltflib.Scene(nodes=[])], scene=0)
        self.blob = bytearray()
        self._images: dict[bytes, int] = {}
        self._textures: dict[int, int] = {}
        self._materials: dict[str, int] = {}
        self._sampler: int | None = None

    def view(self, data: bytes, *, target: int | None = None) -> int:
        """A buffer view of ``data`` (aligned to 4 bytes), its index."""
        while len(self.blob) % 4:
            self.blob.append(0)
        self.gltf.bufferViews.append(self.pygltflib.BufferView(buffer=0, byteOffset=len(self.blob),
                                                               byteLength=len(data), target=target))
        self.blob.extend(data)
        return len(self.gltf.bufferViews) - 1

    def accessor(self, values: np.ndarray, kind: str, *, component: int = FLOAT, target: int | None = None,
                 normalized: bool = False) -> int:
        """An accessor of (N,) or (N, width) values stored as float32 (``component`` FLOAT), unsigned bytes or
        unsigned ints, with its min and max; its index."""
        dtype = {FLOAT: "<f4", UNSIGNED_BYTE: "u1", UNSIGNED_INT: "<u4"}[component]
        data = np.ascontiguousarray(values, dtype=dtype)
        flat = data.reshape(len(data), -1)
        bounds = {} if normalized else {"min": flat.min(axis=0).tolist(), "max": flat.max(axis=0).tolist()}
        self.gltf.accessors.append(self.pygltflib.Accessor(
            bufferView=self.view(data.tobytes(), target=target), componentType=component, count=len(data),
            type=kind, normalized=normalized or None, **bounds))
        return len(self.gltf.accessors) - 1

    def material(self, entry: dict) -> int:
        """The index of a material (glTF JSON), the same one for equal materials."""
        key = repr(sorted(entry.items()))
        if key not in self._materials:
            self.gltf.materials.append(self.pygltflib.Material(**entry))
            self._materials[key] = len(self.gltf.materials) - 1
        return self._materials[key]

    def texture(self, image: object) -> int:
        """The index of the texture of a PIL image with pyrender's sampler: one image, texture and sampler
        however many materials use it (the same pixels are the same image)."""
        encoded = _png(image)
        digest = hashlib.sha256(encoded).digest()
        if digest not in self._images:
            self.gltf.images.append(self.pygltflib.Image(bufferView=self.view(encoded), mimeType="image/png"))
            self._images[digest] = len(self.gltf.images) - 1
        source = self._images[digest]
        if source not in self._textures:
            if self._sampler is None:
                self.gltf.samplers.append(self.pygltflib.Sampler(**SAMPLER))
                self._sampler = len(self.gltf.samplers) - 1
            self.gltf.textures.append(self.pygltflib.Texture(sampler=self._sampler, source=source))
            self._textures[source] = len(self.gltf.textures) - 1
        return self._textures[source]

    def uses(self, extension: str) -> None:
        self.gltf.extensionsUsed = sorted({*self.gltf.extensionsUsed, extension})

    def to_bytes(self, *, binary: bool) -> bytes:
        """GLB bytes, or glTF JSON with the buffer embedded as a data URI."""
        import base64

        self.gltf.buffers = [self.pygltflib.Buffer(byteLength=len(self.blob))]
        if binary:
            self.gltf.set_binary_blob(bytes(self.blob))
            return b"".join(self.gltf.save_to_bytes())
        self.gltf.buffers[0].uri = "data:application/octet-stream;base64," + base64.b64encode(self.blob).decode()
        return self.gltf.to_json().encode("utf-8")


def add_scene(writer: GltfWriter, scene: object, *, world: np.ndarray, up: np.ndarray,
              keep: Collection[str] = (), crease: float = 180.0) -> dict[str, int]:
    """Add a trimesh.Scene's node tree (its root nodes turned by ``world`` (4, 4)) with its meshes as drawn;
    ``up`` (3,) the spec's world up (a point cloud without colours is coloured by height along it). Nodes that
    hold nothing drawn are left out, except those named in ``keep`` (the animated ones); ``crease`` (degrees)
    splits normals at sharp edges as the renderer does.
    Returns the node indices by name."""
    graph = scene.graph
    children = graph.transforms.children
    meshes: dict[str, int | None] = {}
    named: dict[str, int] = {}

    def add(node: str, parent: str, turn: np.ndarray) -> int | None:
        edge = graph.transforms.edge_data.get((parent, node), {})
        local = turn @ np.asarray(edge.get("matrix", np.eye(4)), dtype=np.float64)
        key = edge.get("geometry")
        if key is not None and key not in meshes:
            meshes[key] = _mesh(writer, scene.geometry[key], str(key), up, crease)
        kids = [index for child in children.get(node, []) if (index := add(child, node, np.eye(4))) is not None]
        mesh = meshes.get(key) if key is not None else None
        if mesh is None and not kids and str(node) not in keep:
            return None
        entry = writer.pygltflib.Node(name=str(node), mesh=mesh, children=kids)
        if not np.allclose(local, np.eye(4), rtol=0, atol=1e-15):
            entry.matrix = local.T.reshape(-1).tolist()  # column-major
        writer.gltf.nodes.append(entry)
        named[str(node)] = len(writer.gltf.nodes) - 1
        return named[str(node)]

    roots = [add(node, graph.base_frame, world) for node in children.get(graph.base_frame, [])]
    writer.gltf.scenes[writer.gltf.scene].nodes.extend(root for root in roots if root is not None)
    return named


def _mesh(writer: GltfWriter, geometry: object, name: str, up: np.ndarray, crease: float) -> int | None:
    """The glTF mesh of one trimesh geometry as the renderer draws it, or None for what it does not draw."""
    import trimesh

    from flythrough.scene.points import is_point_cloud

    if is_point_cloud(geometry):
        primitive = _points(writer, geometry, up)
    elif isinstance(geometry, trimesh.Trimesh) and len(geometry.faces):
        primitive = _surface(writer, geometry, crease)
    else:
        return None
    writer.gltf.meshes.append(writer.pygltflib.Mesh(name=name, primitives=[primitive]))
    return len(writer.gltf.meshes) - 1


def _points(writer: GltfWriter, geometry: object, up: np.ndarray) -> object:
    from flythrough.scene.points import cloud_colours

    p = writer.pygltflib
    colours = _linear(cloud_colours(geometry, np.asarray(up, dtype=np.float64)) / 255.0)
    attributes = p.Attributes(POSITION=writer.accessor(geometry.vertices, "VEC3", target=ARRAY_BUFFER),
                              COLOR_0=writer.accessor(colours, "VEC4", target=ARRAY_BUFFER))
    writer.uses(UNLIT)
    material = writer.material({"name": "flythrough points", "extensions": {UNLIT: {}},
                                "pbrMetallicRoughness": {"metallicFactor": 0.0}})
    return p.Primitive(attributes=attributes, mode=POINTS, material=material)


def _surface(writer: GltfWriter, mesh: object, crease: float) -> object:
    """A triangle primitive: positions, normals (split at edges sharper than ``crease``), colours or texture
    coordinates, and the material drawn."""
    from flythrough.scene.meshes import crease_split, vertex_normals
    from flythrough.scene.scene import PLAIN_MATERIAL, decorated

    p = writer.pygltflib
    kind = mesh.visual.kind if decorated(mesh) else None
    faces = np.asarray(mesh.faces)
    colours = uv = None
    if kind == "face":  # one colour per face: every face has its own vertices and the face's normal
        positions = np.asarray(mesh.vertices)[faces].reshape(-1, 3)
        normals = np.repeat(np.asarray(mesh.face_normals), 3, axis=0)
        colours, faces = np.repeat(mesh.visual.face_colors, 3, axis=0), None
    else:
        source = np.arange(len(mesh.vertices))
        if crease < 180.0:
            source, faces = crease_split(mesh, crease)
        positions = np.asarray(mesh.vertices)[source]
        normals = vertex_normals(positions, faces)
        if kind == "vertex":
            colours = np.asarray(mesh.visual.vertex_colors)[source]
        elif kind == "texture" and getattr(mesh.visual, "uv", None) is not None and len(mesh.visual.uv) == len(
                mesh.vertices):
            uv = np.array(mesh.visual.uv, dtype=np.float64)[source, :2]
            uv[:, 1] = 1.0 - uv[:, 1]  # trimesh's v runs up the image, glTF's down
    attributes = p.Attributes(POSITION=writer.accessor(positions, "VEC3", target=ARRAY_BUFFER),
                              NORMAL=writer.accessor(_unit(normals), "VEC3", target=ARRAY_BUFFER))
    if colours is not None:
        colours = np.asarray(colours, dtype=np.uint8)
        attributes.COLOR_0 = writer.accessor(colours, "VEC4", component=UNSIGNED_BYTE, target=ARRAY_BUFFER,
                                             normalized=True)
    if uv is not None:
        attributes.TEXCOORD_0 = writer.accessor(uv, "VEC2", target=ARRAY_BUFFER)
    if kind in ("face", "vertex"):
        entry = _factors(COLOURED_MATERIAL, name="flythrough vertex colours", translucent=bool((colours[:, 3] <
                                                                                                255).any()))
    elif kind == "texture":
        entry = _textured(writer, mesh.visual.material, textured=uv is not None)
    else:
        entry = _factors(PLAIN_MATERIAL, name="flythrough plain")
    indices = None if faces is None else writer.accessor(faces.reshape(-1), "SCALAR", component=UNSIGNED_INT,
                                                         target=ELEMENT_ARRAY_BUFFER)
    return p.Primitive(attributes=attributes, indices=indices, mode=TRIANGLES, material=writer.material(entry))


def _factors(values: dict, *, name: str, translucent: bool = False) -> dict:
    """A material's glTF JSON from base colour, metallic and roughness factors (floats as given)."""
    colour = [float(c) for c in values["baseColorFactor"]]
    pbr = {"baseColorFactor": colour, "metallicFactor": float(values["metallicFactor"]),
           "roughnessFactor": float(values["roughnessFactor"])}
    return {"name": name, "pbrMetallicRoughness": pbr,
            "alphaMode": "BLEND" if translucent or colour[3] < 1 else "OPAQUE"}


def _textured(writer: GltfWriter, material: object, *, textured: bool) -> dict:
    """A trimesh material as pyrender draws it (its PBR factors, or an OBJ material's roughness from Ns)."""
    import trimesh

    if isinstance(material, trimesh.visual.material.PBRMaterial):
        images = {key: getattr(material, key) for key in _TEXTURES}
        colour = material.baseColorFactor
        values = {"baseColorFactor": (1.0, 1.0, 1.0, 1.0) if colour is None else np.asarray(colour) / 255.0,
                  "metallicFactor": 1.0 if material.metallicFactor is None else material.metallicFactor,
                  "roughnessFactor": 1.0 if material.roughnessFactor is None else material.roughnessFactor}
        extra = {"doubleSided": bool(material.doubleSided) or None}
        if material.emissiveFactor is not None:
            extra["emissiveFactor"] = [float(v) for v in np.asarray(material.emissiveFactor).reshape(3)]
    else:  # trimesh's SimpleMaterial (an OBJ's MTL), as pyrender turns it into a metallic-roughness one
        glossiness = material.kwargs.get("Ns", 1.0)
        glossiness = float(glossiness[0] if isinstance(glossiness, list) else glossiness)
        colour = material.diffuse
        values = {"baseColorFactor": (1.0, 1.0, 1.0, 1.0) if colour is None else np.asarray(colour) / 255.0,
                  "metallicFactor": 1.0, "roughnessFactor": (2 / (glossiness + 2)) ** 0.25}
        images, extra = {"baseColorTexture": material.image}, {}
    entry = _factors(values, name=getattr(material, "name", None) or "flythrough textured")
    images = {key: image for key, image in images.items() if image is not None and textured}
    if _translucent(images.get("baseColorTexture")):
        entry["alphaMode"] = "BLEND"
    for key, image in images.items():
        reference = {"index": writer.texture(image)}
        if key in ("baseColorTexture", "metallicRoughnessTexture"):
            entry["pbrMetallicRoughness"][key] = reference
        else:
            entry[key] = reference
    return entry | {key: value for key, value in extra.items() if value is not None}


def _translucent(image: object) -> bool:
    """Whether a PIL image has an alpha channel below 255 somewhere."""
    if image is None or "A" not in image.getbands():
        return False
    return image.getchannel("A").getextrema()[0] < 255


def _png(image: object) -> bytes:
    """The PNG bytes of a PIL image's pixels (palette and 16-bit images as 8-bit RGB(A), as pyrender reads them)."""
    if image.mode not in ("L", "LA", "RGB", "RGBA"):
        image = image.convert("RGBA" if "A" in image.getbands() or image.mode == "P" else "RGB")
    stream = io.BytesIO()
    image.save(stream, format="png")
    return stream.getvalue()


def _unit(normals: np.ndarray) -> np.ndarray:
    """(V, 3) float32 unit normals; the zero normals of vertices no face uses become +y (they draw nothing)."""
    normals = np.asarray(normals, dtype=np.float64)
    length = np.linalg.norm(normals, axis=1)
    unit = normals / np.where(length > 0, length, 1.0)[:, None]
    unit[~(length > 0)] = (0.0, 1.0, 0.0)
    return unit.astype(np.float32)


def _linear(srgb: np.ndarray) -> np.ndarray:
    """sRGB values in [0, 1] -> linear (the alpha column, if any, kept)."""
    values = np.array(srgb, dtype=np.float64)
    rgb = values[:, :3]
    values[:, :3] = np.where(rgb <= 0.04045, rgb / 12.92, ((rgb + 0.055) / 1.055) ** 2.4)
    return values

"""The ``[scene]`` section: what is filmed (a mesh file or a built-in scene), its background, lights and up.

The built-in scenes are named here, not imported from :mod:`flythrough.scene`, so reading a spec never loads
the mesh libraries; a test keeps :data:`BUILTIN_SCENES` equal to the builders of :mod:`flythrough.scene.load`.
"""

from __future__ import annotations

import math
from pathlib import Path

from pydantic import Field, ValidationInfo, field_validator, model_validator

from flythrough.limits import MAX_DISTANCE
from flythrough.spec.fields import Colour, Number, StrictModel, Vec3, mesh_path
from flythrough.spec.messages import unknown_name

#: The built-in procedural scenes (flythrough.scene builds them; a test keeps the two lists equal).
BUILTIN_SCENES = ("gallery", "shapes", "traffic")


class Scene(StrictModel):
    """What is filmed: a mesh file or a built-in scene, its background, lights and up axis."""

    mesh: Path | None = None
    """Mesh, scene or point-cloud file (.glb .gltf .obj .ply .stl .off .las .laz), relative to the spec; or builtin."""
    builtin: str | None = None
    """A built-in procedural scene instead of a file: "gallery", "shapes" or "traffic"."""
    background: Colour = (0.18, 0.2, 0.24)
    """Clear colour [r, g, b], floats in [0, 1]."""
    ambient: Number = Field(0.3, ge=0.0, le=1.0)
    """Ambient light level everywhere, in [0, 1] (with a [look], 0.4 of it: the rig's key models the form)."""
    lights: bool = True
    """Add the default light rig (key, fill, rim and a headlight) when the scene brings no lights."""
    up: Vec3 = (0.0, 1.0, 0.0)
    """World up; the camera stays level with it. Z-up scenes (scans, CAD) set [0, 0, 1]."""
    point_size: Number = Field(2.0, gt=0.0, le=1000.0)
    """Point clouds: the diameter of a point in output pixels."""
    point_size_world: Number | None = Field(None, gt=0.0, le=MAX_DISTANCE)
    """Point clouds: the diameter of a point in scene units instead (not with point_size)."""
    crease_angle: Number = Field(30.0, ge=0.0, le=180.0)
    """Degrees: surface normals are split where faces meet at more than this, so the flat faces of a CAD part
    shade flat while a smooth scan stays smooth (180: smooth everywhere): a mesh with more edges just under the
    angle (between half of it and it) than over it is a sampled surface, whose folds are not creases, and is not
    split. Meshes with a colour per face are always drawn flat."""
    flat_shading: bool = False
    """Every face shaded flat, with its own normal (a faceted look; the same as crease_angle = 0)."""

    @property
    def crease(self) -> float:
        """The crease angle the renderer and the glTF export shade with (degrees)."""
        return shading_crease(self.crease_angle, self.flat_shading)

    @field_validator("mesh", mode="before")
    @classmethod
    def _mesh_file(cls, value: object, info: ValidationInfo) -> object:
        return mesh_path(value, info)

    @field_validator("builtin")
    @classmethod
    def _known_builtin(cls, value: str | None) -> str | None:
        if value is not None and value not in BUILTIN_SCENES:
            raise ValueError(unknown_name("built-in scene", value, BUILTIN_SCENES))
        return value

    @field_validator("background")
    @classmethod
    def _unit_colour(cls, value: tuple[float, float, float]) -> tuple[float, float, float]:
        if not all(0.0 <= c <= 1.0 for c in value):
            raise ValueError(f"expected colour components in [0, 1], got {list(value)}")
        return value

    @field_validator("up")
    @classmethod
    def _unit_up(cls, value: tuple[float, float, float]) -> tuple[float, float, float]:
        norm = math.sqrt(sum(c * c for c in value))
        if norm == 0.0:
            raise ValueError("expected a non-zero up vector, got [0, 0, 0]")
        return tuple(c / norm for c in value)

    @model_validator(mode="after")
    def _one_source(self) -> Scene:
        if (self.mesh is None) == (self.builtin is None):
            raise ValueError("give exactly one of mesh (a file) or builtin (a procedural scene)")
        if {"point_size", "point_size_world"} <= self.model_fields_set:
            raise ValueError("give point_size (pixels) or point_size_world (scene units), not both")
        return self


def shading_crease(crease_angle: float, flat_shading: bool) -> float:
    """Degrees at which normals split: 0 with ``flat_shading`` (every face on its own), else ``crease_angle``."""
    return 0.0 if flat_shading else float(crease_angle)

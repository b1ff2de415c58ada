"""The ``[look]`` section: how the frames are finished (tone mapping, exposure, shadows), or a preset of them.

A spec without ``[look]`` renders as it always has (every golden image byte-identical). With it, the fields
left out come from ``preset`` ("plain" unless given), so ``preset = "studio"`` plus ``exposure = 1.25`` is the
studio look a stop brighter. ``render --look NAME`` replaces the preset and keeps the explicit fields.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import Field, ValidationInfo, field_validator, model_validator

from flythrough.spec.fields import Number, StrictModel, resolve_path
from flythrough.spec.messages import problem_at, raise_problems

#: Each preset's fields. "plain" is today's look on the rebalanced rig (the key light dominant).
PRESETS: dict[str, dict[str, object]] = {
    "plain": {"tone_mapping": "none", "exposure": 0.0, "shadows": False, "shadow_softness": 2.0,
              "ambient_occlusion": "off"},
    "studio": {"tone_mapping": "neutral", "exposure": 0.0, "shadows": True, "shadow_softness": 3.0,
               "ambient_occlusion": "baked"},
    "outdoor": {"tone_mapping": "aces", "exposure": 0.0, "shadows": True, "shadow_softness": 0.53,
                "ambient_occlusion": "off"},
}


class Look(StrictModel):
    """How the frames are finished: tone mapping and exposure in linear light, and the key light's shadows."""

    preset: Literal["plain", "studio", "outdoor"] = "plain"
    """The look the other fields start from: "plain" (no tone mapping, no shadows), "studio" (PBR Neutral,
    the soft shadows of a 3-degree light, baked ambient occlusion) or "outdoor" (ACES, the sharp shadows of the
    sun's 0.53 degrees); any field given explicitly overrides the preset's."""

    tone_mapping: Literal["none", "aces", "agx", "neutral"] = "none"
    """The curve from scene light to display light, applied once per frame in linear light after the samples
    are averaged: "none" clips at white, "aces" is three.js's ACESFilmicToneMapping, "agx" three.js's (and
    Blender's) AgX, "neutral" Khronos PBR Neutral (colours kept up to 0.76, highlights rolled off)."""

    exposure: Number = Field(0.0, ge=-16.0, le=16.0)
    """Exposure in EV stops: the linear light is multiplied by 2 ** exposure before the tone mapping."""

    shadows: bool = False
    """The key light of the default rig (or every directional and spot light a scene brings) casts soft
    shadows, fitted to the scene's bounds and fixed in the world. Any [look] rebalances the rig so the key
    light dominates and its shadow reads as one (key 3, fill 0.5, back 0.6, headlight 0.15, and 0.4 of [scene]
    ambient: the lights from the camera's side flatten a shape's form)."""

    shadow_softness: Number = Field(2.0, ge=0.0, le=45.0)
    """The shadow-casting lights' apparent size in degrees: a penumbra widens by 2 tan(softness / 2) per unit
    of distance between the occluder and the surface it shades (the sun is 0.53; 0 is a hard edge)."""

    ambient_occlusion: Literal["off", "baked", "screen"] = "off"
    """"baked": each vertex of the static meshes is darkened by the share of its hemisphere that other surfaces
    within ``ao_distance`` hide (48 fixed rays, found once per scene and kept in the user's cache), so creases
    and contacts darken identically in every frame. Point clouds and animated objects get none (see
    ``eye_dome`` for point clouds). "screen": each frame from its own depth map, nothing baked, for scans too
    large to bake (16 fixed directions a pixel, no noise; it sees only what is on screen, darkens all the light
    of a pixel, not only the ambient, and moves slightly with the camera: docs/look.md); not with the
    equirectangular and fisheye projections or a distorted lens."""

    ao_distance: Number | None = Field(None, gt=0.0)
    """How far (scene units) a surface still occludes; left out, 5 % of the diagonal of the scene's bounds."""

    ao_strength: Number = Field(1.0, ge=0.0, le=1.0)
    """How much of the occlusion darkens: a vertex's (or, "screen", a pixel's) colour is multiplied by
    1 - ao_strength * (blocked share)."""

    eye_dome: bool = False
    """Eye-dome lighting, the depth cue of point-cloud viewers (CloudCompare, PyVista, Potree): each pixel darkens
    by how much deeper it lies than the pixels ``eye_dome_radius`` around it, from the frame's own depth, so
    edges and steps of a cloud read. It shades the whole frame (meshes too); not with the equirectangular and
    fisheye projections (their frames are assembled from several views)."""

    eye_dome_strength: Number = Field(1.0, gt=0.0, le=100.0)
    """How dark an edge gets: a pixel behind 3 of its 8 neighbours by 5 % keeps 27 % of its light at 1, 52 % at
    0.5 (the factor is exp(-50 * strength * the mean log2 depth excess))."""

    eye_dome_radius: Number = Field(1.5, ge=0.5, le=32.0)
    """How far (output pixels) each pixel looks for nearer neighbours: the width of the dark rim along an edge."""

    environment: Literal["studio"] | Path | None = None
    """Light from all around: "studio" (a built-in soft-box studio, no file) or an equirectangular Radiance .hdr
    file (relative to the spec's folder; its top row is the scene's up). It lights the surfaces diffusely
    (irradiance from 9 spherical harmonics of the map, added to the lights') and is reflected by them as their
    glTF metallic and roughness say (the map prefiltered by roughness, split-sum)."""

    environment_intensity: Number = Field(1.0, ge=0.0, le=1000.0)
    """The environment's radiance is the map's (linear) times this."""

    environment_rotation: Number = Field(0.0, ge=-360.0, le=360.0)
    """Degrees the environment is turned about the scene's up (right-handed)."""

    background: Literal["scene", "environment"] = "scene"
    """What shows where nothing is hit: "scene" ([scene] background's colour) or "environment" (the
    environment seen in that direction, in linear light before the tone mapping; perspective and orthographic
    cameras only)."""

    @field_validator("environment", mode="before")
    @classmethod
    def _environment_file(cls, value: object, info: ValidationInfo) -> object:
        if value is None or value == "studio":
            return value
        path = resolve_path(value, info, "environment")
        if path.suffix.lower() != ".hdr":
            raise ValueError(f"expected \"studio\" or a Radiance .hdr file, got {path.name!r}")
        if not path.is_file():
            raise ValueError(f"environment file not found: {path} (relative paths start at the spec's folder)")
        return path

    @model_validator(mode="after")
    def _background_needs_environment(self) -> Look:
        if self.background == "environment" and self.environment is None:
            raise_problems([problem_at("background", 'shows the environment: give environment = "studio" or a '
                                                     '.hdr file, or leave background out')])
        return self

    @model_validator(mode="before")
    @classmethod
    def _from_preset(cls, data: object) -> object:
        if not isinstance(data, dict):
            return data
        preset = data.get("preset", "plain")
        if not isinstance(preset, str) or preset not in PRESETS:
            return data  # the preset field's own check reports it
        return {**PRESETS[preset], **data}

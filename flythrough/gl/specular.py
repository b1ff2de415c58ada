"""The environment's specular reflections in pyrender's mesh shader (``LOOK_SPECULAR``), and their textures.

The split sum (Karis 2013) as the glTF Sample Viewer evaluates it: the reflection R = reflect(-V, N) is turned
into the map's frame and looks up the environment prefiltered for the material's roughness (a mip chain of
:data:`LEVELS` equirectangular levels, level i for roughness i / (LEVELS - 1), read at roughness * (LEVELS - 1);
made by :mod:`flythrough.scene.reflections`), times the environment BRDF's F0 * A + B from a table over
(N . V, roughness), with Fdez-Aguera's (2019) multiple-scattering term so that a rough white metal keeps all the
light (a white furnace stays at L). Then as glTF's BRDF mixes them: the dielectric's diffuse light (the
spherical harmonics' irradiance times the base colour over pi) times (1 - F) plus its F = 0.04 reflection, and
the metal's base-coloured reflection, mixed by metallic. ``environment_intensity`` is in the map, its rotation
in ``look_frame``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Levels of the prefiltered chain (roughness 0, 0.2, ... 1).
LEVELS = 6


@dataclass(frozen=True, eq=False)
class SpecularLight:
    """levels : LEVELS (h >> i, w >> i, 3) float32, the prefiltered maps (rows from up to down, map frame);
    frame : (3, 3) the map's axes in world coordinates (columns); brdf : (n, n, 2) float32 (A, B) over
    (n . v: columns, roughness: rows) at cell centres."""

    levels: tuple[np.ndarray, ...]
    frame: np.ndarray
    brdf: np.ndarray


#: Before pyrender's main(): the uniforms and the function that evaluate the reflection.
DECLARATIONS = f"""#ifdef LOOK_SPECULAR
uniform sampler2D look_specular_map;  // the environment prefiltered by roughness, one mip level each
uniform sampler2D look_brdf;          // the split sum's (A, B) over (n . v, roughness)
uniform mat4 look_frame;              // the map's axes in world coordinates (columns of its 3 x 3)

// F0 * A + B and the light it misses that a rough surface scatters more than once (Fdez-Aguera 2019)
vec3 look_fresnel(vec3 f0, vec2 ab, float nv, float roughness)
{{
    vec3 fr = max(vec3(1.0 - roughness), f0) - f0;
    vec3 single = (f0 + fr * pow(1.0 - nv, 5.0)) * ab.x + ab.y;
    float missed = 1.0 - (ab.x + ab.y);
    vec3 average = f0 + (1.0 - f0) / 21.0;
    return single + missed * single * average / (1.0 - average * missed);
}}

// the environment's light leaving a metallic-roughness surface: diffuse irradiance and prefiltered reflection
vec3 look_environment(vec3 n, vec3 v, vec3 irradiance, vec3 base, float metallic, float roughness)
{{
    float nv = clamp(dot(n, v), 1e-4, 1.0);
    vec3 r = (vec4(reflect(-v, n), 0.0) * look_frame).xyz;  // in the map's frame
    vec2 uv = vec2(atan(r.y, r.x) / (2.0 * PI) + 0.5, acos(clamp(r.z, -1.0, 1.0)) / PI);
    vec3 reflected = textureLod(look_specular_map, uv, roughness * {LEVELS - 1:.1f}).rgb;
    vec2 ab = texture(look_brdf, vec2(nv, roughness)).rg;
    vec3 dielectric = mix(irradiance * base / PI, reflected, look_fresnel(vec3(0.04), ab, nv, roughness));
    return mix(dielectric, reflected * look_fresnel(base, ab, nv, roughness), metallic);
}}
#endif
"""


class SpecularTextures:
    """The GL textures of a :class:`SpecularLight` (made in the current context), bound to two texture units."""

    def __init__(self, light: SpecularLight) -> None:
        from OpenGL import GL

        self.frame = np.eye(4)  # a mat4: pyrender 0.1.45 uploads a (3, 3) with glUniformMatrix4fv (its bug)
        self.frame[:3, :3] = light.frame
        self.chain, self.table = (int(name) for name in GL.glGenTextures(2))
        GL.glBindTexture(GL.GL_TEXTURE_2D, self.chain)
        for level, image in enumerate(light.levels):
            rows, columns = image.shape[:2]
            GL.glTexImage2D(GL.GL_TEXTURE_2D, level, GL.GL_RGB16F, columns, rows, 0, GL.GL_RGB, GL.GL_FLOAT,
                            np.ascontiguousarray(image, dtype=np.float32))
        GL.glTexParameteri(GL.GL_TEXTURE_2D, GL.GL_TEXTURE_MAX_LEVEL, len(light.levels) - 1)
        GL.glTexParameteri(GL.GL_TEXTURE_2D, GL.GL_TEXTURE_MIN_FILTER, GL.GL_LINEAR_MIPMAP_LINEAR)
        _sampling(GL, wrap_s=GL.GL_REPEAT)  # the longitude wraps around, the poles do not
        GL.glBindTexture(GL.GL_TEXTURE_2D, self.table)
        rows, columns = light.brdf.shape[:2]
        GL.glTexImage2D(GL.GL_TEXTURE_2D, 0, GL.GL_RG16F, columns, rows, 0, GL.GL_RG, GL.GL_FLOAT,
                        np.ascontiguousarray(light.brdf, dtype=np.float32))
        GL.glTexParameteri(GL.GL_TEXTURE_2D, GL.GL_TEXTURE_MAX_LEVEL, 0)
        GL.glTexParameteri(GL.GL_TEXTURE_2D, GL.GL_TEXTURE_MIN_FILTER, GL.GL_LINEAR)
        _sampling(GL, wrap_s=GL.GL_CLAMP_TO_EDGE)
        GL.glBindTexture(GL.GL_TEXTURE_2D, 0)

    def bind(self, program: object, units: tuple[int, int]) -> None:
        """Bind the chain and the table to texture ``units`` and set ``program``'s uniforms."""
        from OpenGL import GL

        for unit, texture, name in zip(units, (self.chain, self.table), ("look_specular_map", "look_brdf"),
                                       strict=True):
            GL.glActiveTexture(GL.GL_TEXTURE0 + unit)
            GL.glBindTexture(GL.GL_TEXTURE_2D, texture)
            program.set_uniform(name, unit)
        program.set_uniform("look_frame", self.frame)

    def delete(self) -> None:
        from OpenGL import GL

        GL.glDeleteTextures([self.chain, self.table])


def _sampling(gl: object, *, wrap_s: int) -> None:
    gl.glTexParameteri(gl.GL_TEXTURE_2D, gl.GL_TEXTURE_MAG_FILTER, gl.GL_LINEAR)
    gl.glTexParameteri(gl.GL_TEXTURE_2D, gl.GL_TEXTURE_WRAP_S, wrap_s)
    gl.glTexParameteri(gl.GL_TEXTURE_2D, gl.GL_TEXTURE_WRAP_T, gl.GL_CLAMP_TO_EDGE)

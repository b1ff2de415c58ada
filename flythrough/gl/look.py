"""pyrender's mesh shader for the ``[look]``: linear (HDR) output, and soft shadows fixed in the world.

pyrender's ``mesh.frag`` is used as it ships, with three of its passages replaced when it is loaded (the text is
checked, so a pyrender whose shader differs fails loudly instead of rendering something else):

- the output: linear light, unclamped, with ``LINEAR_OUTPUT`` (the tone mapping then rolls off the highlights in
  the post pass, :mod:`flythrough.gl.post`) instead of pyrender's gamma 2.2 clamped to 1;
- ``shadow_calc``: instead of a 3x3 texel PCF (a hard edge that ignores the light's size) a percentage-closer
  soft shadow: the occluders' mean depth found over a Poisson disc, the penumbra widened in proportion to the
  distance from occluder to receiver by the light's apparent size (``look_spread``), then filtered over the
  same disc (8 + 8 depth fetches: 16 + 16 cost the frame 1.8x, these 1.5x, ``tests/benchmarks/bench_look.py``).
  The disc is fixed (not rotated per pixel), so the shadow does not crawl as the camera moves, and the depth
  bias grows with the filter radius and the surface's slope to the light, so lit surfaces stay free of acne;
- the directional lights' shadow test: only the first directional light casts one (the rig's key light; of a
  scene's own lights the first), computed once before the light loop (``look_casters`` 0 turns it off).
- the ambient term: with ``LOOK_ENVIRONMENT`` the environment's diffuse light is added to it, the irradiance
  E(n) = n^T M n of its 9 spherical-harmonic coefficients (Ramamoorthi and Hanrahan 2001; one (4, 4) matrix
  per colour, uniforms ``look_irradiance_r/g/b``, n the world normal) times the diffuse albedo over pi; with
  ``LOOK_SPECULAR`` too its reflections, and the two mixed as glTF's BRDF says (:mod:`flythrough.gl.specular`).

Directional lights see the scene through one orthographic box around the bounding sphere of the scene's static
geometry (:func:`directional_shadow_view`): fitted once, fixed in the world, so the shadow map does not shimmer
as the camera or an animated object moves. The map is drawn again only when a mesh moved
(:mod:`flythrough.gl.offscreen`): once a shot for a static scene.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from flythrough.errors import RenderError
from flythrough.gl.specular import DECLARATIONS

_ORIGINAL_OUTPUT = ("frag_color = clamp(vec4(pow(color.xyz, vec3(1.0/2.2)), color.a * base_color.a), 0.0, 1.0);")
_LINEAR_OUTPUT = f"""
#ifdef LINEAR_OUTPUT
    frag_color = vec4(max(color.xyz, vec3(0.0)), clamp(color.a * base_color.a, 0.0, 1.0));
#else
    {_ORIGINAL_OUTPUT}
#endif
"""
_DIRECTIONAL_SHADOW = ("float shadow = shadow_calc(\n            directional_lights[i].light_matrix,\n"
                       "            directional_lights[i].shadow_map,\n            nl\n        );")
# llvmpipe runs both sides of a branch under a mask (it does not jump over untaken code), so any shadow test in the
# light loop costs every light its price: the first directional light's shadow (the rig's key) is found once,
# before the loop, and the loop only reads it
_DIRECTIONAL_CASTERS = "float shadow = i == 0 ? look_key_shadow : 0.0;"
_LOOP_START = "    // Loop over lights\n    for (int i = 0; i < n_directional_lights; i++) {"
_KEY_SHADOW = """    // the key light's shadow, once (flythrough's look)
    float look_key_shadow = 0.0;
#ifdef DIRECTIONAL_LIGHT_SHADOWS
    if (n_directional_lights > 0 && look_casters > 0) {
        vec3 look_l = normalize(-1.0 * directional_lights[0].direction);
        look_key_shadow = shadow_calc(directional_lights[0].light_matrix, directional_lights[0].shadow_map,
                                      clamp(dot(n, look_l), 0.0, 1.0));
    }
#endif
"""
_AMBIENT = "    color.xyz += base_color.xyz * ambient_light;\n"
_ENVIRONMENT_LIGHT = _AMBIENT + """#ifdef LOOK_ENVIRONMENT
    vec4 look_n = vec4(n, 1.0);
    vec3 look_e = vec3(dot(look_n, look_irradiance_r * look_n), dot(look_n, look_irradiance_g * look_n),
                       dot(look_n, look_irradiance_b * look_n));
#ifdef LOOK_SPECULAR
    color.xyz += look_environment(n, normalize(cam_pos - frag_position), max(look_e, vec3(0.0)), base_color.rgb,
                                  metallic, roughness);
#else
    color.xyz += base_color.rgb * (1.0 - metallic) * max(look_e, vec3(0.0)) / PI;
#endif
#endif
"""
_SHADOW_START = "float shadow_calc(mat4 light_matrix, sampler2D shadow_map, float nl)"
_SHADOW_END = "///////////////////////////////////////////////////////////////////////////////\n// MAIN"
# 8 points of a Poisson disc of radius 1 (fixed: the same taps at every pixel and frame): of the 16-point disc
# the look used first, the 8 farthest apart (0.67 at least), their centroid within 0.02 of the centre.
_POISSON = (
    (0.94558609, -0.76890725), (-0.09418410, -0.92938870), (-0.81544232, -0.87912464), (-0.38277543, 0.27676845),
    (0.97484398, 0.75648379), (-0.81409955, 0.91437590), (0.19984126, 0.78641367), (0.14383161, -0.14100790),
)
_SOFT_SHADOW_TEMPLATE = """uniform float look_spread;  // filter radius, shadow-map uv per unit of light depth
uniform int look_casters;   // the first look_casters directional lights cast shadows, the others none
#ifdef LOOK_ENVIRONMENT
uniform mat4 look_irradiance_r;  // the environment's irradiance, one quadratic form per colour
uniform mat4 look_irradiance_g;
uniform mat4 look_irradiance_b;
#endif
const int LOOK_TAPS = 8;
const vec2 LOOK_DISC[8] = vec2[](@POINTS@);

float shadow_calc(mat4 light_matrix, sampler2D shadow_map, float nl)
{
    vec4 proj_coords = light_matrix * vec4(frag_position.xyz, 1.0);
    vec3 c = proj_coords.xyz / proj_coords.w * 0.5 + 0.5;
    if (c.z > 1.0 || any(lessThan(c.xy, vec2(0.0))) || any(greaterThan(c.xy, vec2(1.0)))) {
        return 0.0;
    }
    vec2 size = vec2(textureSize(shadow_map, 0));
    float texel = 1.0 / size.x;
    float slope = sqrt(max(1.0 - nl * nl, 0.0)) / max(nl, 0.1);
    // blocker search over the widest penumbra a receiver this deep can have
    float search = max(c.z * look_spread, 2.0 * texel);
    float blockers = 0.0;
    float count = 0.0;
    for (int i = 0; i < LOOK_TAPS; i++) {
        float depth = texture(shadow_map, c.xy + LOOK_DISC[i] * search).r;
        if (depth < c.z - (1.5 * texel + search) * slope - 1.5 * texel) {
            blockers += depth;
            count += 1.0;
        }
    }
    // both loops run at every pixel (llvmpipe runs the untaken side of a branch too, and a loop whose length
    // varies costs more than one it unrolls): no blocker found makes the result 0 instead
    float radius = max((c.z - blockers / max(count, 1.0)) * look_spread, 1.5 * texel);
    float compare = c.z - (1.5 * texel + radius) * slope - 1.5 * texel;
    float shadow = 0.0;
    for (int i = 0; i < LOOK_TAPS; i++) {
        shadow += texture2DCompare(shadow_map, c.xy + LOOK_DISC[i] * radius, compare);
    }
    return count == 0.0 ? 0.0 : shadow / float(LOOK_TAPS);
}

"""
_SOFT_SHADOW = _SOFT_SHADOW_TEMPLATE.replace("@POINTS@", ", ".join(f"vec2({x:.8f}, {y:.8f})" for x, y in _POISSON))


def look_fragment_shader(text: str) -> str:
    """pyrender's mesh.frag ``text`` with the look's output and shadow passages (see the module)."""
    start, end = text.find(_SHADOW_START), text.find(_SHADOW_END)
    if (text.count(_ORIGINAL_OUTPUT) != 1 or text.count(_DIRECTIONAL_SHADOW) != 1 or text.count(_LOOP_START) != 1
            or text.count(_AMBIENT) != 1 or start < 0 or end < start):
        raise RenderError("this pyrender's mesh.frag is not the one flythrough's [look] was written for "
                          "(pyrender 0.1.45); render without [look], or install pyrender 0.1.45")
    text = text[:start] + _SOFT_SHADOW + DECLARATIONS + text[end:]
    text = text.replace(_ORIGINAL_OUTPUT, _LINEAR_OUTPUT).replace(_DIRECTIONAL_SHADOW, _DIRECTIONAL_CASTERS)
    text = text.replace(_AMBIENT, _ENVIRONMENT_LIGHT)
    return text.replace(_LOOP_START, _KEY_SHADOW + _LOOP_START)


def look_program_cache(pyrender: object, *, linear: bool, environment: bool = False,
                       specular: bool = False) -> object:
    """A pyrender shader cache whose mesh.frag is :func:`look_fragment_shader`'s (the other shaders as they are);
    ``linear``: its programs write linear light (``LINEAR_OUTPUT``); ``environment``: they add its diffuse
    light (``LOOK_ENVIRONMENT``); ``specular``: and its reflections (``LOOK_SPECULAR``)."""
    base = pyrender.shader_program

    class _Program(base.ShaderProgram):
        def _load(self, shader_filename: str) -> str:
            if Path(shader_filename).name != "mesh.frag":
                return super()._load(shader_filename)
            # patched before the defines are applied: pyrender substitutes them in the text it read, which would
            # miss the patch's own; as GLSL #defines the compiler's preprocessor applies them to all of it
            version, _, body = Path(shader_filename).read_text().partition("\n")
            defines = "".join(f"#define {name} {value}\n" for name, value in self.defines.items())
            return f"{version}\n{defines}{look_fragment_shader(body)}"

    class _Cache(base.ShaderProgramCache):
        def get_program(self, vertex_shader: str, fragment_shader: str, geometry_shader: str | None = None,
                        defines: dict | None = None) -> object:
            original = base.ShaderProgram
            base.ShaderProgram = _Program  # the cache builds its programs by this module-level name
            try:
                own = {**(defines or {}), **({"LINEAR_OUTPUT": 1} if linear else {}),
                       **({"LOOK_ENVIRONMENT": 1} if environment else {}),
                       **({"LOOK_SPECULAR": 1} if specular else {})}
                return super().get_program(vertex_shader, fragment_shader, geometry_shader, own)
            finally:
                base.ShaderProgram = original

    return _Cache()


def directional_shadow_view(pose: np.ndarray, centre: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """(view, projection) (4, 4) of a directional light (light-to-world ``pose``, shining along its -Z) whose
    orthographic box holds the sphere (``centre``, ``radius``): depth 0 at the sphere's lit side, 1 at its far
    side, so shadow-map uv and depth both span 2 * radius."""
    radius = max(float(radius), 1e-6)
    light = np.array(pose, dtype=np.float64)
    light[:3, 3] = np.asarray(centre, dtype=np.float64) + light[:3, 2] * 1.01 * radius
    near, far = 0.01 * radius, 2.02 * radius
    projection = np.eye(4)
    projection[0, 0] = projection[1, 1] = 1.0 / radius
    projection[2, 2] = -2.0 / (far - near)
    projection[2, 3] = -(far + near) / (far - near)
    return np.linalg.inv(light), projection


def penumbra_spread(softness: float) -> float:
    """The filter radius in shadow-map uv per unit of light depth between occluder and receiver, for a light of
    ``softness`` degrees apparent diameter: its penumbra is that distance times 2 tan(softness / 2) wide, the
    filter's ramp twice its radius, and uv and depth span the same length (:func:`directional_shadow_view`)."""
    return math.tan(math.radians(softness) / 2)

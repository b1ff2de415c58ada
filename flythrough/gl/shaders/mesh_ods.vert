#version 330 core
// Omni-directional stereo (flythrough): pyrender's mesh.vert (MIT License, Copyright (c) 2019 Matthew Matl) with
// each vertex moved as seen from its eye. An ODS eye sits on the circle of radius |ods_radius| about ods_centre
// (horizontal to ods_up), where the ray to the vertex touches the circle (to its right for ods_radius > 0): viewing
// p from centre + e is viewing p - e from the centre, so each eye's cube faces are rendered from the centre with
// the geometry displaced. The radius fades to 0 between 60 and 75 degrees of elevation (Blender's pole merge), so
// the poles, where every direction's eye would differ, stay whole.

// Vertex Attributes
layout(location = 0) in vec3 position;
#ifdef NORMAL_LOC
layout(location = NORMAL_LOC) in vec3 normal;
#endif
#ifdef TANGENT_LOC
layout(location = TANGENT_LOC) in vec4 tangent;
#endif
#ifdef TEXCOORD_0_LOC
layout(location = TEXCOORD_0_LOC) in vec2 texcoord_0;
#endif
#ifdef TEXCOORD_1_LOC
layout(location = TEXCOORD_1_LOC) in vec2 texcoord_1;
#endif
#ifdef COLOR_0_LOC
layout(location = COLOR_0_LOC) in vec4 color_0;
#endif
#ifdef JOINTS_0_LOC
layout(location = JOINTS_0_LOC) in vec4 joints_0;
#endif
#ifdef WEIGHTS_0_LOC
layout(location = WEIGHTS_0_LOC) in vec4 weights_0;
#endif
layout(location = INST_M_LOC) in mat4 inst_m;

// Uniforms
uniform vec3 ods_centre;
uniform vec3 ods_up;
uniform float ods_radius;
uniform mat4 M;
uniform mat4 V;
uniform mat4 P;

// Outputs
out vec3 frag_position;
#ifdef NORMAL_LOC
out vec3 frag_normal;
#endif
#ifdef HAS_NORMAL_TEX
#ifdef TANGENT_LOC
#ifdef NORMAL_LOC
out mat3 tbn;
#endif
#endif
#endif
#ifdef TEXCOORD_0_LOC
out vec2 uv_0;
#endif
#ifdef TEXCOORD_1_LOC
out vec2 uv_1;
#endif
#ifdef COLOR_0_LOC
out vec4 color_multiplier;
#endif


vec3 ods_eye(vec3 p)
{
    vec3 d = p - ods_centre;
    float along = dot(d, ods_up);
    vec3 h = d - along * ods_up;
    float reach = length(h);
    float dist = length(d);
    if (dist <= 0.0 || reach <= abs(ods_radius)) {
        return vec3(0.0);
    }
    float elevation = degrees(asin(clamp(abs(along) / dist, 0.0, 1.0)));
    float r = ods_radius * (1.0 - smoothstep(60.0, 75.0, elevation));
    vec3 ahead = h / reach;
    return (r * r / reach) * ahead + r * sqrt(max(1.0 - r * r / (reach * reach), 0.0)) * cross(ahead, ods_up);
}

void main()
{
    frag_position = vec3(M * inst_m * vec4(position, 1.0));
    gl_Position = P * V * vec4(frag_position - ods_eye(frag_position), 1.0);

    mat4 N = transpose(inverse(M * inst_m));

#ifdef NORMAL_LOC
    frag_normal = normalize(vec3(N * vec4(normal, 0.0)));
#endif

#ifdef HAS_NORMAL_TEX
#ifdef TANGENT_LOC
#ifdef NORMAL_LOC
    vec3 normal_w = normalize(vec3(N * vec4(normal, 0.0)));
    vec3 tangent_w = normalize(vec3(N * vec4(tangent.xyz, 0.0)));
    vec3 bitangent_w = cross(normal_w, tangent_w) * tangent.w;
    tbn = mat3(tangent_w, bitangent_w, normal_w);
#endif
#endif
#endif
#ifdef TEXCOORD_0_LOC
    uv_0 = texcoord_0;
#endif
#ifdef TEXCOORD_1_LOC
    uv_1 = texcoord_1;
#endif
#ifdef COLOR_0_LOC
    color_multiplier = color_0;
#endif
}

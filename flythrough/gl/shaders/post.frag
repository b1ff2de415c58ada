// flythrough's post pass (flythrough/gl/post.py): one full-screen triangle over a rendered view (or the sum of a
// frame's sample views) -> the frame's sRGB bytes. Switched by #defines prepended to this text:
//   SRGB_INPUT   the view is pyrender's 8-bit sRGB output (only the eye-dome changes it, in linear light)
//   EYE_DOME     darken by the depth map (Boucheny's eye-dome lighting, the rule of the module's docstring);
//                ORTHOGRAPHIC its window depth is linear in the distance
//   SSAO         darken by screen-space ambient occlusion from the depth map (the rule of post.py's docstring)
//   ADD          write the eye-domed linear light as it is (added to a float sum by blending), no tone curve
//   ENVIRONMENT  the environment map behind the view along each pixel's ray, in linear light
//   ALPHA        keep the coverage as alpha (colour un-premultiplied) instead of compositing the background
//   TONE         0 none, 1 ACES (three.js), 2 AgX (three.js / Blender), 3 Khronos PBR Neutral
// Matrices are GLSL mat3(columns): the published shaders' own layout.

uniform sampler2D colour_map;   // linear light premultiplied by coverage (or sRGB with SRGB_INPUT)
uniform float colour_scale;     // 1 / K: the sum's mean
uniform float exposure_scale;   // 2 ** exposure
uniform vec3 background;        // linear light behind partly covered pixels (not with ENVIRONMENT)
#if defined(EYE_DOME) || defined(SSAO)
uniform sampler2D depth_map;    // window depth of the view
#endif
#ifdef SSAO
uniform mat4 projection;        // view space -> clip space of the camera that drew the view
uniform mat4 unprojection;      // its inverse
uniform float ao_radius;        // ao_distance, view (scene) units
uniform float ao_strength;
#endif
#ifdef EYE_DOME
uniform vec2 clip_planes;       // near, far
uniform ivec2 dome_offsets[8];  // the 8 neighbours, GL pixel offsets
uniform float dome_scale;       // -SCALE * strength / 8
#endif
#ifdef ENVIRONMENT
uniform sampler2D environment_map;  // equirectangular, padded: a row above and below, a wrapped column each side
uniform mat3 environment_from_world;
uniform vec3 ray_centre;            // the ray through NDC (0, 0) and its steps per unit NDC x and -y
uniform vec3 ray_across;
uniform vec3 ray_down;
#endif

out vec4 frag_color;

const float PI = 3.14159265358979;

vec3 srgb_decode(vec3 c) {
    return mix(c / 12.92, pow((c + 0.055) / 1.055, vec3(2.4)), greaterThan(c, vec3(0.04045)));
}

// display linear light -> the nearest sRGB level, as a unorm value the 8-bit target stores exactly
vec3 srgb_bytes(vec3 l) {
    l = clamp(l, 0.0, 1.0);
    vec3 c = mix(12.92 * l, 1.055 * pow(l, vec3(1.0 / 2.4)) - 0.055, greaterThan(l, vec3(0.0031308)));
    return floor(c * 255.0 + 0.5) / 255.0;
}

#ifdef EYE_DOME
// a quantity inversely proportional to the distance along the view axis of window depth z (0: nothing there):
// the ratio of two pixels' depths is the inverse ratio of theirs, so the 8 log2 excesses are one log2 of a product
float inverse_depth(ivec2 p, uvec2 size) {
    float z = texelFetch(depth_map, clamp(p, ivec2(0), ivec2(size) - 1), 0).r;
    float near = clip_planes.x, far = clip_planes.y;
#ifdef ORTHOGRAPHIC
    float w = 1.0 / (near + z * (far - near));
#else
    float w = far + near - (2.0 * z - 1.0) * (far - near);  // 2 near far / depth
#endif
    bool inside = all(lessThan(uvec2(p), size));  // a negative coordinate is a large unsigned one
    return inside && z < 1.0 ? w : 0.0;  // branch-free: llvmpipe runs both sides of a branch anyway
}

float dome_factor(ivec2 p) {
    uvec2 size = uvec2(textureSize(depth_map, 0));
    float w = inverse_depth(p, size);
    float per = 1.0 / w;
    float product = 1.0;  // of depth / neighbour's depth, where the neighbour is nearer (a background one never is)
    for (int i = 0; i < 8; i++) {
        product *= max(inverse_depth(p + dome_offsets[i], size) * per, 1.0);
    }
    return w > 0.0 ? exp(dome_scale * log2(product)) : 1.0;
}
#endif

#ifdef SSAO
const int AO_RAYS = 16;
const int AO_STEPS = 6;

// the view-space point at NDC xy whose window depth is z
vec3 view_point(vec2 ndc, float z) {
    vec4 v = unprojection * vec4(ndc, 2.0 * z - 1.0, 1.0);
    return v.xyz / v.w;
}

// the view-space point seen at pixel p whose window depth is z
vec3 view_position(ivec2 p, float z, vec2 size) {
    return view_point((vec2(p) + 0.5) / size * 2.0 - 1.0, z);
}

float window_depth(ivec2 p, ivec2 size) {
    return texelFetch(depth_map, clamp(p, ivec2(0), size - 1), 0).r;
}

// the step to a neighbour's point on the side whose depth differs less (a crease or a silhouette is on the other)
vec3 tangent_step(ivec2 p, ivec2 axis, vec3 here, ivec2 size) {
    vec3 ahead = view_position(p + axis, window_depth(p + axis, size), vec2(size)) - here;
    vec3 behind = here - view_position(p - axis, window_depth(p - axis, size), vec2(size));
    return abs(ahead.z) < abs(behind.z) ? ahead : behind;
}

vec2 screen_ndc(vec3 q) {
    vec4 clip = projection * vec4(q, 1.0);
    return clip.xy / clip.w;
}

// how far (view depth) the view-space point q lies behind the surface the depth map shows in its direction
// (negative: in front; -1 where nothing is there). Off the screen the border's depth goes on (clamped): unknown
// there, and a ray stopped at the border would make a step in the factor
float seen_gap(vec3 q, ivec2 size) {
    ivec2 at = clamp(ivec2(floor((screen_ndc(q) * 0.5 + 0.5) * vec2(size))), ivec2(0), size - 1);
    float z = texelFetch(depth_map, at, 0).r;
    return z < 1.0 ? view_position(at, z, vec2(size)).z - q.z : -1.0;
}

// 1 - strength * the cosine-weighted mean, over AO_RAYS fixed directions of the hemisphere about the normal, of
// the ray's occlusion: where it first meets a surface of the depth map at t (it passes behind it between two
// steps and the point found between them lies on it, within radius / 4: not behind a nearer silhouette), 1 up
// to radius / 2 fading linearly to 0 at 1.5 radius (on average the baked occlusion's sharp reach, no steps)
float ao_factor(ivec2 p) {
    ivec2 size = textureSize(depth_map, 0);
    float z = texelFetch(depth_map, p, 0).r;
    if (z >= 1.0) {
        return 1.0;
    }
    vec3 here = view_position(p, z, vec2(size));
    vec3 normal = normalize(cross(tangent_step(p, ivec2(1, 0), here, size), tangent_step(p, ivec2(0, 1), here, size)));
#ifdef ORTHOGRAPHIC
    vec3 towards = vec3(0.0, 0.0, -1.0);
#else
    vec3 towards = here;
#endif
    normal = dot(normal, towards) > 0.0 ? -normal : normal;
    // Duff et al.'s orthonormal basis: continuous for every normal but (0, 0, -1), which faces away from the camera
    float a = -1.0 / max(1.0 + normal.z, 1e-4);
    float b = normal.x * normal.y * a;
    vec3 across = vec3(1.0 + normal.x * normal.x * a, b, -normal.x);
    vec3 up = vec3(b, 1.0 + normal.y * normal.y * a, -normal.y);
    float slack = 0.005 * ao_radius;  // depth-map noise and the facets of curved surfaces are not occluders
    float occluded = 0.0;
    for (int i = 0; i < AO_RAYS; i++) {
        // cosine-weighted (Malley): a golden-angle spiral of points uniform on the unit disc, lifted
        float r = sqrt((float(i) + 0.5) / float(AO_RAYS));
        float phi = float(i) * 2.39996323;
        vec3 ray = (across * cos(phi) + up * sin(phi)) * r + normal * sqrt(1.0 - r * r);
        float last_t = 0.0, last_gap = -1.0;
        for (int j = 1; j <= AO_STEPS; j++) {
            float t = 1.5 * ao_radius * float(j * j) / float(AO_STEPS * AO_STEPS);  // finer near: contacts
            vec3 q = here + ray * t;
            float gap = seen_gap(q, size) - slack;  // > 0: q is behind the surface seen there
            if (gap > 0.0) {
                // where the gap crosses zero: halved 4 times between the steps (a surface seen at a grazing
                // angle makes it far from linear), then linearly; a surface is there (the ray meets it) unless
                // the ray only passed behind a nearer silhouette
                float lo = last_t, hi = t, before = j == 1 ? -t : last_gap, after = gap;
                for (int k = 0; k < 4; k++) {
                    float mid = 0.5 * (lo + hi);
                    float g = seen_gap(here + ray * mid, size) - slack;
                    lo = g > 0.0 ? lo : mid;
                    before = g > 0.0 ? before : g;
                    hi = g > 0.0 ? mid : hi;
                    after = g > 0.0 ? g : after;
                }
                float hit = lo + (hi - lo) * (-before / (after - before));
                if (true) {
                    occluded += clamp(1.5 - hit / ao_radius, 0.0, 1.0);
                    break;
                }
            }
            last_t = t;
            last_gap = min(gap, 0.0);
        }
    }
    return 1.0 - ao_strength * occluded / float(AO_RAYS);
}
#endif

vec3 tone(vec3 rgb) {
    rgb = max(rgb, vec3(0.0)) * exposure_scale;
#if TONE == 1
    const mat3 aces_in = mat3(vec3(0.59719, 0.07600, 0.02840), vec3(0.35458, 0.90834, 0.13383),
                              vec3(0.04823, 0.01566, 0.83777));
    const mat3 aces_out = mat3(vec3(1.60475, -0.10208, -0.00327), vec3(-0.53108, 1.10813, -0.07276),
                               vec3(-0.07367, -0.00605, 1.07602));
    vec3 v = aces_in * (rgb / 0.6);
    v = (v * (v + 0.0245786) - 0.000090537) / (v * (0.983729 * v + 0.4329510) + 0.238081);
    rgb = aces_out * v;
#elif TONE == 2
    const mat3 rec2020_to_srgb = mat3(vec3(1.6605, -0.1246, -0.0182), vec3(-0.5876, 1.1329, -0.1006),
                                      vec3(-0.0728, -0.0083, 1.1187));
    const mat3 inset = mat3(vec3(0.856627153315983, 0.137318972929847, 0.11189821299995),
                            vec3(0.0951212405381588, 0.761241990602591, 0.0767994186031903),
                            vec3(0.0482516061458583, 0.101439036467562, 0.811302368396859));
    // the inverses of rec2020_to_srgb and of Filament's AgXOutsetMatrixInv (three.js's AgXOutsetMatrix)
    const mat3 srgb_to_rec2020 = mat3(vec3(0.6274094405, 0.0691248390, 0.0164233580),
                                      vec3(0.3292602522, 0.9195486138, 0.0880478476),
                                      vec3(0.0432718936, 0.0113207668, 0.8956167137));
    const mat3 outset = mat3(vec3(1.1271005818144368, -0.1413297634984383, -0.14132976349843826),
                             vec3(-0.11060664309660323, 1.157823702216272, -0.11060664309660294),
                             vec3(-0.016493938717834573, -0.016493938717834257, 1.2519364065950405));
    const float min_ev = -12.47393, max_ev = 4.026069;
    vec3 v = max(srgb_to_rec2020 * rgb, vec3(0.0));
    v = log2(max(inset * v, vec3(1e-10)));
    vec3 x = clamp((v - min_ev) / (max_ev - min_ev), 0.0, 1.0);
    vec3 x2 = x * x;
    vec3 x4 = x2 * x2;
    v = 15.5 * x4 * x2 - 40.14 * x4 * x + 31.96 * x4 - 6.868 * x2 * x + 0.4298 * x2 + 0.1191 * x - 0.00232;
    v = pow(max(outset * v, vec3(0.0)), vec3(2.2));
    rgb = rec2020_to_srgb * v;
#elif TONE == 3
    const float start = 0.8 - 0.04, desaturation = 0.15;
    float x = min(rgb.r, min(rgb.g, rgb.b));
    vec3 colour = rgb - (x < 0.08 ? x - 6.25 * x * x : 0.04);
    float peak = max(colour.r, max(colour.g, colour.b));
    if (peak >= start) {
        float d = 1.0 - start;
        float new_peak = 1.0 - d * d / (peak + d - start);
        colour *= new_peak / peak;
        float g = 1.0 - 1.0 / (desaturation * (peak - new_peak) + 1.0);
        colour = mix(colour, vec3(new_peak), g);
    }
    rgb = colour;
#endif
    return clamp(rgb, 0.0, 1.0);
}

#ifdef ENVIRONMENT
vec3 environment(vec2 frag) {
    vec2 size = vec2(textureSize(environment_map, 0)) - 2.0;  // the map's own pixels
    vec2 ndc = vec2(frag.x * 2.0 / float(textureSize(colour_map, 0).x) - 1.0,
                    1.0 - frag.y * 2.0 / float(textureSize(colour_map, 0).y));
    vec3 local = environment_from_world * (ray_centre + ndc.x * ray_across + ndc.y * ray_down);
    // padded pixel coordinates as OpenCV's remap takes them (centres at integers), then texture coordinates
    vec2 at = vec2(atan(local.y, local.x) * size.x / (2.0 * PI) + size.x / 2.0 + 0.5,
                   atan(length(local.xy), local.z) * size.y / PI + 0.5);
    return texture(environment_map, (at + 0.5) / (size + 2.0)).rgb;
}
#endif

void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    vec4 c = texelFetch(colour_map, p, 0) * colour_scale;
#ifdef SRGB_INPUT
    float factor = 1.0;
  #ifdef EYE_DOME
    factor *= dome_factor(p);
  #endif
  #ifdef SSAO
    factor *= ao_factor(p);
  #endif
  #if defined(EYE_DOME) || defined(SSAO)
    if (factor < 1.0) {  // only these pixels change: flat areas keep their bytes exactly
        c.rgb = srgb_bytes(srgb_decode(c.rgb) * factor);
    }
  #endif
    frag_color = c;
#else
  #ifdef EYE_DOME
    c.rgb *= dome_factor(p);
  #endif
  #ifdef SSAO
    c.rgb *= ao_factor(p);
  #endif
  #if defined(ADD)
    frag_color = c;
  #elif defined(ENVIRONMENT)
    frag_color = vec4(srgb_bytes(tone(c.rgb + environment(gl_FragCoord.xy) * (1.0 - c.a))), 1.0);
  #else
    vec3 colour = tone(c.rgb / max(c.a, 1e-6));
    #ifdef ALPHA
    frag_color = vec4(srgb_bytes(colour), roundEven(clamp(c.a, 0.0, 1.0) * 255.0) / 255.0);
    #else
    frag_color = vec4(srgb_bytes(colour * c.a + background * (1.0 - c.a)), 1.0);
    #endif
  #endif
#endif
}

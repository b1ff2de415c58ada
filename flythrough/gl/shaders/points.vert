#version 330 core
// Point clouds (flythrough): each point a round sprite of its own colour, unlit.
// Positions arrive relative to the cloud's own origin and MV is multiplied on the CPU in float64, so
// georeferenced scans (coordinates in the millions) keep their precision.
layout(location = 0) in vec3 position;
layout(location = COLOR_0_LOC) in vec4 color_0;
layout(location = INST_M_LOC) in mat4 inst_m;

uniform mat4 MV;
uniform mat4 P;
uniform float point_pixels;    // diameter in framebuffer pixels (used when point_world <= 0)
uniform float point_world;     // diameter in scene units
uniform float viewport_height; // framebuffer pixels

out vec4 colour;

void main()
{
    gl_Position = P * MV * inst_m * vec4(position, 1.0);
    float size = point_pixels;
    if (point_world > 0.0) {
        // projected diameter: P[1][1] maps half the view height to 1 at depth w
        size = point_world * P[1][1] * 0.5 * viewport_height / max(gl_Position.w, 1e-12);
    }
    gl_PointSize = max(size, 1.0);
    colour = color_0;
}

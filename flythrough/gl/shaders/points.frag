#version 330 core
// The file's colour as it is (sRGB in, sRGB out: no lighting, no conversion), inside the sprite's disc.
in vec4 colour;
out vec4 frag_color;

void main()
{
    vec2 offset = 2.0 * gl_PointCoord - 1.0;
    if (dot(offset, offset) > 1.0) {
        discard;
    }
    frag_color = colour;
}

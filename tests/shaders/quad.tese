#version 450
// Test: bilinear patch, coloured by the tessellation coordinate.
layout(quads, equal_spacing, ccw) in;
layout(location = 0) in vec2 tpos[];
layout(location = 0) out vec2 uv;
void main() {
    vec2 a = mix(tpos[0], tpos[1], gl_TessCoord.x);
    vec2 b = mix(tpos[3], tpos[2], gl_TessCoord.x);
    gl_Position = vec4(mix(a, b, gl_TessCoord.y), 0.5, 1.0);
    uv = gl_TessCoord.xy;
}

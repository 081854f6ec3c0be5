#version 450
// The untessellated baseline: the 1 m level as flat triangles, shaded by clouds.frag.
#extension GL_GOOGLE_include_directive : require
#include "frame.glsl"
#include "sea_shade.glsl"

layout(location = 0) in vec2 corner;
layout(location = 0) out vec3 e_top;
layout(location = 1) out vec3 e_under;

void main() {
    vec3 p = vec3(corner.x + frame.plane_origin.x, frame.plane_height, corner.y + frame.plane_origin.y);
    sea_colors(p, vec3(0.0, 1.0, 0.0), 1.0, e_top, e_under);
    gl_Position = frame.view_proj * vec4(p, 1.0);
}

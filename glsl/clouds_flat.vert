#version 450
// The untessellated baseline: the same plane as flat triangles, shaded by clouds.frag.
#extension GL_GOOGLE_include_directive : require
#include "frame.glsl"

layout(location = 0) in vec2 corner;
layout(location = 0) out vec3 e_world;
layout(location = 1) out vec3 e_normal;
layout(location = 2) out float e_occlusion;

void main() {
    e_world = vec3(corner.x + frame.plane_origin.x, frame.plane_height, corner.y + frame.plane_origin.y);
    e_normal = vec3(0.0, 1.0, 0.0);
    e_occlusion = 1.0;
    gl_Position = frame.view_proj * vec4(e_world, 1.0);
}

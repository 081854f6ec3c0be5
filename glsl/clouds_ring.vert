#version 450
// The rings of the sea beyond the 1 m level: one lattice (in a ring's own cells) drawn for every
// level, the level being the instance index; a grid point is moved to the level's origin and
// cell size, morphed and displaced by the functions every other part of the sea uses (sea.glsl).
#extension GL_GOOGLE_include_directive : require
#include "frame.glsl"
#include "sea_shade.glsl"

layout(location = 0) in vec2 lattice;
layout(location = 0) out vec3 e_top;
layout(location = 1) out vec3 e_under;

void main() {
    vec4 level = frame.rings[gl_InstanceIndex];
    vec3 normal;
    float occlusion;
    vec3 p = sea_vertex(level.xy + lattice * level.z, level.z, level.w, normal, occlusion);
    sea_colors(p, normal, occlusion, e_top, e_under);
    gl_Position = frame.view_proj * vec4(p, 1.0);
}

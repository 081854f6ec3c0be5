#version 450
// The rings of the sea beyond the 1 m level: one lattice (in a ring's own cells) drawn for every
// level, the level being the instance index; a grid point is moved to the level's origin and
// cell size, morphed and displaced by the functions every other part of the sea uses (sea.glsl).
#extension GL_GOOGLE_include_directive : require
#include "frame.glsl"
#include "sea_shade.glsl"

layout(location = 0) in vec2 lattice;
layout(location = 0) out vec2 e_plane;
layout(location = 1) out vec2 e_bend;
layout(location = 2) out float e_occlusion;
layout(location = 3) out vec2 e_fog;
layout(location = 4) out vec3 e_first;
layout(location = 5) out float e_pixel;

void main() {
    vec4 level = frame.rings[gl_InstanceIndex];
    vec3 p = sea_vertex(level.xy + lattice * level.z, level.z, level.w, float(gl_InstanceIndex), e_plane, e_bend, e_occlusion,
                        e_first, e_pixel);
    e_fog = sea_fog(p);
    gl_Position = frame.view_proj * vec4(p, 1.0);
}

#version 450
// The untessellated baseline: the 1 m level as flat triangles, shaded by clouds.frag.
#extension GL_GOOGLE_include_directive : require
#include "frame.glsl"
#include "sea_shade.glsl"

layout(location = 0) in vec2 corner;
layout(location = 0) out vec2 e_plane;
layout(location = 1) out vec2 e_bend;
layout(location = 2) out float e_occlusion;
layout(location = 3) out vec2 e_fog;
layout(location = 4) out vec3 e_first;
layout(location = 5) out float e_pixel;

void main() {
    vec3 p = vec3(corner.x + frame.plane_origin.x, frame.plane_height, corner.y + frame.plane_origin.y);
    e_plane = p.xz;
    e_bend = vec2(0.0);
    e_occlusion = 1.0;
    e_first = vec3(0.0, 0.0, 1.0);
    e_pixel = 0.0;
    e_fog = sea_fog(p);
    gl_Position = frame.view_proj * vec4(p, 1.0);
}

#version 450
// Cloud plane tessellation evaluation: the point on the unit patch, displaced (displace.glsl).
#extension GL_GOOGLE_include_directive : require
#include "frame.glsl"
#include "displace.glsl"

layout(quads, fractional_odd_spacing, ccw) in;
layout(location = 0) in vec3 c_world[];
layout(location = 0) out vec3 e_world;
layout(location = 1) out vec3 e_normal;
layout(location = 2) out float e_occlusion;

void main() {
    // the patch is the unit square at its min corner (integer metres): exact on shared edges
    vec3 p = c_world[0] + vec3(gl_TessCoord.x, 0.0, gl_TessCoord.y);
    vec3 normal;
    float occlusion;
    displace(p, normal, occlusion);
    e_world = p;
    e_normal = normal;
    e_occlusion = occlusion;
    gl_Position = frame.view_proj * vec4(p, 1.0);
}

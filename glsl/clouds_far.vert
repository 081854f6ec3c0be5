#version 450
// Far cloud-plane patches, where every edge would get tessellation level 1: the same two
// triangles the tessellator would make, displaced by the same function (displace.glsl), without
// llvmpipe's per-patch tessellation cost. The CPU picks these patches with a margin, so the
// tessellated neighbours give the shared edges level 1 too and no crack opens.
#extension GL_GOOGLE_include_directive : require
#include "frame.glsl"
#include "displace.glsl"

layout(location = 0) in vec2 corner;
layout(location = 0) out vec3 e_world;
layout(location = 1) out vec3 e_normal;
layout(location = 2) out float e_occlusion;

void main() {
    vec3 p = vec3(corner.x + frame.plane_origin.x, frame.plane_height, corner.y + frame.plane_origin.y);
    vec3 normal;
    float occlusion;
    displace(p, normal, occlusion);
    e_world = p;
    e_normal = normal;
    e_occlusion = occlusion;
    gl_Position = frame.view_proj * vec4(p, 1.0);
}

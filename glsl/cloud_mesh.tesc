#version 450
// Cloud meshes' tessellation control: each edge's level from its projected length over
// clouds.edge_px (glsl/include/mesh.glsl: symmetric in its ends, so the triangles either side
// of an edge agree and no crack opens); a triangle outside the frustum, grown by how far the
// displacement can move it, gets level 0 (culled before any vertex is made).
#extension GL_GOOGLE_include_directive : require
#include "frame.glsl"
#include "mesh.glsl"

layout(vertices = 3) out;
layout(location = 0) in vec3 v_world[];
layout(location = 1) in vec3 v_normal[];
layout(location = 2) in vec2 v_share[];  // share, spacing
layout(location = 0) out vec3 c_world[];
layout(location = 1) out vec3 c_normal[];
layout(location = 2) out vec2 c_share[];

bool culled() {
    float g = frame.displacement_bound * v_share[0].x;
    vec3 lo = min(min(v_world[0], v_world[1]), v_world[2]) - g;
    vec3 hi = max(max(v_world[0], v_world[1]), v_world[2]) + g;
    for (int i = 0; i < 6; ++i) {
        vec4 p = frame.frustum[i];
        vec3 far_corner = mix(lo, hi, step(0.0, p.xyz));
        if (dot(p.xyz, far_corner) + p.w < 0.0) return true;
    }
    return false;
}

void main() {
    c_world[gl_InvocationID] = v_world[gl_InvocationID];
    c_normal[gl_InvocationID] = v_normal[gl_InvocationID];
    c_share[gl_InvocationID] = v_share[gl_InvocationID];
    if (gl_InvocationID != 0) return;
    if (culled()) {
        gl_TessLevelOuter[0] = 0.0;
        gl_TessLevelOuter[1] = 0.0;
        gl_TessLevelOuter[2] = 0.0;
        gl_TessLevelInner[0] = 0.0;
        return;
    }
    // outer k: the edge where tessellation coordinate k is 0, between the other two corners
    float l0 = mesh_edge_level(v_world[1], v_world[2]);
    float l1 = mesh_edge_level(v_world[2], v_world[0]);
    float l2 = mesh_edge_level(v_world[0], v_world[1]);
    gl_TessLevelOuter[0] = l0;
    gl_TessLevelOuter[1] = l1;
    gl_TessLevelOuter[2] = l2;
    gl_TessLevelInner[0] = max(max(l0, l1), l2);
}

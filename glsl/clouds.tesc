#version 450
// Cloud plane tessellation control: per-edge levels from each edge's projected length (so a
// shared edge gets the same level from both patches and no crack opens), clamped to the device
// limit; patches outside the frustum, grown by the displacement bound, get level 0.
#extension GL_GOOGLE_include_directive : require
#include "frame.glsl"

layout(vertices = 4) out;
layout(location = 0) in vec3 v_world[];
layout(location = 0) out vec3 c_world[];

// Symmetric in a and b: the midpoint and the length do not depend on the edge's direction.
float edge_level(vec3 a, vec3 b) {
    vec3 mid = 0.5 * (a + b);
    float dist = max(distance(mid, frame.camera.xyz), 1e-3);
    float pixels = distance(a, b) * frame.screen.z / dist;
    return clamp(pixels / frame.screen.w, 1.0, frame.tess.x);
}

bool outside_frustum() {
    float g = frame.tess.y;
    vec3 lo = min(min(v_world[0], v_world[1]), min(v_world[2], v_world[3])) - vec3(g);
    vec3 hi = max(max(v_world[0], v_world[1]), max(v_world[2], v_world[3])) + vec3(g);
    for (int i = 0; i < 6; ++i) {
        vec4 p = frame.frustum[i];
        vec3 far_corner = mix(lo, hi, step(0.0, p.xyz));
        if (dot(p.xyz, far_corner) + p.w < 0.0) return true;
    }
    return false;
}

void main() {
    c_world[gl_InvocationID] = v_world[gl_InvocationID];
    if (gl_InvocationID == 0) {
        if (outside_frustum()) {
            gl_TessLevelOuter[0] = 0.0;
            gl_TessLevelOuter[1] = 0.0;
            gl_TessLevelOuter[2] = 0.0;
            gl_TessLevelOuter[3] = 0.0;
            gl_TessLevelInner[0] = 0.0;
            gl_TessLevelInner[1] = 0.0;
        } else {
            // corners (u, v): 0 = (0,0), 1 = (1,0), 2 = (1,1), 3 = (0,1)
            float e0 = edge_level(v_world[0], v_world[3]);  // u = 0
            float e1 = edge_level(v_world[0], v_world[1]);  // v = 0
            float e2 = edge_level(v_world[1], v_world[2]);  // u = 1
            float e3 = edge_level(v_world[3], v_world[2]);  // v = 1
            gl_TessLevelOuter[0] = e0;
            gl_TessLevelOuter[1] = e1;
            gl_TessLevelOuter[2] = e2;
            gl_TessLevelOuter[3] = e3;
            gl_TessLevelInner[0] = max(e1, e3);
            gl_TessLevelInner[1] = max(e0, e2);
        }
    }
}

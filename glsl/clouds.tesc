#version 450
// The 1 m level's tessellation control, one invocation a patch (the patch is its 1 x 1 m
// square's min corner; one control point keeps llvmpipe's per-patch cost down): per-edge levels
// from each edge's projected length (symmetric in the edge's end points, so a shared edge gets
// the same level from both patches and no crack opens), clamped to the device limit, and 1 on an
// edge whose corners have both morphed onto the first ring's grid (the ring beyond has one
// segment there); patches outside the frustum (grown by the displacement bound and the morph's slide) or
// wholly beyond the rim fade get level 0.
#extension GL_GOOGLE_include_directive : require
#include "frame.glsl"
#include "sea.glsl"

layout(vertices = 1) out;
layout(location = 0) in vec3 v_world[];
layout(location = 0) out vec3 c_world[];

float edge_level(vec3 a, vec3 b, float alpha_a, float alpha_b, float steps) {
    vec3 mid = 0.5 * (a + b);
    float dist = max(distance(mid, frame.camera_pos), 1e-3);
    float pixels = distance(a, b) * frame.focal_px / dist;
    float level = clamp(pixels / frame.edge_px, 1.0, frame.max_level);
    return steps > 0.0 && min(alpha_a, alpha_b) >= steps ? 1.0 : level;
}

bool culled(vec3 c0) {
    float g = frame.displacement_bound;
    float slide = exp2(frame.rings[0].w) - 1.0;  // the morph moves a corner down by up to this
    vec3 lo = c0 - vec3(slide + g, g, slide + g);
    vec3 hi = c0 + vec3(1.0 + g, g, 1.0 + g);
    vec2 nearest = clamp(frame.camera_pos.xz, lo.xz, hi.xz);
    if (distance(nearest, frame.camera_pos.xz) > frame.fade_end + g) return true;
    for (int i = 0; i < 6; ++i) {
        vec4 p = frame.frustum[i];
        vec3 far_corner = mix(lo, hi, step(0.0, p.xyz));
        if (dot(p.xyz, far_corner) + p.w < 0.0) return true;
    }
    return false;
}

void main() {
    vec3 c0 = v_world[0];
    c_world[gl_InvocationID] = c0;
    if (culled(c0)) {
        gl_TessLevelOuter[0] = 0.0;
        gl_TessLevelOuter[1] = 0.0;
        gl_TessLevelOuter[2] = 0.0;
        gl_TessLevelOuter[3] = 0.0;
        gl_TessLevelInner[0] = 0.0;
        gl_TessLevelInner[1] = 0.0;
        return;
    }
    // corners (u, v): (0,0) (1,0) (1,1) (0,1); u along +x, v along +z
    vec3 c1 = c0 + vec3(1.0, 0.0, 0.0), c2 = c0 + vec3(1.0, 0.0, 1.0), c3 = c0 + vec3(0.0, 0.0, 1.0);
    float morphs = frame.rings[0].w;
    float a0 = morph_alpha(c0.xz, 1.0, morphs), a1 = morph_alpha(c1.xz, 1.0, morphs);
    float a2 = morph_alpha(c2.xz, 1.0, morphs), a3 = morph_alpha(c3.xz, 1.0, morphs);
    float e0 = edge_level(c0, c3, a0, a3, morphs);  // u = 0
    float e1 = edge_level(c0, c1, a0, a1, morphs);  // v = 0
    float e2 = edge_level(c1, c2, a1, a2, morphs);  // u = 1
    float e3 = edge_level(c3, c2, a3, a2, morphs);  // v = 1
    gl_TessLevelOuter[0] = e0;
    gl_TessLevelOuter[1] = e1;
    gl_TessLevelOuter[2] = e2;
    gl_TessLevelOuter[3] = e3;
    gl_TessLevelInner[0] = max(e1, e3);
    gl_TessLevelInner[1] = max(e0, e2);
}

// The deferred path's light pass (glsl/sea_light.frag, glsl/sea_light_ms.frag): one full-screen
// triangle over the colour the geometry pass left, lighting the sea once a pixel from the
// surface buffer (glsl/include/surface.glsl) and writing only the samples the sea covers
// (gl_SampleMask), so the objects and the sky the geometry pass drew keep theirs.
// With MSAA, a pixel's sea samples that hold one point (one fragment wrote them, or fragments of
// neighbouring triangles, a fraction of a pixel apart) are lit once; samples that hold points
// further apart (a puff's silhouette against the sea behind it) are lit each, and the pixel gets
// their mean weighted by the samples each covers, as the resolve would average them.
#ifndef VKCLOUDS_SEA_LIGHT_GLSL
#define VKCLOUDS_SEA_LIGHT_GLSL

#include "surface.glsl"

layout(location = 0) out vec4 color;

#ifdef SURFACE_MS
layout(set = 0, binding = SURFACE_BINDING) uniform usampler2DMS surface_a;
layout(set = 0, binding = SURFACE_MORE_BINDING) uniform usampler2DMS surface_b;
#define SURFACE_SAMPLES textureSamples(surface_a)
#define SURFACE_FETCH(img, s) texelFetch(img, ivec2(gl_FragCoord.xy), s)
#else
layout(set = 0, binding = SURFACE_BINDING) uniform usampler2D surface_a;
layout(set = 0, binding = SURFACE_MORE_BINDING) uniform usampler2D surface_b;
#define SURFACE_SAMPLES 1
#define SURFACE_FETCH(img, s) texelFetch(img, ivec2(gl_FragCoord.xy), 0)
#endif

layout(constant_id = CLOUD_CLAMP_ID) const bool CLOUD_CLAMP = false;

vec3 light_sample(uvec4 a, uvec4 b) {
    uint flags = surface_flags(b);
    vec3 c = sea_pixel(surface_unpack(a, b), (flags & SURFACE_PARALLAX) != 0u, (flags & SURFACE_UNDERSIDE) != 0u);
    // (an 8-bit target clamps each sample it stores: the surfaces of a pixel are clamped before
    // their mean, as the forward path's samples are before the resolve)
    return CLOUD_CLAMP ? clamp(c, 0.0, 1.0) : c;
}

void main() {
    int n = SURFACE_SAMPLES;
    uvec4 b0 = SURFACE_FETCH(surface_b, 0);
    if (n == 1) {
        if ((surface_flags(b0) & SURFACE_SEA) == 0u) discard;
        gl_SampleMask[0] = -1;  // (written on every path: a mask left unwritten is undefined)
        color = vec4(light_sample(SURFACE_FETCH(surface_a, 0), b0), 1.0);
        return;
    }
#ifdef SURFACE_MS
    // (MSAA: render.msaa's 4 samples; loops of a constant count, unrolled, so that no array is
    // indexed per pixel.) Each sea sample's group is the first sea sample holding its point;
    // each group is lit once, weighted by its samples.
    uvec4 a[4], b[4];
    vec3 p[4];
    bool sea[4];
    uint mask = 0u;
    for (int s = 0; s < 4; ++s) {
        a[s] = SURFACE_FETCH(surface_a, s);
        b[s] = SURFACE_FETCH(surface_b, s);
        sea[s] = s < n && (surface_flags(b[s]) & SURFACE_SEA) != 0u;
        p[s] = vec3(uintBitsToFloat(a[s].x), unpackHalf2x16(a[s].z).x, uintBitsToFloat(a[s].y));
        if (sea[s]) mask |= 1u << s;
    }
    int lead[4];
    for (int u = 0; u < 4; ++u) {
        // a fifth of the pixel's footprint there: one surface
        float tol = 0.2 * distance(vec3(p[u].x, frame.plane_height + p[u].y, p[u].z), frame.camera_pos) / frame.focal_px;
        lead[u] = -1;
        for (int t = 0; t <= u; ++t) {
            vec3 d = abs(p[t] - p[u]);
            // (the group of the first sample near it: every lead is a leader, lead[t] == t)
            if (lead[u] < 0 && sea[t] && sea[u] && max(d.x, max(d.y, d.z)) <= tol) lead[u] = t < u ? lead[t] : u;
        }
    }
    // the k-th group's leader and its samples (a pixel without one: group 0's, weighed 0)
    int groups = 0;
    int leader[4];
    float weight[4];
    for (int k = 0; k < 4; ++k) {
        leader[k] = 0;
        weight[k] = 0.0;
    }
    for (int g = 0; g < 4; ++g) {
        bool is_leader = sea[g] && lead[g] == g;
        float count = 0.0;
        for (int u = g; u < 4; ++u) count += lead[u] == g ? 1.0 : 0.0;
        for (int k = 0; k < 4; ++k) {
            if (is_leader && groups == k) {
                leader[k] = g;
                weight[k] = count;
            }
        }
        if (is_leader) groups += 1;
    }
    for (int k = 1; k < 4; ++k) {
        if (weight[k] == 0.0) leader[k] = leader[0];
    }
    vec3 sum = vec3(0.0);
    for (int k = 0; k < 4; ++k) {
        if (k < groups) {
            int g = leader[k];
            uvec4 ak = g == 0 ? a[0] : g == 1 ? a[1] : g == 2 ? a[2] : a[3];
            uvec4 bk = g == 0 ? b[0] : g == 1 ? b[1] : g == 2 ? b[2] : b[3];
            sum += weight[k] * light_sample(ak, bk);
        }
    }
    if (mask == 0u) discard;
    gl_SampleMask[0] = int(mask);
    color = vec4(sum / float(bitCount(mask)), 1.0);
#endif
}

#endif

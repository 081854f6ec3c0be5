// The deferred path's light pass (glsl/sea_light.frag, glsl/sea_light_ms.frag): one full-screen
// triangle over the colour the geometry pass left, lighting the sea once a pixel from the
// surface buffer (glsl/include/surface.glsl) and writing only the samples the sea covers
// (gl_SampleMask), so the objects and the sky the geometry pass drew keep theirs.
// With MSAA, a pixel's sea samples that hold one point (one fragment wrote them, or fragments of
// neighbouring triangles, a fraction of a pixel apart) are lit once; where they hold two (a
// puff's silhouette against the sea behind it) each is lit, and the pixel gets their mean
// weighted by the samples each covers, as the resolve would average them.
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

vec3 light_sample(uvec4 a, uvec4 b) {
    uint flags = surface_flags(b);
    return sea_pixel(surface_unpack(a, b), (flags & SURFACE_PARALLAX) != 0u, (flags & SURFACE_UNDERSIDE) != 0u);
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
    // (MSAA: render.msaa's 4 samples; loops of a constant count, unrolled, so that no array is
    // indexed per pixel. Each sea sample's group is the first sea sample holding its point; each
    // group is lit once, weighted by its samples.)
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
    if (mask == 0u) discard;
    // the first sea sample's point (group A), and the first sea sample holding another (group
    // B: a silhouette of the sea against itself); a sample of a third point goes to the nearer
    // of the two (four samples hold three surfaces only where three meet in a pixel)
    int ia = sea[0] ? 0 : sea[1] ? 1 : sea[2] ? 2 : 3;
    vec3 pa = p[ia];
    // a fifth of the pixel's footprint there: one surface
    float tol = 0.2 * distance(vec3(pa.x, frame.plane_height + pa.y, pa.z), frame.camera_pos) / frame.focal_px;
    int ib = -1;
    float in_a = 0.0;
    for (int s = 0; s < 4; ++s) {
        vec3 d = abs(p[s] - pa);
        bool near_a = max(d.x, max(d.y, d.z)) <= tol;
        if (sea[s] && !near_a && ib < 0) ib = s;
    }
    vec3 pb = ib >= 0 ? p[ib] : pa;
    for (int s = 0; s < 4; ++s) {
        if (sea[s] && (ib < 0 || distance(p[s], pa) <= distance(p[s], pb))) in_a += 1.0;
    }
    uvec4 aa = ia == 0 ? a[0] : ia == 1 ? a[1] : ia == 2 ? a[2] : a[3];
    uvec4 ba = ia == 0 ? b[0] : ia == 1 ? b[1] : ia == 2 ? b[2] : b[3];
    vec3 sum = in_a * light_sample(aa, ba);
    if (ib >= 0) {
        uvec4 ab = ib == 1 ? a[1] : ib == 2 ? a[2] : a[3];
        uvec4 bb = ib == 1 ? b[1] : ib == 2 ? b[2] : b[3];
        sum += (float(bitCount(mask)) - in_a) * light_sample(ab, bb);
    }
    gl_SampleMask[0] = int(mask);
    color = vec4(sum / float(bitCount(mask)), 1.0);
}

#endif

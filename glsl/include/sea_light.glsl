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
    // (MSAA: up to 8 samples; the first sea sample of each distinct point is lit)
    uint mask = 0u;
    vec3 sum = vec3(0.0);
    vec3 lit_at[8];
    vec3 lit[8];
    int groups = 0;
    int covered = 0;
    for (int s = 0; s < n && s < 8; ++s) {
        uvec4 a = SURFACE_FETCH(surface_a, s), b = SURFACE_FETCH(surface_b, s);
        if ((surface_flags(b) & SURFACE_SEA) == 0u) continue;
        mask |= 1u << s;
        covered += 1;
        vec3 p = vec3(uintBitsToFloat(a.x), unpackHalf2x16(a.z).x, uintBitsToFloat(a.y));
        // a fifth of the pixel's footprint there: one surface
        float tol = 0.2 * distance(vec3(p.x, frame.plane_height + p.y, p.z), frame.camera_pos) / frame.focal_px;
        int g = -1;
        for (int k = 0; k < groups; ++k) {
            vec3 d = abs(lit_at[k] - p);
            if (max(d.x, max(d.y, d.z)) <= tol) g = k;
        }
        if (g < 0) {
            lit_at[groups] = p;
            lit[groups] = light_sample(a, b);
            g = groups;
            groups += 1;
        }
        sum += lit[g];
    }
    if (mask == 0u) discard;
    gl_SampleMask[0] = int(mask);
    color = vec4(sum / float(covered), 1.0);
}

#endif

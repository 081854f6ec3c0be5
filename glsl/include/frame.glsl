// Per-frame uniforms shared by every world shader (mirrored by vkclouds/scene/layouts.py).
#ifndef VKCLOUDS_FRAME_GLSL
#define VKCLOUDS_FRAME_GLSL

layout(std140, set = 0, binding = 0) uniform Frame {
    mat4 view_proj;
    mat4 inv_view_proj;
    vec4 camera;         // xyz position, w time (s)
    vec4 origin;         // x, z of the snapped plane origin, plane height, radius
    vec4 screen;         // width, height, focal length (px), target edge length (px)
    vec4 tess;           // max level, displacement bound (m), fade start (m), fade end (m)
    vec4 frustum[6];
    vec4 tiling;         // xyz noise tiling (periods per 100 m), w noise mean
    vec4 scroll;         // xyz noise scroll per second, w layer count
    vec4 layers[4];      // tiling factor, displacement * weight, bump, 0
    vec4 sun_dir;        // xyz towards the sun, w wrap
    vec4 sun_color;      // linear rgb * intensity, w ambient strength
    vec4 sky_ambient;
    vec4 bounce_ambient;
    vec4 albedo;
    vec4 fog_color;
    vec4 fog;            // start, end, band below the estimated cloud surface, estimate on (1)
    vec4 sky_zenith;
    vec4 sky_horizon;
    vec4 bg0;            // background: distance, height, size, count
    vec4 bg1;            // coverage, transmission, phase g, silver
    vec4 bg2;            // first azimuth (radians), seed
    vec4 bg_color;
} frame;

layout(set = 0, binding = 1) uniform sampler3D noise_volume;

// The number of noise layers, a specialisation constant (1..4) rather than a uniform, so every
// layer loop has a compile-time trip count and is fully unrolled: llvmpipe (Mesa 22.3) leaks a
// few hundred KB of native memory on every draw of a vertex or tessellation shader that runs a
// loop it cannot unroll. The renderer builds its pipelines per layer count
// (vkclouds/render/clouds.py); a test measures RSS over thousands of frames (tests/test_memory.py).
layout(constant_id = 0) const int LAYER_COUNT = 2;

#endif

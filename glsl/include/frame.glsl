// Per-frame uniforms shared by every world shader; the block is generated from FRAME_MEMBERS in
// vkclouds/scene/layouts.py (edit it there, then run tools/compile_shaders.py).
#ifndef VKCLOUDS_FRAME_GLSL
#define VKCLOUDS_FRAME_GLSL

#include "cloud_contract.glsl"

// generated:begin (FRAME_MEMBERS in vkclouds/scene/layouts.py; tools/compile_shaders.py writes it)
layout(std140, set = 0, binding = FRAME_BINDING) uniform Frame {
    mat4 view_proj;             // world -> clip
    mat4 inv_view_proj;         // clip -> world
    vec4 frustum[6];            // world-space planes (xyz normal inward, w distance)
    vec4 layers[4];             // per noise layer: tiling factor, displacement x weight (m), bump, feature size (m)
    vec4 layer_warp[5];         // per noise layer, then the coverage field: cos, sin of its rotation, its offset (u, v)
    vec4 coverage;              // the coverage field: 1 / period (1/m), amount, clearing edge, softness (glsl/include/sea.glsl)
    vec4 fields;                // the formations: how far their valleys calm the puffs, 0, 1 / period (1/m), height (m)
    vec4 shadows;               // the formations' shadows: strength, softness (slope), valley occlusion; their feature size (m)
    vec4 weather;               // the weather map: x, z of its corner (m), 1 / its extent along x, z (1/m)
    vec4 rings[16];             // per sea level (0: the 1 m plane): x, z origin (m), cell size (m), doublings it morphs by
    vec3 camera_pos;            // m
    float time;                 // s
    vec2 plane_origin;          // x, z of the snapped 1 m level's origin (m)
    float plane_height;         // m
    float plane_half;           // half side of the 1 m plane (m; clouds.radius up to a multiple of clouds.ring_cell)
    vec2 screen_size;           // px
    float focal_px;             // focal length in pixels
    float edge_px;              // tessellation target edge length (px)
    float max_level;            // tessellation level cap (the config's, clamped to the device's)
    float displacement_bound;   // largest distance a vertex moves (m)
    float fade_start;           // where the sea starts fading into the fog (m from the camera, across)
    float fade_end;             // where it has faded (m from the camera, across)
    vec3 tiling;                // noise periods per 100 m
    float noise_mean;           // measured mean of the volume's first channel
    vec3 scroll;                // noise scroll per second
    float noise_spread;         // largest |value - mean| of the first channel
    vec3 sun_dir;               // towards the sun
    float wrap;                 // wrapped diffuse
    vec3 sun_color;             // linear rgb x intensity
    float ambient;              // ambient strength
    vec3 sky_ambient;           // linear rgb
    float fog_start;            // m
    vec3 bounce_ambient;        // linear rgb
    float fog_end;              // m
    vec3 albedo;                // linear rgb
    float fog_band;             // m below the estimated cloud surface
    vec3 fog_color;             // linear rgb
    float fog_clouds;           // 1: estimate the cloud surface beyond the mesh
    vec3 sky_zenith;            // linear rgb
    float bg_distance;          // background ring radius (m)
    vec3 sky_horizon;           // linear rgb
    float bg_height;            // background base height above the plane (m)
    vec3 bg_color;              // linear rgb
    float bg_size;              // background billboard width (m)
    float bg_count;             // background billboards drawn (0: none)
    float bg_coverage;
    float bg_transmission;
    float bg_phase_g;
    float bg_silver;
    float bg_azimuth;           // radians
    float bg_seed;              // 0 .. 1023
    float fog_cull;             // the sea is culled where distance x haze reaches this (m): FOG_CULL fogged
    float morph_start;          // a level morphs into the next from this Chebyshev distance (half the next level's cells)
    float morph_end;            // ... to this one, where it is the next level's grid
    float band_px;              // a layer fades out where its features project below this (px)
    float fog_falloff;          // fog density height scale above the plane (m; 0: uniform)
    float beyond_cell;          // cell size the band limit assumes beyond the last level (m)
    float level_count;          // sea levels drawn, the 1 m plane included
    float mirrored;             // 1: the camera's axes are left-handed (cube-map faces), front faces are the sea's top
    float fog_cull_slope;       // fog culls only sea wholly below this slope from the eye (the background clouds' bottoms)
    float exposure;             // 2^light.exposure: every colour output is scaled by it
    float sun_radiance;         // the sun disc's radiance over sun_color
    float sun_disc;             // cos of the sun disc's angular radius
    float weather_wrap;         // 1: the weather map tiles the plane, 0: its edges go on beyond it
} frame;
// generated:end

layout(set = 0, binding = VOLUME_BINDING) uniform sampler3D noise_volume;

// The number of noise layers, a specialisation constant (1..4) rather than a uniform, so every
// layer loop has a compile-time trip count and is fully unrolled: llvmpipe (Mesa 22.3) leaks a
// few hundred KB of native memory on every draw of a vertex or tessellation shader that runs a
// loop it cannot unroll. The renderer builds its pipelines per layer count
// (vkclouds/renderer/clouds.py); a test measures RSS over thousands of frames (tests/test_memory.py).
layout(constant_id = LAYER_COUNT_ID) const int LAYER_COUNT = 2;

// The world-to-noise mapping, the one place it is written: noise layer ``i``'s volume coordinate
// of the world point ``p`` (in volume periods): scaled by the tiling and the layer's factor,
// turned and offset across by the layer's warp, scrolled through time. The sea's lookups
// (glsl/include/sea.glsl) take its x and z, the noise-plane pass (glsl/sea_slice.comp) its y.
vec3 noise_coord(int i, vec3 p) {
    vec4 warp = frame.layer_warp[i];
    float k = frame.layers[i].x;
    vec2 q = p.xz * (0.01 * frame.tiling.xz * k);
    float y = p.y * 0.01 * frame.tiling.y * k;
    return vec3(warp.x * q.x - warp.y * q.y + warp.z, y, warp.y * q.x + warp.x * q.y + warp.w) + frame.time * frame.scroll;
}

#endif

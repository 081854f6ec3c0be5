// The one fog function every world shader calls (clouds, objects): fog towards the solid fog
// colour over the haze met along the view ray (its density thins with height above the cloud
// plane, so the sea stays visible from high above); and beyond the drawn sea, the displaced
// cloud surface estimated from the same noise, layers, band limit, scroll and time at the plane
// height: geometry below it fades to the fog colour over a short band, so objects beyond the
// mesh sink into clouds that are not drawn.
#ifndef VKCLOUDS_FOG_GLSL
#define VKCLOUDS_FOG_GLSL

#include "sea.glsl"

// Height of the displaced cloud surface above (x, z): the vertical part of sea.glsl's push, with
// the geometry's band limit as if a level of frame.beyond_cell went on there.
void surface_layer(int i, inout vec3 p, float dist) {
    vec4 layer = frame.layers[i];
    vec3 uvw = p * 0.01 * frame.tiling * layer.x + frame.time * frame.scroll;
    float d = textureLod(noise_volume, uvw, 0.0).r;
    p.y += (d - frame.noise_mean) * band_weight(layer.w, dist, frame.beyond_cell) * layer.y / layer.x;
}

float cloud_surface(vec2 xz) {
    vec3 p = vec3(xz.x, frame.plane_height, xz.y);
    float dist = distance(p, frame.camera_pos);
    // unrolled by hand, as sea_point is
    surface_layer(0, p, dist);
    if (LAYER_COUNT > 1) surface_layer(1, p, dist);
    if (LAYER_COUNT > 2) surface_layer(2, p, dist);
    if (LAYER_COUNT > 3) surface_layer(3, p, dist);
    return p.y;
}

// Mean haze density between the camera and ``p``, relative to the plane height's: the density is
// exp(-(y - plane_height) / falloff), integrated along the segment in closed form.
float haze(vec3 p) {
    // no early return and no branch: glslang makes an early return a one-trip loop, and llvmpipe
    // (Mesa 22.3) leaks native memory on every draw of a vertex-stage shader with control flow it
    // does not flatten (tests/test_memory.py)
    float falloff = max(frame.fog_falloff, 1e-6);
    float y0 = clamp((frame.camera_pos.y - frame.plane_height) / falloff, -20.0, 80.0);
    float y1 = clamp((p.y - frame.plane_height) / falloff, -20.0, 80.0);
    float dy = y1 - y0;
    float e0 = exp(-y0);
    float flat_ray = float(abs(dy) < 1e-3);
    float mean = mix((e0 - exp(-y1)) / mix(dy, 1.0, flat_ray), e0 * (1.0 - 0.5 * dy), flat_ray);
    return mix(1.0, mean, float(frame.fog_falloff > 0.0));
}

// ``beyond_mesh``: a literal at each call. The cloud sea passes false (inside its radius the
// estimate's weight is 0 and its own rim fade takes over), so its shader does not carry the
// noise taps at all: on llvmpipe an `if` never skips work, every fragment would pay for them.
// The fog over the haze between the camera and ``world_pos`` (branch-free: the vertex stages'
// part).
float fog_distance(vec3 world_pos) {
    return smoothstep(frame.fog_start, frame.fog_end, distance(world_pos, frame.camera_pos) * haze(world_pos));
}

float fog_amount(vec3 world_pos, bool beyond_mesh) {
    float f = fog_distance(world_pos);
    if (beyond_mesh && frame.fog_clouds > 0.5) {
        // 0 inside the sea, 1 where it has faded out: the estimate takes over from it
        float beyond = smoothstep(frame.fade_start, frame.fade_end, distance(world_pos.xz, frame.camera_pos.xz));
        if (beyond > 0.0) {
            float surface = cloud_surface(world_pos.xz);
            float under = 1.0 - smoothstep(surface - frame.fog_band, surface, world_pos.y);
            f = max(f, under * beyond);
        }
    }
    return f;
}

vec3 apply_fog(vec3 color, vec3 world_pos, bool beyond_mesh) {
    return mix(color, frame.fog_color, fog_amount(world_pos, beyond_mesh));
}

#endif

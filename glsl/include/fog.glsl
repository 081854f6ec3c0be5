// The one fog function every world shader calls (clouds, objects): fog towards the solid fog
// colour over the haze met along the view ray (its density thins with height above the cloud
// plane, so the sea stays visible from high above); and beyond the drawn sea, the displaced
// cloud surface estimated from the same noise, layers, band limit, scroll and time at the plane
// height: geometry below it fades to the fog colour over a short band, so objects beyond the
// mesh sink into clouds that are not drawn.
#ifndef VKCLOUDS_FOG_GLSL
#define VKCLOUDS_FOG_GLSL

#include "sea.glsl"
#include "haze.glsl"

// Height of the displaced cloud surface at (x, z): sea.glsl's, with the geometry's band limit as
// if a level of frame.beyond_cell went on there.
float cloud_surface(vec2 xz) {
    float dist = distance(vec3(xz.x, frame.plane_height, xz.y), frame.camera_pos);
    return frame.plane_height + sea_height(xz, dist, frame.beyond_cell, fields_at(xz, false));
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

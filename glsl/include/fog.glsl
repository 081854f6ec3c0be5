// The one fog function every world shader calls (clouds, objects). Distance fog to the solid
// fog colour; and beyond the cloud-plane mesh, the displaced cloud surface estimated from the
// same noise, layers, scroll and time at the plane height: geometry below it fades to the fog
// colour over a short band, so objects beyond the mesh sink into clouds that are not drawn.
#ifndef VKCLOUDS_FOG_GLSL
#define VKCLOUDS_FOG_GLSL

// Height of the displaced cloud surface above (x, z): the vertical part of displace.glsl's push.
float cloud_surface(vec2 xz) {
    vec3 p = vec3(xz.x, frame.plane_height, xz.y);
    float mean = frame.noise_mean;
    for (int i = 0; i < LAYER_COUNT; ++i) {
        float tile = frame.layers[i].x;
        vec3 uvw = p * 0.01 * frame.tiling * tile + frame.time * frame.scroll;
        float d = textureLod(noise_volume, uvw, 0.0).r;
        p.y += (d - mean) * frame.layers[i].y / tile;
    }
    return p.y;
}

// ``beyond_mesh``: a literal at each call. The cloud plane passes false (inside its radius the
// estimate's weight is 0 and its own rim fade takes over), so its shader does not carry the two
// noise taps at all: on llvmpipe an `if` never skips work, every fragment would pay for them.
float fog_amount(vec3 world_pos, bool beyond_mesh) {
    float f = smoothstep(frame.fog_start, frame.fog_end, distance(world_pos, frame.camera_pos));
    if (beyond_mesh && frame.fog_clouds > 0.5) {
        // 0 inside the mesh, 1 where the mesh has faded out: the estimate takes over from it
        float beyond = smoothstep(frame.fade_start, frame.fade_end, distance(world_pos.xz, frame.plane_origin));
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

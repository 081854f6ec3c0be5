// The cloud sea's light: soft, cartoony (wrapped diffuse from the sun, sky and bounce ambient,
// the noise occlusion), lit per pixel from the vertices' interpolated normal bend; the fog and
// the rim fade at the last level vary slowly, so they are evaluated at the vertices
// (sea_fog): per pixel they cost lavapipe about 10 ms of a 45 ms frame at 1280x720.
#ifndef VKCLOUDS_SEA_SHADE_GLSL
#define VKCLOUDS_SEA_SHADE_GLSL

#include "fog.glsl"

// x: the fog amount, y: the rim fade (the sea fades into the fog before the last level's rim,
// and fog.glsl's estimate takes over)
vec2 sea_fog(vec3 p) {
    float rim = smoothstep(frame.fade_start, frame.fade_end, distance(p.xz, frame.camera_pos.xz));
    return vec2(fog_distance(p), rim);
}

// ``sun``: the share of the sun that reaches the point (the formations' shadows: sea.glsl).
vec3 sea_light(vec3 n, float occ, vec2 fog, float sun) {
    vec3 l = frame.sun_dir;
    float wrap = frame.wrap;
    float diffuse = clamp((dot(n, l) + wrap) / (1.0 + wrap), 0.0, 1.0);
    diffuse = smoothstep(0.0, 1.0, diffuse);  // a softer, toon-like falloff
    vec3 ambient = mix(frame.bounce_ambient, frame.sky_ambient, n.y * 0.5 + 0.5) * frame.ambient;
    vec3 lit = frame.albedo * (frame.sun_color * (diffuse * sun) * mix(0.55, 1.0, occ) + ambient * occ);
    return mix(mix(lit, frame.fog_color, fog.x), frame.fog_color, fog.y);
}

#endif

// The cloud sea's light, evaluated at the vertices (every stage that draws the sea calls it):
// soft, cartoony light (wrapped diffuse from the sun, sky and bounce ambient, the noise
// occlusion), then the fog, and the rim fade at the last level. Lit per vertex, because the
// fragment stage is what lavapipe pays for: this light per pixel cost 14 ms of a 45 ms frame at
// 1280x720, per vertex it costs under 1 ms, and the tessellation keeps near triangles small.
#ifndef VKCLOUDS_SEA_SHADE_GLSL
#define VKCLOUDS_SEA_SHADE_GLSL

#include "fog.glsl"

vec3 sea_light(vec3 p, vec3 n, float occ) {
    vec3 l = frame.sun_dir;
    float wrap = frame.wrap;
    float diffuse = clamp((dot(n, l) + wrap) / (1.0 + wrap), 0.0, 1.0);
    diffuse = smoothstep(0.0, 1.0, diffuse);  // a softer, toon-like falloff
    vec3 ambient = mix(frame.bounce_ambient, frame.sky_ambient, n.y * 0.5 + 0.5) * frame.ambient;
    vec3 lit = frame.albedo * (frame.sun_color * diffuse * mix(0.55, 1.0, occ) + ambient * occ);
    // the sea fades into the fog before the last level's rim (and fog.glsl's estimate takes over)
    float rim = smoothstep(frame.fade_start, frame.fade_end, distance(p.xz, frame.camera_pos.xz));
    return mix(apply_fog(lit, p, false), frame.fog_color, rim);
}

// The colour of the top side, and of the underside (the normal mirrored about the plane, lit from
// beneath) for where the camera looks at the sea from below; the fragment shader picks one.
void sea_colors(vec3 p, vec3 n, float occ, out vec3 top, out vec3 under) {
    top = sea_light(p, n, occ);
    under = sea_light(p, vec3(n.x, -n.y, n.z), occ);
}

#endif

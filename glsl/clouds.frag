#version 450
// Cloud plane shading: soft, cartoony light (wrapped diffuse from the sun, sky and bounce
// ambient, the noise occlusion), then distance fog; the plane fades into the fog before its rim.
#extension GL_GOOGLE_include_directive : require
#include "frame.glsl"
#include "fog.glsl"

layout(location = 0) in vec3 e_world;
layout(location = 1) in vec3 e_normal;
layout(location = 2) in float e_occlusion;
layout(location = 0) out vec4 color;

void main() {
    vec3 n = normalize(e_normal);
    vec3 l = frame.sun_dir;
    float wrap = frame.wrap;
    float diffuse = clamp((dot(n, l) + wrap) / (1.0 + wrap), 0.0, 1.0);
    diffuse = smoothstep(0.0, 1.0, diffuse);  // a softer, toon-like falloff
    float occ = e_occlusion;
    vec3 ambient = mix(frame.bounce_ambient, frame.sky_ambient, n.y * 0.5 + 0.5) * frame.ambient;
    vec3 lit = frame.albedo * (frame.sun_color * diffuse * mix(0.55, 1.0, occ) + ambient * occ);
    // the plane itself fades into the fog before its rim (and fog.glsl's estimate takes over)
    float rim = smoothstep(frame.fade_start, frame.fade_end, distance(e_world.xz, frame.plane_origin));
    color = vec4(mix(apply_fog(lit, e_world, false), frame.fog_color, rim), 1.0);
}

#version 450
// World objects: lit by the same sun and ambient as the clouds, shaded by the same fog.
#extension GL_GOOGLE_include_directive : require
#define TAPS_MAY_SKIP  // a fragment stage: the aperiodic lookup taps only the hexagons it needs (glsl/include/tiles.glsl)
#include "frame.glsl"
#include "fog.glsl"
#include "aov.glsl"

layout(location = 0) in vec3 o_world;
layout(location = 1) in vec3 o_normal;
layout(location = 2) in vec3 o_albedo;
layout(location = 0) out vec4 color;

// The fog's estimate of the clouds beyond the drawn sea costs llvmpipe about 5 ms a frame over
// the default scene's objects: the renderer takes the pipeline without it (false) while no
// object reaches past the rim fade's start (vkclouds/renderer/clouds.py).
layout(constant_id = FOG_BEYOND_ID) const bool FOG_BEYOND = true;

void main() {
    vec3 n = normalize(o_normal);
    if (AOV != 0) {  // the face's normal, on the side its outward shading normal is
        vec3 f = facing_normal(o_world);
        color = aov_value(o_world, dot(f, n) < 0.0 ? -f : f, vec4(0.0, 0.0, 1.0, 0.0));
        return;
    }
    float wrap = frame.wrap * 0.5;
    float diffuse = clamp((dot(n, frame.sun_dir) + wrap) / (1.0 + wrap), 0.0, 1.0);
    vec3 ambient = mix(frame.bounce_ambient, frame.sky_ambient, n.y * 0.5 + 0.5) * frame.ambient;
    vec3 lit = o_albedo * (frame.sun_color * diffuse + ambient);
    color = vec4(apply_fog(lit, o_world, FOG_BEYOND) * frame.exposure, 1.0);
}

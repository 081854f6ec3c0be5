#version 450
// Gradient sky from the fog colour at the horizon to the zenith colour, with a sun disc and glow
// in the same direction the clouds are lit from.
#extension GL_GOOGLE_include_directive : require
#include "frame.glsl"
#include "aov.glsl"

layout(location = 0) in vec3 ray;
layout(location = 0) out vec4 color;

void main() {
    if (AOV != 0) {
        color = aov_nothing();
        return;
    }
    vec3 dir = normalize(ray);
    float up = dir.y;
    vec3 sky = mix(frame.sky_horizon, frame.sky_zenith, pow(clamp(up, 1e-6, 1.0), 0.55));
    // the horizon melts into the solid fog colour, so the plane's fog and the sky meet seamlessly
    sky = mix(frame.fog_color, sky, smoothstep(-0.02, 0.12, up));
    float s = max(dot(dir, frame.sun_dir), 0.0);
    // s^900 (the disc) is exp(900 ln s), and ln s ~ s - 1 where the disc is not black;
    // s^12 (the glow) by squaring: llvmpipe's pow is an exp2/log2 pair with special cases
    float s3 = s * s * s;
    float s12 = s3 * s3;
    s12 *= s12;
    sky += frame.sun_color * (exp(900.0 * (s - 1.0)) * 6.0 + s12 * 0.12);
    // the disc itself, for HDR targets: inside the glow's core, which an 8-bit target already
    // clips to white, so only float targets see it; a soft rim (a tenth of the radius) keeps it
    // from aliasing
    float rim = 1.0 - (1.0 - frame.sun_disc) * 1.21;  // cos of 1.1 radii, by cos x ~ 1 - x^2 / 2
    sky += frame.sun_color * frame.sun_radiance * smoothstep(rim, frame.sun_disc, s);
    color = vec4(sky * frame.exposure, 1.0);
}

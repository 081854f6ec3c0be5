#version 450
// Gradient sky from the fog colour at the horizon to the zenith colour, with a sun disc and glow
// in the same direction the clouds are lit from.
#extension GL_GOOGLE_include_directive : require
#include "frame.glsl"

layout(location = 0) in vec2 ndc;
layout(location = 0) out vec4 color;

void main() {
    vec4 far_point = frame.inv_view_proj * vec4(ndc, 1.0, 1.0);
    vec3 dir = normalize(far_point.xyz / far_point.w - frame.camera_pos);
    float up = dir.y;
    vec3 sky = mix(frame.sky_horizon, frame.sky_zenith, pow(clamp(up, 0.0, 1.0), 0.55));
    // the horizon melts into the solid fog colour, so the plane's fog and the sky meet seamlessly
    sky = mix(frame.fog_color, sky, smoothstep(-0.02, 0.12, up));
    float s = max(dot(dir, frame.sun_dir), 0.0);
    sky += frame.sun_color * (pow(s, 900.0) * 6.0 + pow(s, 12.0) * 0.12);
    color = vec4(sky, 1.0);
}

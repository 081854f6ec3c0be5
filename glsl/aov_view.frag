#version 450
// The viewer's AOV views (vkclouds/renderer/aov_view.py): a render pass's float values
// (glsl/include/aov.glsl) as a picture. Depth: grey falling with the log of the distance (black:
// sky); normal: n / 2 + 0.5; mask: sea red, background clouds green, objects blue.
#extension GL_GOOGLE_include_directive : require
#include "ui_contract.glsl"
#include "cloud_contract.glsl"

layout(set = 0, binding = SOURCE_BINDING) uniform sampler2D values;
layout(constant_id = SRGB_TARGET_ID) const bool SRGB_TARGET = true;
layout(constant_id = AOV_ID) const int AOV = 1;
layout(location = 0) out vec4 color;

vec3 decoded(vec3 c) {
    return mix(c / 12.92, pow((c + 0.055) / 1.055, vec3(2.4)), step(0.04045, c));
}

void main() {
    vec4 v = texelFetch(values, ivec2(gl_FragCoord.xy), 0);
    vec3 c;
    if (AOV == AOV_DEPTH) {
        c = isinf(v.r) ? vec3(0.0) : vec3(clamp(1.0 - log(1.0 + max(v.r, 0.0)) / log(1.0 + 8000.0), 0.0, 1.0));
    } else if (AOV == AOV_NORMAL) {
        c = dot(v.rgb, v.rgb) > 0.0 ? v.rgb * 0.5 + 0.5 : vec3(0.0);
    } else {
        c = clamp(v.rgb, 0.0, 1.0);
    }
    color = vec4(SRGB_TARGET ? decoded(c) : c, 1.0);
}

#version 450
// The display pass: the frame's scene-linear colour through an OpenColorIO display/view
// transform baked to a 3D LUT (vkclouds/display.py), into an 8-bit UNORM target (the LUT's
// output is already display-encoded). The LUT is indexed through the shaper of
// vkclouds/display.py: ACEScct's log curve with its linear toe, moved so that 0 is the first
// grid point and 222.86 the last.
#extension GL_GOOGLE_include_directive : require
#include "ui_contract.glsl"

layout(set = 0, binding = SOURCE_BINDING) uniform sampler2D scene_linear;
layout(set = 0, binding = LUT_BINDING) uniform sampler3D lut;

layout(location = 0) out vec4 color;

const float CCT_A = 10.5402377416545;
const float CCT_B = 0.0729055341958355;
const float CCT_BREAK = 0.0078125;

vec3 shaper(vec3 x) {
    x = max(x, vec3(0.0));
    vec3 toe = CCT_A * x + CCT_B;
    vec3 logs = (log2(max(x, vec3(1e-30))) + 9.72) / 17.52;
    vec3 cct = mix(logs, toe, lessThanEqual(x, vec3(CCT_BREAK)));
    return clamp((cct - CCT_B) / (1.0 - CCT_B), 0.0, 1.0);
}

void main() {
    vec4 c = texelFetch(scene_linear, ivec2(gl_FragCoord.xy), 0);
    float n = float(textureSize(lut, 0).x);
    vec3 coord = shaper(c.rgb) * ((n - 1.0) / n) + 0.5 / n;  // grid points at texel centres
    color = vec4(texture(lut, coord).rgb, c.a);
}

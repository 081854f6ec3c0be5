#version 450
// The viewer's panel: ImGui's colour times its font atlas. ImGui's colours are sRGB-encoded; into
// an sRGB swapchain image (which encodes what it is given) they are decoded first.
#extension GL_GOOGLE_include_directive : require
#include "ui_contract.glsl"

layout(set = 0, binding = 0) uniform sampler2D atlas;
layout(constant_id = SRGB_TARGET_ID) const bool SRGB_TARGET = true;
layout(location = 0) in vec2 v_uv;
layout(location = 1) in vec4 v_color;
layout(location = 0) out vec4 color;

vec3 decoded(vec3 c) {
    return mix(c / 12.92, pow((c + 0.055) / 1.055, vec3(2.4)), step(0.04045, c));
}

void main() {
    vec4 c = v_color * texture(atlas, v_uv);
    color = SRGB_TARGET ? vec4(decoded(c.rgb), c.a) : c;
}

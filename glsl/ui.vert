#version 450
// The viewer's panel (Dear ImGui's draw lists, vkclouds/renderer/ui.py): window pixels to clip
// space by the push constants' scale and offset. ImGui's colours are sRGB-encoded; into an sRGB
// swapchain image (which encodes what it is given) they are decoded first, here, once a vertex:
// the font atlas is white, so decoding the colour before the atlas's alpha multiplies it is the
// same as decoding their product, and a pixel costs one texture tap (llvmpipe shades the panel
// on the CPU, where a per-pixel decode was a third of the pass).
#extension GL_GOOGLE_include_directive : require
#include "ui_contract.glsl"

layout(constant_id = SRGB_TARGET_ID) const bool SRGB_TARGET = true;
layout(location = 0) in vec2 position;
layout(location = 1) in vec2 uv;
layout(location = 2) in vec4 color;  // R8G8B8A8_UNORM: ImGui's sRGB-encoded colour
layout(push_constant) uniform Push { UiPush ui; };  // (glsl/include/ui_contract.glsl)
layout(location = 0) out vec2 v_uv;
layout(location = 1) out vec4 v_color;

vec3 decoded(vec3 c) {
    return mix(c / 12.92, pow((c + 0.055) / 1.055, vec3(2.4)), step(0.04045, c));
}

void main() {
    v_uv = uv;
    v_color = SRGB_TARGET ? vec4(decoded(color.rgb), color.a) : color;
    gl_Position = vec4(position * ui.scale + ui.offset, 0.0, 1.0);
}

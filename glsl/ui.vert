#version 450
// The viewer's panel (Dear ImGui's draw lists, vkclouds/renderer/ui.py): window pixels to clip
// space by the push constants' scale and offset.
layout(location = 0) in vec2 position;
layout(location = 1) in vec2 uv;
layout(location = 2) in vec4 color;  // R8G8B8A8_UNORM: ImGui's sRGB-encoded colour
layout(push_constant) uniform Ui {
    vec2 scale;
    vec2 offset;
} ui;
layout(location = 0) out vec2 v_uv;
layout(location = 1) out vec4 v_color;

void main() {
    v_uv = uv;
    v_color = color;
    gl_Position = vec4(position * ui.scale + ui.offset, 0.0, 1.0);
}

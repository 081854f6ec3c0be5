#version 450
// The viewer's panel: ImGui's colour (decoded per vertex, glsl/ui.vert) times its font atlas.
#extension GL_GOOGLE_include_directive : require
#include "ui_contract.glsl"
layout(set = 0, binding = SOURCE_BINDING) uniform sampler2D atlas;
layout(location = 0) in vec2 v_uv;
layout(location = 1) in vec4 v_color;
layout(location = 0) out vec4 color;

void main() {
    color = v_color * texture(atlas, v_uv);
}

#version 450
// Test: red = u, green = v, blue = 1.
layout(location = 0) in vec2 uv;
layout(location = 0) out vec4 color;
void main() { color = vec4(uv, 1.0, 1.0); }

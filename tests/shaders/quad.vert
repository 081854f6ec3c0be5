#version 450
// Test: passes patch corners through; the tessellation stages place them.
layout(location = 0) in vec2 pos;
layout(location = 0) out vec2 vpos;
void main() { vpos = pos; }

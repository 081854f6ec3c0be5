#version 450
// Test: constant tessellation level from a push constant.
layout(vertices = 4) out;
layout(location = 0) in vec2 vpos[];
layout(location = 0) out vec2 tpos[];
layout(push_constant) uniform P { float level; } pc;
void main() {
    tpos[gl_InvocationID] = vpos[gl_InvocationID];
    if (gl_InvocationID == 0) {
        gl_TessLevelOuter[0] = pc.level; gl_TessLevelOuter[1] = pc.level;
        gl_TessLevelOuter[2] = pc.level; gl_TessLevelOuter[3] = pc.level;
        gl_TessLevelInner[0] = pc.level; gl_TessLevelInner[1] = pc.level;
    }
}

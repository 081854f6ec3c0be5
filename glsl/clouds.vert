#version 450
// The 1 m level: a patch's min corner (level-local metres) moved to the level's snapped origin.
#extension GL_GOOGLE_include_directive : require
#include "frame.glsl"

layout(location = 0) in vec2 corner;
layout(location = 0) out vec3 v_world;

void main() {
    v_world = vec3(corner.x + frame.plane_origin.x, frame.plane_height, corner.y + frame.plane_origin.y);
}

#version 450
// World objects (boxes, cylinders, spheres made in numpy): world-space vertices.
#extension GL_GOOGLE_include_directive : require
#include "frame.glsl"

layout(location = 0) in vec3 position;
layout(location = 1) in vec3 normal;
layout(location = 2) in vec3 albedo;
layout(location = 0) out vec3 o_world;
layout(location = 1) out vec3 o_normal;
layout(location = 2) out vec3 o_albedo;

void main() {
    o_world = position;
    o_normal = normal;
    o_albedo = albedo;
    gl_Position = frame.view_proj * vec4(position, 1.0);
}

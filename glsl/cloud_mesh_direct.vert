#version 450
// Cloud meshes whose triangles need no tessellation from this camera (every edge's level would be
// 1: vkclouds/renderer/passes.py decides per object): each welded vertex displaced once, by the
// function the tessellated path moves its corners with (glsl/include/mesh.glsl), so the surface
// is the one the tessellated pipeline draws at level 1.
#extension GL_GOOGLE_include_directive : require
#include "frame.glsl"
#include "mesh.glsl"
#include "mesh_shade.glsl"

layout(location = 0) in vec3 position;
layout(location = 1) in vec3 normal;
layout(location = 2) in vec2 share;  // share of clouds.displacement, edge spacing (m)
layout(location = 0) out vec3 e_world;
layout(location = 1) out vec3 e_base;
layout(location = 2) out vec3 e_normal;
layout(location = 3) out vec4 e_sea;  // the sea's light normal and occlusion here (mesh_shade.glsl)
layout(location = 4) out vec2 e_blend;  // the sea's share of the light, the fog
layout(location = 5) out vec4 e_light;  // the first layer's bend and log occlusion (mesh_shade.glsl)

void main() {
    vec3 n = normalize(normal);
    float dist = distance(position, frame.camera_pos);
    vec3 q = position + n * mesh_height(position, dist, mesh_cell(dist, share.y), share.x);
    e_world = q;
    e_base = position;
    e_normal = n;
    mesh_surroundings(q, e_sea, e_blend);
    e_light = mesh_vertex_light(e_base, e_normal, distance(q, frame.camera_pos));
    gl_Position = frame.view_proj * vec4(q, 1.0);
}

#version 450
// The bake (vkclouds bake-mesh): the cloud material's displacement of given welded points
// (glsl/include/mesh.glsl, as the tessellated pipeline draws them), with the occlusion at each,
// for engines that do not run these shaders. In: MESH_STRIDE floats a point
// (position, smooth normal, share, edge spacing); out: the displaced position and the layers' occlusion (the
// baked normals are the displaced mesh's own, made on the host: vkclouds/bake.py).
#extension GL_GOOGLE_include_directive : require
#include "frame.glsl"
#include "mesh.glsl"

layout(local_size_x = BAKE_GROUP) in;
layout(std430, set = 0, binding = POINTS_BINDING) readonly buffer Points { float points[]; };
layout(std430, set = 0, binding = BAKED_BINDING) writeonly buffer Baked { vec4 baked[]; };  // xyz: the displaced point, w: the occlusion
layout(push_constant) uniform Push { BakePush pc; };  // (glsl/include/cloud_contract.glsl)

float layer_occlusion(int i, vec3 p) {
    float x = max(noise_tiled(i, noise_coord(i, p)), 1e-4);
    return 2.0 * (x - 1.0) / (x + 1.0) / frame.layers[i].x;
}

void main() {
    uint i = gl_GlobalInvocationID.x;
    if (i >= pc.count) return;
    uint o = i * uint(MESH_STRIDE);
    vec3 p = vec3(points[o], points[o + 1u], points[o + 2u]);
    vec3 n = normalize(vec3(points[o + 3u], points[o + 4u], points[o + 5u]));
    float share = points[o + 6u];
    // no camera: every layer the baked mesh's own edges carry (dist 0: no pixel limit)
    float h = mesh_height(p, 0.0, points[o + 7u], share);
    float log_occ = layer_occlusion(0, p);
    if (LAYER_COUNT > 1) log_occ += layer_occlusion(1, p);
    if (LAYER_COUNT > 2) log_occ += layer_occlusion(2, p);
    if (LAYER_COUNT > 3) log_occ += layer_occlusion(3, p);
    baked[i] = vec4(p + n * h, exp(log_occ));
}

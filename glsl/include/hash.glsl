// Integer hash for feature points (PCG3D, Jarzynski & Olano 2020): bit-exact on every device,
// unlike fract(sin()), so one seed gives one volume on lavapipe and on any GPU.
#ifndef VKCLOUDS_HASH_GLSL
#define VKCLOUDS_HASH_GLSL

uvec3 pcg3d(uvec3 v) {
    v = v * 1664525u + 1013904223u;
    v.x += v.y * v.z;
    v.y += v.z * v.x;
    v.z += v.x * v.y;
    v ^= v >> 16u;
    v.x += v.y * v.z;
    v.y += v.z * v.x;
    v.z += v.x * v.y;
    return v;
}

// Feature-point offset in [0,1)^3 of a wrapped cell index: 24 hash bits per axis, exact in float.
vec3 feature_offset(uvec3 wrapped_cell, uvec3 key) {
    return vec3(pcg3d(wrapped_cell + key) >> 8u) * (1.0 / 16777216.0);
}

#endif

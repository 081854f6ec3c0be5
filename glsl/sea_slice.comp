#version 450
// The sea's planes of the noise, once a frame before the render pass (vkclouds/renderer/clouds.py):
// every layer, and the coverage field, is looked up on the undisplaced plane (glsl/include/sea.glsl),
// where the volume coordinate along y is the same for every point (the low fields: FIELD_PLANE). A trilinear sample there is
// a bilinear sample of that plane (the two y layers around the coordinate, blended), so the
// vertices and fragments take 4 texels of a plane instead of 8 of the volume. Array layer k of
// the image holds noise layer k (0..3), layer 4 the coverage field.
#extension GL_GOOGLE_include_directive : require
#include "frame.glsl"

layout(local_size_x = SLICE_GROUP, local_size_y = SLICE_GROUP) in;
layout(set = 0, binding = PLANES_BINDING, rgba16f) uniform writeonly image2DArray slices;
layout(set = 0, binding = HEIGHTS_BINDING) uniform writeonly image2DArray heights;  // r16f: the first channel alone

void main() {
    ivec3 size = textureSize(noise_volume, 0);
    ivec3 id = ivec3(gl_GlobalInvocationID);
    if (id.x >= size.x || id.y >= size.z) return;
    // the plane's coordinate along y, in texels from the first texel's centre: a layer's at the
    // plane height and the frame's time, the coverage's a fixed one of its own
    float along = id.z < 4 ? noise_coord(min(id.z, 3), vec3(0.0, frame.plane_height, 0.0)).y : FIELD_PLANE;
    float v = along * float(size.y) - 0.5;
    float below = floor(v);
    int y0 = int(mod(below, float(size.y)));
    int y1 = (y0 + 1) % size.y;
    vec4 a = texelFetch(noise_volume, ivec3(id.x, y0, id.y), 0);
    vec4 b = texelFetch(noise_volume, ivec3(id.x, y1, id.y), 0);
    vec4 plane = mix(a, b, v - below);
    imageStore(slices, id, plane);
    imageStore(heights, id, plane.rrrr);
}

#version 450
// The first layer's plane of the sea's noise, once a frame before the render pass
// (vkclouds/render/clouds.py): the far rings' fragments look the first layer up at the
// undisplaced plane (layer_shading in glsl/include/sea.glsl), where the volume coordinate along
// y is the same for every point. A trilinear sample there is a bilinear sample of this slice
// (the two y layers around that coordinate, blended), so the fragments take 4 texels instead of
// 8: on lavapipe the lookup is the dearest part of the far rings' light.
#extension GL_GOOGLE_include_directive : require
#include "frame.glsl"

layout(local_size_x = 8, local_size_y = 8) in;
layout(set = 0, binding = 2, rgba16f) uniform writeonly image2D slice;

void main() {
    ivec3 size = textureSize(noise_volume, 0);
    ivec2 xz = ivec2(gl_GlobalInvocationID.xy);
    if (xz.x >= size.x || xz.y >= size.z) return;
    // layer_shading's coordinate along y, in texels from the first texel's centre
    float v = (frame.plane_height * 0.01 * frame.tiling.y * frame.layers[0].x + frame.time * frame.scroll.y) * float(size.y) - 0.5;
    float below = floor(v);
    int y0 = int(mod(below, float(size.y)));
    int y1 = (y0 + 1) % size.y;
    vec4 a = texelFetch(noise_volume, ivec3(xz.x, y0, xz.y), 0);
    vec4 b = texelFetch(noise_volume, ivec3(xz.x, y1, xz.y), 0);
    imageStore(slice, xz, mix(a, b, v - below));
}

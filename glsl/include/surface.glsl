// The sea's surface buffer (the deferred path, vkclouds/renderer/passes.py: SeaPass, LightPass):
// the geometry pass writes each sample's SeaFragment into two RGBA32UI attachments, the light
// pass reads them back and lights each pixel once. Packed to 32 bytes a sample:
// - first: the plane point's x and z (float32: kilometres from the origin keep millimetres),
//   then the height and the fog amount, the rim fade and the share carried (half floats);
// - second: the light's and the relief's layer weights (8 bits each, the relief's signed: a weight's step of 1/255
//   moves the light far less than a level of the output), the formations' bend (half floats),
//   and the formations' sun (15 bits), valley occlusion (14 bits) and three flags.
// A cleared sample (all zero) has no SURFACE_SEA flag: nothing of the sea is there.
#ifndef VKCLOUDS_SURFACE_GLSL
#define VKCLOUDS_SURFACE_GLSL

#include "sea_pixel.glsl"

const uint SURFACE_SEA = 1u;  // the sea is at this sample
const uint SURFACE_PARALLAX = 2u;  // its level leaves detail out (sea_pixel's ``parallax``)
const uint SURFACE_UNDERSIDE = 4u;  // seen from below

void surface_pack(SeaFragment f, uint flags, out uvec4 a, out uvec4 b) {
    a = uvec4(floatBitsToUint(f.plane.x), floatBitsToUint(f.plane.y), packHalf2x16(vec2(f.plane.z, f.fog.x)), packHalf2x16(vec2(f.fog.y, f.shade.z)));
    uint sun = uint(round(clamp(f.shade.x, 0.0, 1.0) * 32767.0));
    uint valley = uint(round(clamp(f.shade.y, 0.0, 1.0) * 16383.0));
    b = uvec4(packUnorm4x8(f.weights), packSnorm4x8(f.left), packHalf2x16(f.fields), (sun << 17) | (valley << 3) | (flags & 7u));
}

uint surface_flags(uvec4 b) {
    return b.w & 7u;
}

SeaFragment surface_unpack(uvec4 a, uvec4 b) {
    SeaFragment f;
    vec2 hf = unpackHalf2x16(a.z), rc = unpackHalf2x16(a.w);
    f.plane = vec3(uintBitsToFloat(a.x), uintBitsToFloat(a.y), hf.x);
    f.fog = vec2(hf.y, rc.x);
    f.weights = unpackUnorm4x8(b.x);
    f.left = unpackSnorm4x8(b.y);
    f.fields = unpackHalf2x16(b.z);
    f.shade = vec3(float(b.w >> 17) / 32767.0, float((b.w >> 3) & 16383u) / 16383.0, rc.y);
    return f;
}

#endif

#version 450
// Cloud sea fragments of the deferred path's geometry pass: no light here, only what the light
// pass needs of the fragment (glsl/include/surface.glsl), written into the surface buffer (the
// geometry pass's attachments 1 and 2; its colour, attachment 0, is the world objects' and the
// sky's). glsl/sea_light.frag lights each pixel from it once, with the function that lights the
// forward path's fragments (glsl/include/sea_pixel.glsl).
#extension GL_GOOGLE_include_directive : require
#include "frame.glsl"
#include "surface.glsl"

layout(location = 0) in vec3 e_plane;  // the plane point (x, z) and the drawn height above it
layout(location = 1) in vec2 e_fog;
layout(location = 2) in vec4 e_weights;  // the layers' weights in the light (sea.glsl), from the vertices
layout(location = 3) in vec4 e_left;  // ... and in the relief the level leaves out
layout(location = 4) in vec2 e_fields;  // the formations' bend (sea.glsl: formation_at)
layout(location = 5) in vec3 e_shade;  // the sun that reaches the formations, their valley occlusion, the share carried
layout(location = 1) out uvec4 surface_a;
layout(location = 2) out uvec4 surface_b;

// as glsl/clouds.frag's: the far patches and the rings light where the view ray meets the finest surface
layout(constant_id = PARALLAX_ID) const bool PARALLAX = false;

void main() {
    uint flags = SURFACE_SEA | (PARALLAX ? SURFACE_PARALLAX : 0u) | (gl_FrontFacing != (frame.mirrored > 0.5) ? SURFACE_UNDERSIDE : 0u);
    surface_pack(SeaFragment(e_plane, e_fog, e_weights, e_left, e_fields, e_shade), flags, surface_a, surface_b);
}

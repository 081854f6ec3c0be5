// The light of one pixel of the cloud sea from what its fragment interpolated (the varyings of
// glsl/clouds_ring.vert and the others): the forward path's fragments (glsl/clouds.frag) and the
// light pass (glsl/sea_light.frag, from the surface buffer) both call it, so the two paths
// light a point alike.
#ifndef VKCLOUDS_SEA_PIXEL_GLSL
#define VKCLOUDS_SEA_PIXEL_GLSL

#include "sea_shade.glsl"

// What a fragment of the sea carries to its light: the plane point (x, z) and the drawn height
// above it, the fog, the layers' weights in the light and in the relief the level leaves out,
// the formations' bend, the formations' sun, valley occlusion and share carried.
struct SeaFragment {
    vec3 plane;
    vec2 fog;
    vec4 weights;
    vec4 left;
    vec2 fields;
    vec3 shade;
};

// ``parallax``: the fragment's level leaves detail out, so the point lit is where the view ray
// meets the finest surface (lit_point: the far patches and the rings); ``underside``: the sea
// seen from below, lit from beneath.
vec3 sea_pixel(SeaFragment f, bool parallax, bool underside) {
    vec2 bend;
    float occ;
    vec2 xz = parallax ? lit_point(f.plane.xy, f.plane.z, f.left) : f.plane.xy;
    sea_shading(xz, f.weights, bend, occ);
    // (the tessellated patches' cells carry all of the formations' light)
    vec3 form = parallax ? formation_light(xz, f.fields, f.shade) : vec3(f.fields, f.shade.y);
    vec3 n = bent_normal(bend + form.xy);
    if (underside) n.y = -n.y;
    return sea_light(n, occ * form.z, f.fog, f.shade.x) * frame.exposure;
}

#endif

#version 450
// Cloud sea fragments of the forward path (the AOVs, the flat baseline, a renderer without the
// deferred path): the light of glsl/include/sea_pixel.glsl at the plane point where the
// fragment's view ray meets the finest surface (lit_point, sea_shading: the same for every level
// of the sea), mirrored for the underside where the camera looks at the sea from below. The
// deferred path's geometry pass writes the same inputs into the surface buffer instead
// (glsl/clouds_surface.frag), and glsl/sea_light.frag lights them once a pixel.
#extension GL_GOOGLE_include_directive : require
#define TAPS_MAY_SKIP  // a fragment stage: the aperiodic lookup taps only the hexagons it needs (glsl/include/tiles.glsl)
#include "frame.glsl"
#include "sea_pixel.glsl"
#include "aov.glsl"

layout(location = 0) in vec3 e_plane;  // the plane point (x, z) and the drawn height above it
layout(location = 1) in vec2 e_fog;
layout(location = 2) in vec4 e_weights;  // the layers' weights in the light (sea.glsl), from the vertices
layout(location = 3) in vec4 e_left;  // ... and in the relief the level leaves out
layout(location = 4) in vec2 e_fields;  // the formations' bend (sea.glsl: formation_at)
layout(location = 5) in vec3 e_shade;  // the sun that reaches the formations, their valley occlusion, the share carried
layout(location = 0) out vec4 color;

// The far patches' and the rings' pipelines (vkclouds/renderer/clouds.py): their triangles, or
// their cells, leave out detail of the layers, so their fragments light the point where the view
// ray meets the finest surface (lit_point); the tessellated patches carry it all, and their
// fragments light their own point.
layout(constant_id = PARALLAX_ID) const bool PARALLAX = false;

void main() {
    if (AOV != 0) {
        // the drawn point; the top side of the surface is a back face (a front face where the
        // camera's axes are mirrored), so an underside seen gets the normal away from the camera
        vec3 p = vec3(e_plane.x, frame.plane_height + e_plane.z, e_plane.y);
        bool top = gl_FrontFacing == (frame.mirrored > 0.5);
        color = aov_value(p, top ? facing_normal(p) : -facing_normal(p), vec4(1.0, 0.0, 0.0, 0.0));
        return;
    }
    SeaFragment f = SeaFragment(e_plane, e_fog, e_weights, e_left, e_fields, e_shade);
    // seen from below (a back face; a front face where the camera's axes are mirrored): the
    // underside, lit from beneath
    color = vec4(sea_pixel(f, PARALLAX, gl_FrontFacing != (frame.mirrored > 0.5)), 1.0);
}

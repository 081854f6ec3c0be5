// What a cloud mesh's vertex takes from the sea and the fog (glsl/cloud_mesh.tese,
// glsl/cloud_mesh_direct.vert), interpolated for the fragments (glsl/cloud_mesh.frag): they vary
// over metres, and per pixel their taps cost lavapipe more than the rest of the mesh.
#ifndef VKCLOUDS_MESH_SHADE_GLSL
#define VKCLOUDS_MESH_SHADE_GLSL

#include "sea_shade.glsl"

// The objects' fog estimate beyond the drawn sea (glsl/objects.frag says why it is a constant).
layout(constant_id = FOG_BEYOND_ID) const bool FOG_BEYOND = true;

// At the displaced point ``q``: ``sea`` the sea's light normal there (xyz) and its occlusion (w);
// ``blend`` how far the sea's light takes over (x: 1 at the sea's surface, 0 from frame.fog_band
// above it, so a puff sitting in the sea has no seam at its waterline) and the fog (y).
void mesh_surroundings(vec3 q, out vec4 sea, out vec2 blend) {
    vec2 xz = q.xz;
    float dist = distance(q, frame.camera_pos);
    float cover = coverage_at(xz);
    float surface = frame.plane_height + sea_height(xz, dist, 1.0, cover);
    vec2 bend;
    float occ;
    sea_shading(xz, light_weights(xz, cover), bend, occ);
    sea = vec4(bent_normal(bend), occ);
    blend = vec2(1.0 - smoothstep(0.0, max(frame.fog_band, 1e-3), q.y - surface), fog_amount(q, FOG_BEYOND));
}

#endif

// What a cloud mesh's vertex takes from the sea and the fog (glsl/cloud_mesh.tese,
// glsl/cloud_mesh_direct.vert), interpolated for the fragments (glsl/cloud_mesh.frag): they vary
// over metres, and per pixel their taps cost lavapipe more than the rest of the mesh.
#ifndef VKCLOUDS_MESH_SHADE_GLSL
#define VKCLOUDS_MESH_SHADE_GLSL

#include "sea_shade.glsl"

// The objects' fog estimate beyond the drawn sea (glsl/objects.frag says why it is a constant).
layout(constant_id = FOG_BEYOND_ID) const bool FOG_BEYOND = true;

// Noise layer ``i``'s four channels at its volume coordinate ``c``: the noise, its differences
// along u, -w and v; hex-tiled with clouds.aperiodic as noise_tiled (the u, -w slopes turned back
// from each hexagon's turn).
vec4 volume_one(int i, vec3 c, ivec2 id, float w) {
    vec4 hex = tile_warp(id, uint(i));
    vec2 at = tile_uv(c.xz, hex);
    vec4 s = textureLod(noise_volume, vec3(at.x, c.y, at.y), 0.0);
    return w * vec4(s.r - frame.noise_mean, tile_slope(s.gb, hex), s.a);
}

// (``need``: the weight the caller gives it; the hexagons tile_taps says, glsl/include/tiles.glsl)
vec4 volume_tap(int i, vec3 c, float need) {
    if (!APERIODIC) return textureLod(noise_volume, c, 0.0);
    Tiles t = tiles_at(c.xz);
#ifdef TAPS_MAY_SKIP
    vec4 sum = vec4(0.0);
    int n = tile_taps(t, need);
    for (int k = 0; k < n; ++k) sum += volume_one(i, c, tile_id(t, k), t.w[k]);
#else
    vec4 sum = volume_one(i, c, t.id0, t.w.x) + volume_one(i, c, t.id1, t.w.y) + volume_one(i, c, t.id2, t.w.z);
#endif
    return vec4(frame.noise_mean, 0.0, 0.0, 0.0) + sum;
}

// One layer's share of the light at the welded point ``p`` with normal ``n``, weight ``w``: the
// volume's differences along u, -w (g, b: the sea's) and v (a; one TANGENT_STEP of the volume
// there, rescaled to the world step of the others) give the noise's gradient, whose part along
// the surface bends the normal; occlusion as the sea's.
void mesh_layer_light(int i, vec3 p, vec3 n, float w, inout vec3 bend, inout float log_occ) {
    vec4 layer = frame.layers[i];
    vec4 warp = frame.layer_warp[i];
    vec4 s = volume_tap(i, noise_coord(i, p), w);
    vec2 b = vec2(warp.x * s.g - warp.y * s.b, warp.y * s.g + warp.x * s.b);
    vec3 v = T * b.x + B * b.y + N * (s.a * frame.tiling.y / frame.tiling.x);  // minus the gradient, times the step
    bend += (v - dot(v, n) * n) * (layer.z / layer.x * w);
    float x = max(mix(frame.noise_mean, s.r, w), 1e-4);
    log_occ += 2.0 * (x - 1.0) / (x + 1.0) / layer.x;
}

// A mesh drawn in triangles of a few pixels (vkclouds/renderer/passes.py chooses it per object):
// every layer's light from the vertices, which there is the light of every few pixels.
layout(constant_id = VERTEX_LIGHT_ID) const bool VERTEX_LIGHT = false;

// The bend and log occlusion at the welded point ``p`` with normal ``n`` from a vertex: the first
// layer's (its features are at least three edges across wherever the geometry carries them: the
// level of detail's choice, so they interpolate smoothly), and with VERTEX_LIGHT every layer's.
vec4 mesh_vertex_light(vec3 p, vec3 n, float dist) {
    vec3 bend = vec3(0.0);
    float log_occ = 0.0;
    mesh_layer_light(0, p, n, band_px_weight(frame.layers[0].w, dist, LIGHT_BAND), bend, log_occ);
    if (VERTEX_LIGHT) {
        if (LAYER_COUNT > 1) mesh_layer_light(1, p, n, band_px_weight(frame.layers[1].w, dist, LIGHT_BAND), bend, log_occ);
        if (LAYER_COUNT > 2) mesh_layer_light(2, p, n, band_px_weight(frame.layers[2].w, dist, LIGHT_BAND), bend, log_occ);
        if (LAYER_COUNT > 3) mesh_layer_light(3, p, n, band_px_weight(frame.layers[3].w, dist, LIGHT_BAND), bend, log_occ);
    }
    return vec4(bend, log_occ);
}

// At the displaced point ``q``: ``sea`` the sea's light normal there (xyz) and its occlusion (w);
// ``blend`` how far the sea's light takes over (x: 1 at the sea's surface, 0 from frame.fog_band
// above it, so a puff sitting in the sea has no seam at its waterline) and the fog (y).
void mesh_surroundings(vec3 q, out vec4 sea, out vec2 blend) {
    vec2 xz = q.xz;
    float dist = distance(q, frame.camera_pos);
    Fields f = fields_at(xz, false);
    float surface = frame.plane_height + sea_height(xz, dist, 1.0, f);
    vec2 bend;
    float occ;
    sea_shading(xz, light_weights(xz, f), bend, occ);
    sea = vec4(bent_normal(bend + f.form.yz), occ * f.shade.y);
    blend = vec2(1.0 - smoothstep(0.0, max(frame.fog_band, 1e-3), q.y - surface), fog_amount(q, FOG_BEYOND));
}

#endif

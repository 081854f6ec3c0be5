// The cloud material on world meshes (vkclouds/scene/meshes.py welds them), shared by the
// tessellated pipeline (glsl/cloud_mesh.*) and the bake (glsl/mesh_bake.comp), so a baked mesh
// is the drawn one:
// - each layer moves a point along the welded smooth normal by its noise, sampled in the
//   volume at the undisplaced world point (aperiodic with clouds.aperiodic: noise_tiled; the
//   seed's push in by the mean, out by the sample);
// - every copy of a point (a UV seam, a split normal) is one welded vertex, and a point on a
//   patch edge is computed from that edge's two ends in one order (mesh_edge_point), so the
//   triangles on either side of an edge move its points identically: no crack can open;
// - the heights are an exact trilinear filter of the volume's texels (texelFetch): the same
//   numbers on any device and in the numpy reference, where a sampler's filter weights are
//   rounded to the device's sub-texel precision.
#ifndef VKCLOUDS_MESH_GLSL
#define VKCLOUDS_MESH_GLSL

#include "tiles.glsl"

// The first channel of the volume at volume coordinate ``c`` (periods), trilinear over texel
// centres, repeating.
float noise_exact(vec3 c) {
    ivec3 size = textureSize(noise_volume, 0);
    vec3 t = fract(c) * vec3(size) - 0.5;
    vec3 below = floor(t);
    vec3 f = t - below;
    ivec3 i0 = (ivec3(below) + size) % size;
    ivec3 i1 = (i0 + 1) % size;
    float c000 = texelFetch(noise_volume, ivec3(i0.x, i0.y, i0.z), 0).r;
    float c100 = texelFetch(noise_volume, ivec3(i1.x, i0.y, i0.z), 0).r;
    float c010 = texelFetch(noise_volume, ivec3(i0.x, i1.y, i0.z), 0).r;
    float c110 = texelFetch(noise_volume, ivec3(i1.x, i1.y, i0.z), 0).r;
    float c001 = texelFetch(noise_volume, ivec3(i0.x, i0.y, i1.z), 0).r;
    float c101 = texelFetch(noise_volume, ivec3(i1.x, i0.y, i1.z), 0).r;
    float c011 = texelFetch(noise_volume, ivec3(i0.x, i1.y, i1.z), 0).r;
    float c111 = texelFetch(noise_volume, ivec3(i1.x, i1.y, i1.z), 0).r;
    float x00 = c000 + (c100 - c000) * f.x, x10 = c010 + (c110 - c010) * f.x;
    float x01 = c001 + (c101 - c001) * f.x, x11 = c011 + (c111 - c011) * f.x;
    float y0 = x00 + (x10 - x00) * f.y, y1 = x01 + (x11 - x01) * f.y;
    return y0 + (y1 - y0) * f.z;
}

// Noise layer ``i``'s first channel at its volume coordinate ``c`` (noise_coord): exact taps,
// hex-tiled with clouds.aperiodic (glsl/include/tiles.glsl, in the volume's x, z: the sea's plane).
float noise_one(int i, vec3 c, ivec2 id, float w) {
    vec2 at = tile_uv(c.xz, tile_warp(id, uint(i)));
    return w * (noise_exact(vec3(at.x, c.y, at.y)) - frame.noise_mean);
}

float noise_tiled(int i, vec3 c) {
    if (!APERIODIC) return noise_exact(c);
    Tiles t = tiles_at(c.xz);  // (vertex, tessellation and compute stages: all three hexagons, tile_taps)
    return frame.noise_mean + (noise_one(i, c, t.id0, t.w.x) + noise_one(i, c, t.id1, t.w.y) + noise_one(i, c, t.id2, t.w.z));
}

// A layer's weight in the displacement of a point ``dist`` m from the camera whose patch edges
// are about ``cell`` m long: the sea's band limit (glsl/include/sea.glsl: band_weight), by the
// pixels its features project to and the edges that carry them.
float mesh_band(float feature, float dist, float cell) {
    float px = feature * frame.focal_px / max(dist, 1e-3);
    return min(smoothstep(frame.band_px, 2.0 * frame.band_px, px), smoothstep(1.0, 2.0, feature / max(cell, 1e-6)));
}

float mesh_layer(int i, vec3 p, float dist, float cell) {
    vec4 layer = frame.layers[i];
    return (noise_tiled(i, noise_coord(i, p)) - frame.noise_mean) * mesh_band(layer.w, dist, cell) * layer.y / layer.x;
}

// How far the layers move the welded point ``p`` along its normal, times the object's ``share``
// of the displacement.
float mesh_height(vec3 p, float dist, float cell, float share) {
    // unrolled by hand, as the sea's (glsl/include/sea.glsl: sea_height)
    float h = mesh_layer(0, p, dist, cell);
    if (LAYER_COUNT > 1) h += mesh_layer(1, p, dist, cell);
    if (LAYER_COUNT > 2) h += mesh_layer(2, p, dist, cell);
    if (LAYER_COUNT > 3) h += mesh_layer(3, p, dist, cell);
    return h * share;
}

// Whether ``a`` comes before ``b`` (x, then y, then z): the order an edge's ends are taken in.
bool mesh_before(vec3 a, vec3 b) {
    if (a.x != b.x) return a.x < b.x;
    if (a.y != b.y) return a.y < b.y;
    return a.z < b.z;
}

// The point ``c`` of the way from ``a`` to ``b`` along an edge of ``level`` equal segments, the
// same for both directions: the segment index is rounded from ``c`` and the ends ordered.
vec3 mesh_edge_point(vec3 a, vec3 b, float c, float level) {
    bool flip = mesh_before(b, a);
    vec3 lo = flip ? b : a, hi = flip ? a : b;
    float k = round((flip ? 1.0 - c : c) * level);
    if (k <= 0.0) return lo;
    if (k >= level) return hi;
    precise vec3 q = lo + (hi - lo) * (k / level);
    return q;
}

// The tessellation level of an edge from ``a`` to ``b``: its length on screen over
// frame.edge_px (the sea's rule), symmetric in its ends so both triangles agree; at most
// MESH_MAX_LEVEL (llvmpipe drops a draw's tessellated vertices past 65,536: vkclouds/renderer/passes.py).
float mesh_edge_level(vec3 a, vec3 b) {
    vec3 mid = (a + b) * 0.5;
    float d = max(distance(mid, frame.camera_pos), 1e-3);
    float px = distance(a, b) * frame.focal_px / d;
    return clamp(ceil(px / frame.edge_px), 1.0, min(frame.max_level, MESH_MAX_LEVEL));
}

// Metres the tessellated edges are about at a point ``dist`` m from the camera whose mesh edges
// are ``spacing`` m (the band limit's cells): frame.edge_px on screen, but no longer than the
// mesh's own edges (level 1) and no shorter than MESH_MAX_LEVEL splits of them.
float mesh_cell(float dist, float spacing) {
    return clamp(frame.edge_px * max(dist, 1e-3) / frame.focal_px, spacing / MESH_MAX_LEVEL, spacing);
}

#endif

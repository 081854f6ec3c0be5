// The cloud sea's surface, shared by every stage that draws or estimates it (the tessellated
// 1 m level, its far triangles, the rings and the fog's estimate beyond the mesh), so that a point shared by two draws moves identically in both.
// - morph: a level's grid point slides onto the next level's grid with its Chebyshev distance
//   from the camera (vkclouds/scene/plane.py says why the band closes every seam);
// - band limit: a layer fades to the volume's mean where its features project below
//   frame.band_px pixels, or (for geometry) where the level's cells are too coarse to carry them;
// - the seed's displaceStuff, summed over the layers.
#ifndef VKCLOUDS_SEA_GLSL
#define VKCLOUDS_SEA_GLSL

const vec3 T = vec3(1.0, 0.0, 0.0);   // world tangent of the plane
const vec3 B = vec3(0.0, 0.0, -1.0);  // world binormal (T x B = N)
const vec3 N = vec3(0.0, 1.0, 0.0);

// 0 inside the band, 1 where the level is the next one's grid; ``morphs`` is 0 for the last level.
float morph_alpha(vec2 g, float cell, float morphs) {
    vec2 e = frame.camera_pos.xz;
    float d = max(abs(g.x - e.x), abs(g.y - e.y)) / cell;
    return morphs * clamp((d - frame.morph_start) / (frame.morph_end - frame.morph_start), 0.0, 1.0);
}

// A grid point of the odd row or column slides down onto its even neighbour: fully morphed, the
// fine cells are the coarse cell's two triangles and degenerate ones.
vec2 morph(vec2 g, float cell, float alpha) {
    vec2 odd = mod(round(g / cell), 2.0);
    return g - odd * cell * alpha;
}

// The weight of a layer with features ``feature`` metres apart, ``dist`` metres from the camera.
float band_px_weight(float feature, float dist) {
    float px = feature * frame.focal_px / max(dist, 1e-3);
    return smoothstep(frame.band_px, 2.0 * frame.band_px, px);
}

// ... and on a level whose cells are ``cell`` metres: a feature a cell is the least the geometry
// can carry;
float band_weight(float feature, float dist, float cell) {
    return min(band_px_weight(feature, dist), smoothstep(0.5, 1.0, feature / cell));
}

// ... and the light the vertices pass on wants two cells a feature: their normal bend is
// interpolated linearly across a cell, and a feature a cell shades as facets. (The first layer
// keeps band_weight: from the pixel level out the fragments take it over, see layer_shading.)
float shade_weight(float feature, float dist, float cell) {
    return min(band_px_weight(feature, dist), smoothstep(1.0, 2.0, feature / cell));
}

// The noise is looked up in world space and scrolled through time, so it moves *through* the
// surface; taps along the tangent and binormal bend the tangent-space normal; occlusion darkens
// the crevices; the point is pushed in by the volume's measured mean and out by the sample,
// along the new normal. ``p`` is the undisplaced point on the plane, on a level of ``cell`` m;
// ``bend`` and ``occlusion`` are what the shading takes from the vertex (with PIXEL_NOISE, all
// but the first layer's: the fragment shader adds that one, see layer_shading).
// One layer of sea_point (and the frame's state it carries along the chain).
void sea_layer(int i, inout vec3 p, float cell, float dist, inout vec3 local_normal, inout vec2 bend, inout float occlusion,
               inout vec3 first) {
    vec4 layer = frame.layers[i];
    float w = band_weight(layer.w, dist, cell);
    vec3 uvw = p * 0.01 * frame.tiling * layer.x + frame.time * frame.scroll;
    // r: the noise; g, b: its differences to the taps 0.05 along T and B (sea_texels in
    // vkclouds/noise/volume.py), so one tap a layer instead of three
    vec3 s = textureLod(noise_volume, uvw, 0.0).rgb;
    float inv_tile = 1.0 / layer.x;
    vec2 b = s.gb * (layer.z * inv_tile);
    local_normal.xy += b * w;
    // no branches in the vertex stages: llvmpipe (Mesa 22.3) leaks native memory on every draw
    // of a vertex-stage shader with control flow it does not flatten (tests/test_memory.py)
    float is_first = float(i == 0);
    float ws = mix(shade_weight(layer.w, dist, cell), w, is_first);
    b *= ws;
    float occ = pow(max(mix(frame.noise_mean, s.r, ws), 1e-4), inv_tile);
    // with PIXEL_NOISE the first layer's share goes to ``first``: the fragment shader blends it
    // with its own lookup
    float apart = float(PIXEL_NOISE) * is_first;
    first = mix(first, vec3(b, occ), apart);
    bend += b * (1.0 - apart);
    occlusion *= mix(occ, 1.0, apart);
    vec3 normal = normalize(T * local_normal.x + B * local_normal.y + N * local_normal.z);
    p += normal * ((s.r - frame.noise_mean) * w * layer.y * inv_tile);
}

// With PIXEL_NOISE, ``first`` gets the first layer's bend and occlusion factor, and ``bend`` and
// ``occlusion`` hold the others only.
void sea_point(inout vec3 p, float cell, out vec2 bend, out float occlusion, out vec3 first) {
    vec3 local_normal = vec3(0.0, 0.0, 1.0);
    first = vec3(0.0, 0.0, 1.0);
    bend = vec2(0.0);
    occlusion = 1.0;
    float dist = distance(p, frame.camera_pos);
    // unrolled by hand: LLVM does not unroll a loop body this size, and llvmpipe (Mesa 22.3)
    // leaks native memory on every draw of a vertex-stage loop it cannot unroll
    // (tests/test_memory.py); LAYER_COUNT is a specialisation constant, so the guards fold away
    sea_layer(0, p, cell, dist, local_normal, bend, occlusion, first);
    if (LAYER_COUNT > 1) sea_layer(1, p, cell, dist, local_normal, bend, occlusion, first);
    if (LAYER_COUNT > 2) sea_layer(2, p, cell, dist, local_normal, bend, occlusion, first);
    if (LAYER_COUNT > 3) sea_layer(3, p, cell, dist, local_normal, bend, occlusion, first);
}

// The first layer's share of the shading at the undisplaced point ``p``, band-limited by the
// pixel footprint only (the far rings' fragments; the first layer's taps are at ``p`` itself,
// so this is exactly what a vertex there would have added), blended with the vertices' (``first``)
// by ``k``: 0 on the pixel level's inner edge, like the level inside it, 1 once its cells have
// grown too coarse, so the light is continuous where a re-snap hands cells over.
// The first layer's plane of the volume, baked each frame by glsl/sea_slice.comp (the far rings'
// fragments only).
layout(set = 0, binding = 2) uniform sampler2D sea_slice;

void layer_shading(vec3 p, vec3 first, float k, inout vec2 bend, inout float occlusion) {
    vec4 layer = frame.layers[0];
    float w = band_px_weight(layer.w, distance(p, frame.camera_pos));
    // where the vertices' share is all (k = 0: the pixel level's inner part) or the layer has
    // faded out (w = 0), the lookup changes nothing: (the mean, no bend) gives the same light,
    // so a GPU's fragments skip it there (a fragment-stage branch; the vertex stages have none,
    // and lavapipe runs it masked)
    vec3 s = vec3(frame.noise_mean, 0.0, 0.0);
    // p is on the plane, so the volume's trilinear sample there is the slice's bilinear one
    vec3 uvw = p * 0.01 * frame.tiling * layer.x + frame.time * frame.scroll;
    if (k * w > 0.0) s = textureLod(sea_slice, uvw.xz, 0.0).rgb;
    float inv_tile = 1.0 / layer.x;
    bend += mix(first.xy, s.gb * (layer.z * inv_tile * w), k);
    occlusion *= mix(first.z, pow(max(mix(frame.noise_mean, s.r, w), 1e-4), inv_tile), k);
}

vec3 bent_normal(vec2 bend) {
    return normalize(T * bend.x + B * bend.y + N);
}

// A level's grid point ``g`` (world x, z) -> the displaced point; ``plane`` the undisplaced
// (morphed) x, z; the shading's bend and occlusion.
// ``level``: the level's number; ``pixel`` gets the blend of layer_shading.
vec3 sea_vertex(vec2 g, float cell, float morphs, float level, out vec2 plane, out vec2 bend, out float occlusion,
                out vec3 first, out float pixel) {
    float alpha = morph_alpha(g, cell, morphs);
    plane = morph(g, cell, alpha);
    vec3 p = vec3(plane.x, frame.plane_height, plane.y);
    sea_point(p, cell * exp2(alpha), bend, occlusion, first);
    // the pixel level hands over from the vertices' light to its own over the first half of its
    // morph band (where its cells still carry most of the first layer); beyond it, all its own
    float beyond = step(frame.pixel_level + 0.5, level);
    float at = step(frame.pixel_level - 0.5, level) - beyond;
    pixel = beyond + at * smoothstep(0.0, 0.5, alpha);
    return p;
}

#endif

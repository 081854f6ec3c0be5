// The cloud sea's surface, shared by every stage that draws, lights or estimates it (the
// tessellated 1 m level, its far triangles, the rings, their fragments and the fog's estimate
// beyond the mesh), so that a point shared by two draws moves identically in both and every
// level is lit by the same function of the point on the plane:
// - a height field: each layer moves the plane point straight up or down by its noise, so the
//   surface is a graph over the plane and cannot fold over itself at any tessellation; the
//   puffy look comes from the light, whose normal the noise bends as in the seed's displaceStuff;
// - the light is the fragments' own, from the point on the plane they cover, band-limited by
//   their footprint alone: it does not depend on the level, its cells or its tessellation;
// - morph: a level's grid point slides onto the next level's grid with its Chebyshev distance
//   from the camera (vkclouds/scene/plane.py says why the band closes every seam);
// - band limit: for the geometry a layer fades to the volume's mean where its features project
//   below frame.band_px pixels or where the level's cells are too coarse to carry them;
// - no repetition: every layer is looked up rotated and offset (frame.layer_warp), so no
//   period of one lines up with another's or with the axes, and a coverage field kilometres
//   across calms the sea into clearings and back.
// The layers' noise is read from per-frame planes of the volume (glsl/sea_slice.comp): the
// lookup point is always on the plane, where a trilinear sample is a bilinear one of a plane.
#ifndef VKCLOUDS_SEA_GLSL
#define VKCLOUDS_SEA_GLSL

#include "tiles.glsl"

const vec3 T = vec3(1.0, 0.0, 0.0);   // world tangent of the plane
const vec3 B = vec3(0.0, 0.0, -1.0);  // world binormal (T x B = N)
const vec3 N = vec3(0.0, 1.0, 0.0);

// The frame's planes of the noise, one array layer each: the layers 0..3, then the coverage field
// (SEA_SLICES, glsl/include/cloud_contract.glsl); r: the noise, g, b: its differences along the
// tangent and binormal.
layout(set = 0, binding = PLANES_BINDING) uniform sampler2DArray sea_slices;
// ... and their first channel alone: what the heights need, at a quarter of the filtering
layout(set = 0, binding = HEIGHTS_BINDING) uniform sampler2DArray sea_heights;

// How far the point ``p`` is into a level's morph band: 0 inside it, 1 where the level is the
// next one's grid. The band is in half the next level's cells (vkclouds/scene/plane.py,
// morph_band); ``steps``: the doublings from this level's ``cell`` to the next one's (1 for a ring
// and for the 1 m plane before 2 m rings, 2 for the plane before 4 m ones, 0 for the last level).
float morph_t(vec2 p, float cell, float steps) {
    vec2 e = frame.camera_pos.xz;
    float d = max(abs(p.x - e.x), abs(p.y - e.y)) / (0.5 * cell * exp2(steps));
    return clamp((d - frame.morph_start) / (frame.morph_end - frame.morph_start), 0.0, 1.0);
}

// A level's grid point ``g`` slid towards the next level's grid: a point of an odd row or column
// slides down onto its even neighbour over the first half of the band; with two doublings, the
// points of the odd rows and columns of that coarser grid then slide onto theirs over the second
// half. ``alpha``: the doublings done (0 .. steps). Fully morphed, the fine cells are the coarse
// cell's two triangles and degenerate ones. The second slide is taken at the point the first one
// ends on, so that two points it has made one move as one (else the cell between them would turn
// over); that no point of a later slide overtakes its lower neighbour needs a band of a unit or
// more (plane_half).
vec2 morph(vec2 g, float cell, float steps, out float alpha) {
    vec2 odd = mod(round(g / cell), 2.0);
    vec2 even = g - odd * cell;
    float first = clamp(steps * morph_t(g, cell, steps), 0.0, 1.0);
    float second = clamp(steps * morph_t(even, cell, steps) - 1.0, 0.0, 1.0);
    alpha = first + second;
    return g - odd * cell * first - mod(round(even / (2.0 * cell)), 2.0) * (2.0 * cell) * second;
}

float morph_alpha(vec2 g, float cell, float steps) {
    float alpha;
    morph(g, cell, steps, alpha);
    return alpha;
}

// The weight of a layer with features ``feature`` metres apart, ``dist`` metres from the camera,
// fading out from ``lo`` x frame.band_px pixels to half that.
float band_px_weight(float feature, float dist, float lo) {
    float px = feature * frame.focal_px / max(dist, 1e-3);
    return smoothstep(lo * frame.band_px, 2.0 * lo * frame.band_px, px);
}

// ... and on a level whose cells are ``cell`` metres: two cells a feature are the least the
// geometry carries (at fewer, its heights alias into angular facets that the per-pixel light
// would show up; the light's lit_point makes up for what a level leaves out).
float band_weight(float feature, float dist, float cell) {
    return min(band_px_weight(feature, dist, 1.0), smoothstep(1.5, 3.0, feature / cell));
}

// Slice ``i``'s coordinate of the plane point ``xz``: scaled by the layer's tiling, rotated and
// offset by its warp (cos, sin, offset), scrolled through time.
vec2 slice_uv(int i, vec2 xz, vec2 scale) {
    vec4 warp = frame.layer_warp[i];
    vec2 q = xz * scale;
    return vec2(warp.x * q.x - warp.y * q.y, warp.y * q.x + warp.x * q.y) + warp.zw;
}

// Slice ``i`` at its plane coordinate ``uv``: r the noise, g, b its differences along the plane's
// u and -w; hex-tiled (glsl/include/tiles.glsl) with clouds.aperiodic (APERIODIC), the slopes through the same
// blend, turned back from each hexagon's turn.
// (hex_slice: slice ``i`` with ``salt``'s hexagons, its deviation from the mean and its slopes,
// for a caller that weighs it by ``need``: the hexagons tile_taps says, glsl/include/tiles.glsl)
vec3 hex_slice_one(int i, uint salt, vec2 uv, ivec2 id, float w) {
    vec4 hex = tile_warp(id, salt);
    vec3 s = textureLod(sea_slices, vec3(tile_uv(uv, hex), float(i)), 0.0).rgb;
    return w * vec3(s.r - frame.noise_mean, tile_slope(s.gb, hex));
}

vec3 hex_slice(int i, uint salt, vec2 uv, float need) {
    Tiles t = tiles_at(uv);
#ifdef TAPS_MAY_SKIP
    vec3 sum = vec3(0.0);
    int n = tile_taps(t, need);
    for (int k = 0; k < n; ++k) sum += hex_slice_one(i, salt, uv, tile_id(t, k), t.w[k]);
#else
    vec3 sum = hex_slice_one(i, salt, uv, t.id0, t.w.x) + hex_slice_one(i, salt, uv, t.id1, t.w.y) + hex_slice_one(i, salt, uv, t.id2, t.w.z);
#endif
    return sum;
}

vec3 slice_tap(int i, vec2 uv, float need) {
    if (!APERIODIC) return textureLod(sea_slices, vec3(uv, float(i)), 0.0).rgb;
    return vec3(frame.noise_mean, 0.0, 0.0) + hex_slice(i, uint(i), uv, need);
}

float height_one(int i, vec2 uv, ivec2 id, float w) {
    vec2 at = tile_uv(uv, tile_warp(id, uint(i)));
    return w * (textureLod(sea_heights, vec3(at, float(i)), 0.0).r - frame.noise_mean);
}

// ... its noise alone, from the heights' plane (a quarter of the filtering).
float height_tap(int i, vec2 uv, float need) {
    if (!APERIODIC) return textureLod(sea_heights, vec3(uv, float(i)), 0.0).r;
    Tiles t = tiles_at(uv);
#ifdef TAPS_MAY_SKIP
    float sum = 0.0;
    int n = tile_taps(t, need);
    for (int k = 0; k < n; ++k) sum += height_one(i, uv, tile_id(t, k), t.w[k]);
#else
    float sum = height_one(i, uv, t.id0, t.w.x) + height_one(i, uv, t.id1, t.w.y) + height_one(i, uv, t.id2, t.w.z);
#endif
    return frame.noise_mean + sum;
}

vec2 layer_uv(int i, vec2 xz) {
    return noise_coord(i, vec3(xz.x, 0.0, xz.y)).xz;
}

vec3 layer_tap(int i, vec2 xz, float need) {
    return slice_tap(i, layer_uv(i, xz), need);
}

// The weather map at the plane point ``xz``: where there are clouds (x: the share of the relief
// left) and how high the formations rise (y); 1, 1 without a map.
layout(set = 0, binding = WEATHER_BINDING) uniform sampler2D weather_map;
vec2 weather_at(vec2 xz) {
    if (!WEATHER) return vec2(1.0);
    vec2 uv = (xz - frame.weather.xy) * frame.weather.zw;
    // clamped: the edge texels' centres go on (the sampler repeats, for a tiled map)
    vec2 half_texel = 0.5 / vec2(textureSize(weather_map, 0));
    uv = mix(clamp(uv, half_texel, 1.0 - half_texel), uv, frame.weather_wrap);
    return textureLod(weather_map, uv, 0.0).rg;
}

// ---- The low fields: the coverage and the formations, both cut from the volume's
// FIELD_PLANE (slice COVERAGE_SLICE) and hex-tiled (glsl/include/tiles.glsl: the coverage with
// APERIODIC), so they do not repeat; each hashes its own hexagons (its ``salt``). They
// vary over hundreds of metres, so the sea's vertices take them and the fragments interpolate
// them.
const uint COVERAGE_SALT = 4u;
const uint FORMATION_SALT = 5u;

// The low field's deviation from the volume's mean (x) and its differences along u, -w (y, z:
// the volume's g, b) at its coordinate ``uv``, through the blend that keeps the variance.
vec3 field_tap(uint salt, vec2 uv, float need) {
    return hex_slice(COVERAGE_SLICE, salt, uv, need);
}

// How much of the layers' relief the coverage field leaves at ``xz``: 1 on open sea, down to
// 1 - frame.coverage.y in the clearings (frame.coverage: 1 / period, amount, edge, softness).
float coverage_at(vec2 xz) {
    vec2 uv = slice_uv(COVERAGE_SLICE, xz, frame.coverage.xx);
    float v = APERIODIC ? field_tap(COVERAGE_SALT, uv, 1.0).x : height_tap(COVERAGE_SLICE, uv, 1.0) - frame.noise_mean;
    float t = 0.5 + 0.5 * v / max(frame.noise_spread, 1e-4);
    return (1.0 - frame.coverage.y * (1.0 - smoothstep(frame.coverage.z - frame.coverage.w, frame.coverage.z + frame.coverage.w, t)));
}

// The formations at the plane point ``xz`` (``need``: the weight its caller gives them, for the
// hexagons' taps, glsl/include/tiles.glsl: tile_taps): their height (x, m; 0 on the heaps, down to
// -frame.fields.w, scaled by the weather map's height) and the normal bend of their slope (y, z), as sea_shading's.
vec3 formation_tap(vec2 xz, float need) {
    if (!FORMATIONS) return vec3(0.0);
    vec3 f = field_tap(FORMATION_SALT, xz * frame.fields.z + vec2(0.31, 0.77), need);
    // the field's deviation, a third of its largest (the volume's spread) to one, saturating smoothly
    // (a cubic with no slope at +-1) into the tops of the heaps and the floors of the valleys
    float gain = 3.0 / max(frame.noise_spread, 1e-4);
    float x = clamp(f.x * gain, -1.0, 1.0);
    // the heaps at the plane, the valleys sunk up to frame.fields.w below it (so no heap rises
    // over a camera above the seed's carpet)
    float h = 0.5 * frame.fields.w * weather_at(xz).y;
    return vec3(h * (x * (1.5 - 0.5 * x * x) - 1.0), f.yz * (h * 1.5 * (1.0 - x * x) * gain * frame.fields.z / TANGENT_STEP));
}

vec3 formation_at(vec2 xz) {
    return formation_tap(xz, 1.0);
}

// How far (as a slope) the ray to the sun from height ``h`` at ``xz`` clears the formations ``t``
// metres along ``d``.
float shadow_margin(vec2 xz, vec2 d, float t, float rise, float h) {
    return rise - (formation_at(xz + d * t).x - h) / t;
}

// How much sun reaches the formations at ``xz`` whose height is ``h``: the least margin, along a
// march of six steps (each twice the one before) towards the sun over the formations' heights,
// by which the ray to the sun clears them (as a slope), softened over frame.shadows.y; 1 without
// shadows.
float shadow_at(vec2 xz, float h) {
    if (!SHADOWS) return 1.0;
    vec3 sun = frame.sun_dir;
    float across = max(length(sun.xz), 1e-4);  // (a sun overhead: any direction, and no heap reaches it)
    vec2 d = sun.xz / across;
    float rise = sun.y / across;
    float t = frame.shadows.w * 0.25;
    // (written out: glsl/include/tiles.glsl, LOOK, says why)
    float margin = shadow_margin(xz, d, t, rise, h);
    margin = min(margin, shadow_margin(xz, d, 2.0 * t, rise, h));
    margin = min(margin, shadow_margin(xz, d, 4.0 * t, rise, h));
    margin = min(margin, shadow_margin(xz, d, 8.0 * t, rise, h));
    margin = min(margin, shadow_margin(xz, d, 16.0 * t, rise, h));
    margin = min(margin, shadow_margin(xz, d, 32.0 * t, rise, h));
    float lit = smoothstep(-0.5 * frame.shadows.y, frame.shadows.y, margin);
    return mix(1.0, lit, frame.shadows.x);
}

// How deep formation height ``h`` lies in a valley: 0 on the heaps, 1 at the bottom.
float valley_depth(float h) {
    return -h / max(frame.fields.w, 1e-4);
}

// The valleys' ambient occlusion at formation height ``h``: none on the heaps, and most of it
// near the bottom (the square of the depth), so the sea's slopes keep the carpet's brightness.
float valley_at(float h) {
    float d = valley_depth(h);
    return 1.0 - frame.shadows.z * d * d;
}

// What a sea vertex takes from the low fields: the coverage, the formations' height and bend,
// and their shade (the sun that reaches them, their valley occlusion).
struct Fields {
    float cover;
    float weather;  // the share of the relief left: the weather map's (weather_at), less the valleys' calm
    vec3 form;
    vec2 shade;
    float carried;  // how much of the formations' bend and shade the level's cells carry (sea_vertex)
};

Fields fields_at(vec2 xz, bool shaded) {
    Fields f;
    f.cover = coverage_at(xz);
    f.form = formation_at(xz);
    // the puffs calm down into the valleys (frame.fields.x), so the heaps stand out as a whole
    f.weather = weather_at(xz).x * (1.0 - frame.fields.x * valley_depth(f.form.x));
    f.shade = vec2(shaded ? shadow_at(xz, f.form.x) : 1.0, valley_at(f.form.x));
    f.carried = 1.0;
    return f;
}

// A layer's share of the coverage: the first layer (the big puffs) flattens fully in a
// clearing, the finer ones keep half their ripples.
float layer_coverage(int i, float cover) {
    return mix(cover, 0.5 + 0.5 * cover, float(i > 0));
}

// The height the layers move the plane point ``xz`` (``dist`` m from the camera, on a level of
// ``cell`` m): the seed's push in by the volume's mean and out by the sample, straight up.
float layer_height(int i, vec2 xz, float dist, float cell, float cover) {
    vec4 layer = frame.layers[i];
    float w = band_weight(layer.w, dist, cell) * layer_coverage(i, cover);
    return (height_tap(i, layer_uv(i, xz), w) - frame.noise_mean) * w * layer.y / layer.x;
}

// ... and with the formations under them, ``f`` the point's low fields (fields_at): the height
// above the plane of the plane point ``xz``.
float sea_height(vec2 xz, float dist, float cell, Fields f) {
    // unrolled by hand: llvmpipe (Mesa 22.3) leaks native memory on every draw of a vertex-stage
    // loop it cannot unroll (tests/test_memory.py); LAYER_COUNT is a specialisation constant, so
    // the guards fold away
    float h = layer_height(0, xz, dist, cell, f.cover);
    if (LAYER_COUNT > 1) h += layer_height(1, xz, dist, cell, f.cover);
    if (LAYER_COUNT > 2) h += layer_height(2, xz, dist, cell, f.cover);
    if (LAYER_COUNT > 3) h += layer_height(3, xz, dist, cell, f.cover);
    return h * f.weather + f.form.x * band_weight(frame.shadows.w, dist, cell);
}

// The light's band limit, in frame.band_px: its normal bend is the noise's slope, which aliases
// sooner than the height, so it fades out at twice the pixels.
const float LIGHT_BAND = 1.0;

// The layers' weights in the light at a vertex (the fragments take them interpolated: they vary
// over many cells): the pixel footprint's band limit and the coverage's share, per layer.
vec4 light_weights(vec2 xz, Fields f) {
    vec3 d = vec3(xz.x, frame.plane_height, xz.y) - frame.camera_pos;
    float dist = length(d);
    // the footprint along the view: a grazing ray sees the plane foreshortened by the cosine of
    // its angle to the plane's normal, and the texture there would alias into moire lines
    // (its square root: the geometric mean of the footprints along and across the view, which
    // keeps texture to the horizon and no moire)
    float along = dist / sqrt(max(abs(d.y) / max(dist, 1e-3), 0.0025));
    vec4 w = vec4(0.0);
    for (int i = 0; i < 4; ++i) {  // (a constant trip count: unrolled)
        w[i] = band_px_weight(frame.layers[i].w, along, LIGHT_BAND) * layer_coverage(i, f.cover);
    }
    return w * f.weather;  // none where the weather map has no clouds
}

// What a level of ``cell`` m leaves out of each layer's relief, against the finest geometry the
// sea has (a 1 m level: it carries features of 1.5 m and more) as far as the light shows it
// (``light``, light_weights): the weights of the heights the fragments add back (lit_point).
vec4 left_out_weights(vec2 xz, float cell, float cover, vec4 light) {
    float dist = distance(vec3(xz.x, frame.plane_height, xz.y), frame.camera_pos);
    vec4 w = vec4(0.0);
    for (int i = 0; i < 4; ++i) {  // (a constant trip count: unrolled)
        float f = frame.layers[i].w;
        w[i] = min(light[i], smoothstep(1.5, 3.0, f)) - band_weight(f, dist, cell) * layer_coverage(i, cover);
    }
    return w;
}

float left_out_layer(int i, vec2 xz, float w) {
    vec4 layer = frame.layers[i];
    return (height_tap(i, layer_uv(i, xz), w) - frame.noise_mean) * w * layer.y / layer.x;
}

// The plane point a fragment lights: where its view ray meets the finest surface rather than
// the level's coarser one (one step along the ray from the drawn point, at height ``height``
// above the plane point ``xz``, by the relief the level left out: ``left``, left_out_weights).
// Without it the light of every pixel would slide by that relief's parallax, and a level
// boundary would show as a change of texture. (Only the layers left out, never the drawn
// triangles' own error: that one follows the level's grid, and would warp the light into
// moire lines along it.)
vec2 lit_point(vec2 xz, float height, vec4 left) {
    float missing = left_out_layer(0, xz, left.x);
    if (LAYER_COUNT > 1) missing += left_out_layer(1, xz, left.y);
    if (LAYER_COUNT > 2) missing += left_out_layer(2, xz, left.z);
    if (LAYER_COUNT > 3) missing += left_out_layer(3, xz, left.w);
    vec3 d = vec3(xz.x, frame.plane_height + height, xz.y) - frame.camera_pos;
    // grazing rays: no further than a ray 53 degrees from the normal would go (beyond, the step
    // would stretch the light by more than the relief's slope and fold it into caustic lines)
    float dy = (d.y < 0.0 ? -1.0 : 1.0) * max(abs(d.y), 0.6 * length(d));
    return xz + d.xz * (missing / dy);
}

// One layer's share of the light at the plane point ``xz``, with weight ``w``: its taps'
// differences along the layer's own (rotated) tangent and binormal bend the normal, turned back
// to the world's axes; occlusion darkens the crevices (the layers' powers summed as logarithms:
// one exp for all).
void layer_light(int i, vec2 xz, float w, inout vec2 bend, inout float log_occlusion) {
    vec4 layer = frame.layers[i];
    vec4 warp = frame.layer_warp[i];
    vec3 s = layer_tap(i, xz, w);
    float inv_tile = 1.0 / layer.x;
    // (g, b) are along the slice's axes, rotated by the warp against the world's: back by its transpose
    vec2 b = vec2(warp.x * s.g - warp.y * s.b, warp.y * s.g + warp.x * s.b);
    bend += b * (layer.z * inv_tile * w);
    // log(x) as 2 (x - 1) / (x + 1): within 1 % of it for the noise's range (0.5 .. 1), and no
    // transcendental (llvmpipe's log2 costs a tenth of the frame at 1280x720)
    float x = max(mix(frame.noise_mean, s.r, w), 1e-4);
    log_occlusion += 2.0 * (x - 1.0) / (x + 1.0) * inv_tile;
}

// The light's normal bend and occlusion at the plane point ``xz`` (the fragments'; the same for
// every level), the layers weighted by ``w`` (light_weights).
void sea_shading(vec2 xz, vec4 w, out vec2 bend, out float occlusion) {
    bend = vec2(0.0);
    float log_occ = 0.0;
    layer_light(0, xz, w.x, bend, log_occ);
    if (LAYER_COUNT > 1) layer_light(1, xz, w.y, bend, log_occ);
    if (LAYER_COUNT > 2) layer_light(2, xz, w.z, bend, log_occ);
    if (LAYER_COUNT > 3) layer_light(3, xz, w.w, bend, log_occ);
    occlusion = exp(log_occ);
}

// The formations' bend and valley occlusion at a fragment's plane point ``xz``: what its vertices
// carried (``bend``, ``shade``: their sun, valley occlusion and share carried, sea_vertex) and
// the rest from the fragment's own lookup, which only the fragments of coarse levels take.
vec3 formation_light(vec2 xz, vec2 bend, vec3 shade) {
    // (where the vertices carried it all, within the interpolation's rounding, ``need`` is 0 and
    // the lookup is one hexagon's, whose result goes unused: llvmpipe runs the first turn of the
    // hexagons' loop for every SIMD block, and an ``if`` would run masked; about a tenth of the
    // default frame on lavapipe, benchmarks/README.md)
    float need = clamp((1.0 - shade.z) * 1.001 - 0.001, 0.0, 1.0);
    vec3 form = formation_tap(xz, need);
    return vec3(bend + form.yz * need, shade.y - need * (1.0 - valley_at(form.x)));
}

vec3 bent_normal(vec2 bend) {
    return normalize(T * bend.x + B * bend.y + N);
}

// A level's grid point ``g`` (world x, z) -> the displaced point; ``plane`` the undisplaced
// (morphed) x, z the fragments light; ``weights`` the layers' in the light (light_weights),
// ``left`` what the level leaves out of their relief (left_out_weights), ``f`` the low fields.
vec3 sea_vertex(vec2 g, float cell, float morphs, out vec2 plane, out vec4 weights, out vec4 left, out Fields f) {
    float alpha;
    plane = morph(g, cell, morphs, alpha);
    f = fields_at(plane, true);
    weights = light_weights(plane, f);
    left = left_out_weights(plane, cell * exp2(alpha), f.cover, weights);
    float dist = distance(vec3(plane.x, frame.plane_height, plane.y), frame.camera_pos);
    vec3 p = vec3(plane.x, frame.plane_height + sea_height(plane, dist, cell * exp2(alpha), f), plane.y);
    // the formations' bend and valley the fragments interpolate: only on a level whose cells
    // carry them (six a feature and more; at fewer, the interpolated slopes alias into triangular
    // facets); the fragments take the rest themselves (formation_light)
    f.carried = smoothstep(3.0, 6.0, frame.shadows.w / (cell * exp2(alpha)));
    f.form.yz *= f.carried;
    f.shade.y = mix(1.0, f.shade.y, f.carried);
    return p;
}

#endif

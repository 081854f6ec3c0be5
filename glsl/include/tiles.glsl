// The aperiodic lookup every consumer of the noise goes through (the sea's heights, light and
// coverage, the formations, the fog's estimate beyond the mesh, the cloud material on meshes and
// the bake): hex-tiling (the formations always; the layers and the coverage with
// clouds.aperiodic: APERIODIC). A layer's coordinate plane (its volume x, z) is cut into
// hexagons around the points of a triangle lattice TILE_SPACING periods apart; each hexagon takes the
// volume turned by its own random angle and shifted by its own random offset, and a point blends
// the three hexagons around it (the barycentric weights of its lattice triangle, raised to the
// 6th power and renormalised). The blend keeps the noise's mean and variance: the taps' deviations from the
// mean are summed with the weights and divided by the weights' root sum of squares (the
// variance-preserving blend of histogram-preserving tiling). No period of the volume survives
// in any direction: two points one period apart lie in different hexagons, turned and shifted
// differently. The offsets depend on the point alone (the lattice moves with the layer's own
// coordinate, scroll included), so the lookup is continuous in time, and every level of the sea
// and every stage take the same taps at the same point.
// tests/oracles.py holds the numpy reference of the weights and the taps.
#ifndef VKCLOUDS_TILES_GLSL
#define VKCLOUDS_TILES_GLSL

#include "hash.glsl"

// What of the cloudscape the pipeline carries, a specialisation constant (as LAYER_COUNT, and for
// the same reason: llvmpipe leaks native memory on every draw of a vertex or tessellation stage
// that samples a texture under a branch it cannot fold, tests/test_memory.py), so a feature that is
// off costs nothing and one that is on runs without branches (vkclouds/scene/layouts.py, look_bits).
layout(constant_id = LOOK_ID) const int LOOK = 0;
const bool APERIODIC = (LOOK & 1) != 0;  // clouds.aperiodic: the layers and the coverage hex-tiled
const bool FORMATIONS = (LOOK & 2) != 0;  // clouds.formations > 0
const bool SHADOWS = (LOOK & 4) != 0;  // ... and light.shadows > 0
const bool WEATHER = (LOOK & 8) != 0;  // a weather map

// The lattice's points of a plane point ``uv`` (periods): the three corners of its triangle, the
// blend's weights (largest first; the sharpened barycentric weights over their root sum of squares,
// so that the sum of the taps' deviations they weigh keeps the variance) and how many are not zero.
struct Tiles {
    ivec2 id0, id1, id2;
    vec3 w;
    int n;
};

// (one compare-and-swap of the weights' order, by selects)
void tile_order(inout float wa, inout ivec2 ia, inout float wb, inout ivec2 ib) {
    bool swap = wb > wa;
    float w = wa;
    ivec2 i = ia;
    wa = swap ? wb : wa;
    ia = swap ? ib : ia;
    wb = swap ? w : wb;
    ib = swap ? i : ib;
}

Tiles tiles_at(vec2 uv) {
    // skewed coordinates on the lattice basis (1, 0) and (1/2, sqrt(3)/2), in units of the spacing
    vec2 q = uv * (1.0 / TILE_SPACING);
    float b = q.y * 1.1547005;  // 2 / sqrt(3)
    vec2 s = vec2(q.x - 0.5 * b, b);
    vec2 cell = floor(s);
    vec2 f = s - cell;
    ivec2 c = ivec2(cell);
    // the lower or the upper triangle of the skewed cell (selects, no branch)
    bool lower = f.x + f.y < 1.0;
    ivec2 id0 = lower ? c : c + ivec2(1, 1);
    ivec2 id1 = lower ? c + ivec2(1, 0) : c + ivec2(0, 1);
    ivec2 id2 = lower ? c + ivec2(0, 1) : c + ivec2(1, 0);
    vec3 bary = lower ? vec3(1.0 - f.x - f.y, f.x, f.y) : vec3(f.x + f.y - 1.0, 1.0 - f.x, 1.0 - f.y);
    vec3 w = bary * bary;
    w = w * w * w;  // bary^6
    // less the cut: a weight falls to exactly zero, continuously, where it would add less than
    // TILE_CUT of the blend, and most points are inside one hexagon or between two
    w = max(w - TILE_CUT * (w.x + w.y + w.z), 0.0);
    w *= inversesqrt(dot(w, w));
    tile_order(w.x, id0, w.y, id1);
    tile_order(w.y, id1, w.z, id2);
    tile_order(w.x, id0, w.y, id1);
    Tiles t;
    t.id0 = id0;
    t.id1 = id1;
    t.id2 = id2;
    t.w = w;
    t.n = 1 + int(w.y > 0.0) + int(w.z > 0.0);
    return t;
}

// The ``k``th hexagon of ``t`` (0 .. 2), by selects.
ivec2 tile_id(Tiles t, int k) {
    return k == 0 ? t.id0 : (k == 1 ? t.id1 : t.id2);
}

// How many of ``t``'s hexagons a lookup taps, for a caller that weighs the result by ``need``.
// A fragment stage (TAPS_MAY_SKIP, defined before the includes) taps those with a weight, and none
// where ``need`` is zero: its taps are a loop of that many turns, which llvmpipe ends as soon as
// every lane of a SIMD block is done (an ``if`` would run masked and save nothing; the first turn
// runs whatever, so a lookup of no weight still costs one hexagon there). The vertex,
// tessellation and compute stages always tap all three, unrolled (LOOK, above).
int tile_taps(Tiles t, float need) {
    return need != 0.0 ? t.n : 0;
}

// Hexagon ``id``'s turn (cos, sin) and shift (periods) in the plane of lookup ``salt`` (each
// layer, the coverage and the formations hash their own): one 32-bit integer hash (bit-exact on
// every device), cut into the turn's 10 bits and 11 for each shift. The turn is the rational
// point of the circle of tan(angle / 4), in either half (one division; llvmpipe's square roots and
// trigonometry cost far more); its angles are not uniform, which the isotropic noise cannot show.
vec4 tile_warp(ivec2 id, uint salt) {
    uint h = (uint(id.x) * 0x8da6b343u) ^ (uint(id.y) * 0xd8163841u) ^ (salt * 0xcb1ab31fu);
    h ^= h >> 16u;
    h *= 0x7feb352du;
    h ^= h >> 15u;
    h *= 0x846ca68bu;
    h ^= h >> 16u;
    float t = float(h & 511u) * (1.0 / 256.0) - 1.0;  // tan(angle / 4), -1 .. 1
    float half_turn = (h & 512u) != 0u ? -1.0 : 1.0;
    vec2 d = vec2(1.0 - t * t, 2.0 * t) * (half_turn / (1.0 + t * t));
    return vec4(d, vec2(uvec2(h >> 10u, h >> 21u) & 2047u) * (1.0 / 2048.0));
}

// The plane point ``uv`` as hexagon ``warp`` (tile_warp) reads it: turned about the lattice's
// origin and shifted. (The pivot does not matter: the shift is uniform over a period.)
vec2 tile_uv(vec2 uv, vec4 warp) {
    return vec2(warp.x * uv.x - warp.y * uv.y, warp.y * uv.x + warp.x * uv.y) + warp.zw;
}

// A tap's differences along the plane's u and -w (the volume's g, b), taken in the turned
// hexagon, back in the plane's axes: the gradient (g, -b) turned by the transpose.
vec2 tile_slope(vec2 gb, vec4 warp) {
    vec2 g = vec2(gb.x, -gb.y);
    g = vec2(warp.x * g.x + warp.y * g.y, -warp.y * g.x + warp.x * g.y);
    return vec2(g.x, -g.y);
}


#endif

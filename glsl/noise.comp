#version 450
// Tileable 3D Worley (F1) noise volume: each voxel is the mean of S^3 sub-samples of
// cos(d) or 1-d, d = distance to the nearest feature point, one point per cell, period C cells.
//
// Shaped for llvmpipe (docs/ARCHITECTURE.md, "Facts about llvmpipe"), which vectorises along local_size_x and runs
// loops for the longest lane: per voxel, hash the 3x3x3 cells around the voxel's cell once,
// keep only the cells that can hold the nearest point for *some* sub-sample of the voxel
// (box lower bound <= the best box upper bound), then for each kept cell update all S^3
// sub-samples with per-axis squared distances (S + S + S subtractions, S^3 adds and mins),
// fully unrolled because S is a specialisation constant. Cells two rings out are visited
// only when the bound says they could matter (rare), so the result is the exact F1.
#extension GL_GOOGLE_include_directive : require
#extension GL_EXT_control_flow_attributes : require
#include "hash.glsl"
#include "noise_contract.glsl"

layout(local_size_x_id = 0, local_size_y_id = 1, local_size_z_id = 2) in;
layout(constant_id = SUBSAMPLES_ID) const int S = 5;          // sub-samples per axis
layout(constant_id = CHANNELS_ID) const int CHANNELS = 1;   // 1..4
layout(constant_id = MAPPING_ID) const int MAPPING = 0;    // 0: cos(d), 1: 1 - d
layout(constant_id = INVERT_ID) const bool INVERT = false;

layout(set = 0, binding = NOISE_OUT_BINDING) uniform writeonly image3D volume;

layout(push_constant) uniform Params { NoisePush pc; };  // (glsl/include/noise_contract.glsl)

const int SS = S * S * S;

// Squared distance from [lo, hi] to f along one axis, and the largest squared distance.
float gap2(float lo, float hi, float f) { float g = max(max(lo - f, f - hi), 0.0); return g * g; }
float far2(float lo, float hi, float f) { float g = max(f - lo, hi - f); return g * g; }

// Wrap a cell index that is at most one period outside [0, C) (ring offsets are -2..2 and
// C >= 1, so two conditional steps suffice); integer % is scalarised on llvmpipe, this is not.
ivec3 wrap_cell(ivec3 w, int C) {
    w += C * ivec3(lessThan(w, ivec3(0))) - C * ivec3(greaterThanEqual(w, ivec3(C)));
    w += C * ivec3(lessThan(w, ivec3(0))) - C * ivec3(greaterThanEqual(w, ivec3(C)));
    return w;
}

// cos(sqrt(x)) for x = d^2 in [0, 3] (F1 <= sqrt(3)): its Taylor series in x, to degree 7
// (error < 3e-8), so the S^3 sub-samples need neither sqrt nor cos.
float cos_sqrt(float x) {
    float r = -1.0 / 87178291200.0;
    r = r * x + 1.0 / 479001600.0;
    r = r * x - 1.0 / 3628800.0;
    r = r * x + 1.0 / 40320.0;
    r = r * x - 1.0 / 720.0;
    r = r * x + 1.0 / 24.0;
    r = r * x - 0.5;
    return r * x + 1.0;
}

float channel_value(ivec3 v, int C, uvec3 key) {
    int N = pc.origin.w;
    // The voxel's cell, from its centre, in exact integer arithmetic.
    ivec3 bc = ((2 * v + 1) * C) / (2 * N);
    // Sub-sample positions relative to that cell, in cell units: small numbers, full precision.
    vec3 a = vec3(v * C - bc * N);
    float q[3][S];
    [[unroll]] for (int s = 0; s < S; ++s) {
        float o = (float(s) + 0.5) * float(C) / float(S);
        q[0][s] = (a.x + o) / float(N);
        q[1][s] = (a.y + o) / float(N);
        q[2][s] = (a.z + o) / float(N);
    }
    vec3 lo = vec3(q[0][0], q[1][0], q[2][0]);
    vec3 hi = vec3(q[0][S - 1], q[1][S - 1], q[2][S - 1]);

    // Candidates are cells of the 5x5x5 block around bc, index i = (oz*5 + oy)*5 + ox (o + 2),
    // marked in a 125-bit mask (4 words). No private array is indexed dynamically: on
    // llvmpipe that is a gather or an if-ladder; the feature point is re-hashed instead.
    // Core ring: the 27 cells around bc give the best upper bound over the box.
    vec3 feat[27];
    float upper = 1e30;
    [[unroll]] for (int i = 0; i < 27; ++i) {
        ivec3 o = ivec3(i % 3, (i / 3) % 3, i / 9) - 1;
        vec3 f = vec3(o) + feature_offset(uvec3(wrap_cell(bc + o, C)), key);
        feat[i] = f;
        upper = min(upper, far2(lo.x, hi.x, f.x) + far2(lo.y, hi.y, f.y) + far2(lo.z, hi.z, f.z));
    }
    // Generous rounding margin: keeping an extra cell is harmless, dropping a needed one is not.
    float bound = upper * (1.0 + 1e-5) + 1e-6;
    uvec4 mask = uvec4(0u);
    [[unroll]] for (int i = 0; i < 27; ++i) {
        ivec3 o = ivec3(i % 3, (i / 3) % 3, i / 9) + 1;
        int bit = (o.z * 5 + o.y) * 5 + o.x;  // a constant after unrolling
        vec3 f = feat[i];
        bool k = gap2(lo.x, hi.x, f.x) + gap2(lo.y, hi.y, f.y) + gap2(lo.z, hi.z, f.z) <= bound;
        mask[bit / 32] |= k ? (1u << uint(bit % 32)) : 0u;
    }
    // Outer ring (offsets +-2): only if a point there could beat the bound. The core block
    // spans [-1, 2) around bc. A loop, not an if, so llvmpipe skips it when no lane needs it.
    vec3 margin = min(lo + 1.0, 2.0 - hi);
    float m = min(margin.x, min(margin.y, margin.z));
    int outer = (m * m < bound) ? 125 : 0;
    for (int i = 0; i < outer; ++i) {
        ivec3 o = ivec3(i % 5, (i / 5) % 5, i / 25) - 2;
        if (all(lessThanEqual(abs(o), ivec3(1)))) continue;
        vec3 f = vec3(o) + feature_offset(uvec3(wrap_cell(bc + o, C)), key);
        bool k = gap2(lo.x, hi.x, f.x) + gap2(lo.y, hi.y, f.y) + gap2(lo.z, hi.z, f.z) <= bound;
        uint b = k ? (1u << uint(i % 32)) : 0u;
        int w = i / 32;
        mask += uvec4(w == 0 ? b : 0u, w == 1 ? b : 0u, w == 2 ? b : 0u, w == 3 ? b : 0u);
    }

    float best[SS];
    [[unroll]] for (int i = 0; i < SS; ++i) best[i] = 1e30;
    // One trip per kept cell (the loop runs for the lane with the most).
    while (any(notEqual(mask, uvec4(0u)))) {
        int w = mask.x != 0u ? 0 : mask.y != 0u ? 1 : mask.z != 0u ? 2 : 3;
        uint word = mask[w];
        int i = w * 32 + findLSB(word);
        word &= word - 1u;
        mask = uvec4(w == 0 ? word : mask.x, w == 1 ? word : mask.y, w == 2 ? word : mask.z, w == 3 ? word : mask.w);
        ivec3 o = ivec3(i % 5, (i / 5) % 5, i / 25) - 2;
        vec3 f = vec3(o) + feature_offset(uvec3(wrap_cell(bc + o, C)), key);
        float dx[S], dy[S], dz[S];
        [[unroll]] for (int s = 0; s < S; ++s) {
            float x = q[0][s] - f.x, y = q[1][s] - f.y, z = q[2][s] - f.z;
            dx[s] = x * x;
            dy[s] = y * y;
            dz[s] = z * z;
        }
        [[unroll]] for (int sz = 0; sz < S; ++sz)
        [[unroll]] for (int sy = 0; sy < S; ++sy) {
            float yz = dy[sy] + dz[sz];
            [[unroll]] for (int sx = 0; sx < S; ++sx) {
                int k = (sz * S + sy) * S + sx;
                best[k] = min(best[k], dx[sx] + yz);
            }
        }
    }

    float sum = 0.0;
    [[unroll]] for (int i = 0; i < SS; ++i) {
        float val = (MAPPING == 0) ? cos_sqrt(min(best[i], 3.0)) : 1.0 - sqrt(best[i]);
        sum += clamp(val, 0.0, 1.0);
    }
    float mean = sum / float(SS);
    return INVERT ? 1.0 - mean : mean;
}

void main() {
    int N = pc.origin.w;
    ivec3 gid = ivec3(gl_GlobalInvocationID);
    if (any(greaterThanEqual(gid, ivec3(N)))) return;
    // The domain may be shifted (by whole periods in the tiling test); voxels wrap by period.
    ivec3 v = (gid + pc.origin.xyz) % N;
    vec4 outv = vec4(0.0);
    [[unroll]] for (int c = 0; c < CHANNELS; ++c) {
        outv[c] = channel_value(v, pc.cells[c], pc.key[c].xyz);
    }
    imageStore(volume, gid, outv);
}

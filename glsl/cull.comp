#version 450
// The sea's culling and LOD, once a frame before the render pass (vkclouds/renderer/clouds.py): one
// workgroup walks the 1 m level's patches, nearest the level's centre first, and every ring's
// blocks, and writes the frame's draws as VkDrawIndexedIndirectCommands with their counts.
// - A patch or block is kept where its box meets the frustum within the rim fade: the sea's
//   vertical extent (the layers rise by ``rise`` and sink by as much, the formations' valleys
//   sink to ``bound``; the vertices move straight up or down, a height field, so the box grows
//   sideways only by the morph's slide and the slack); a ring block also where it is not wholly in
//   fog (the fog-coloured sky shows there). The numpy reference of these tests is
//   vkclouds/scene/plane.py (PlaneMesh.visible_patches, RingMesh.draws, edge_levels).
// - A kept patch whose every edge would get tessellation level 1 goes to the far list (two
//   triangles a patch); the others are tessellated, split into draws whose tessellated vertex
//   bound stays under llvmpipe's 65,536 a draw.
// - Ring blocks that follow each other in a ring's index list merge into one draw, into the first
//   of two command regions (rings below ``split``; the renderer passes every level, so the
//   second region stays empty).
// The compaction is an exclusive scan in shared memory, so the lists keep their order and the
// frame is the same every time (no atomic order). Regions of the Draws buffer (commands):
//   [0, near_max) tessellated draws | near_max: the far patches | ring_max rings below split |
//   ring_max the others; counts[0..3] the number of each, for vkCmdDrawIndexedIndirectCount.
// A device without drawIndirectCount draws every slot: unused ones are zeroed, and draw nothing.
#extension GL_GOOGLE_include_directive : require
#include "frame.glsl"
#include "haze.glsl"
#include "cull_contract.glsl"

// Invocations (a specialisation constant): 256 on a GPU; on llvmpipe, which runs a workgroup on
// one core and pays per invocation at every barrier, 32 (vkclouds/renderer/clouds.py picks).
layout(constant_id = GROUP_ID) const uint GROUP = 256;
layout(local_size_x_id = GROUP_ID) in;

layout(std430, set = 0, binding = PATCHES_BINDING) readonly buffer Patches { Patch patches[]; };

layout(std430, set = 0, binding = BLOCKS_BINDING) readonly buffer Blocks {
    uvec4 variant_first;  // first block of each hole variant
    uvec4 variant_count;
    Block blocks[];
};

layout(std430, set = 0, binding = DRAWS_BINDING) buffer Draws {
    uint counts[COUNTS];
    Command commands[];
};
// the tessellated patches' control points [0, n), the far patches' triangles [n, 7n), and each
// patch's choice between the two passes of cull_patches [7n, 8n)
layout(std430, set = 0, binding = INDICES_BINDING) buffer Indices { uint indices[]; };

layout(push_constant) uniform Push { CullPush pc; };  // (glsl/include/cull_contract.glsl)

const float SLACK = 0.05;      // m: float32 rounding never culls what the float64 reference keeps

shared uvec4 scan_buf[2][GROUP];

// The frame's values the culling tests use, copied once: read from the uniform block inside the loops,
// llvmpipe loads them again after every store to a storage buffer (it cannot rule out aliasing).
vec4 planes[6];
vec3 eye;
vec2 origin;
float plane_y, bound, rise, fade_end, focal_px, edge_px, max_level;

// Exclusive prefix sum of ``v`` over the workgroup (Hillis-Steele), and the total.
uvec4 exclusive_scan(uvec4 v, out uvec4 total) {
    uint i = gl_LocalInvocationIndex;
    scan_buf[0][i] = v;
    barrier();
    uint src = 0u;
    for (uint off = 1u; off < GROUP; off <<= 1u) {
        uvec4 x = scan_buf[src][i];
        if (i >= off) x += scan_buf[src][i - off];
        scan_buf[1u - src][i] = x;
        src = 1u - src;
        barrier();
    }
    uvec4 inclusive = scan_buf[src][i];
    total = scan_buf[src][GROUP - 1u];
    barrier();
    return inclusive - v;
}

bool box_visible(vec3 lo, vec3 hi) {
    for (int i = 0; i < 6; ++i) {
        vec4 p = planes[i];
        if (dot(p.xyz, mix(lo, hi, step(0.0, p.xyz))) + p.w < 0.0) return false;
    }
    return true;
}

// ``keep_all``: only the sea's extent (the rim fade's circle), no frustum or fog culling.
bool patch_visible(vec2 lo, bool keep_all) {
    float g = SLACK;
    // the patch's square, grown on the low side by the morph's slide (a corner moves down by up
    // to the first ring's cell less 1 m)
    float slide = exp2(frame.rings[0].w) - 1.0;
    vec2 nearest = clamp(eye.xz, lo - slide, lo + 1.0);
    if (distance(nearest, eye.xz) > fade_end + g) return false;
    return keep_all || box_visible(vec3(lo.x - slide - g, plane_y - bound - g, lo.y - slide - g), vec3(lo.x + 1.0 + g, plane_y + rise + g, lo.y + 1.0 + g));
}

// The largest raw tessellation level of the patch's four edges (clouds.tesc before the morph).
float top_edge_level(vec2 lo) {
    vec2 mids[4] = vec2[4](lo + vec2(0.5, 0.0), lo + vec2(1.0, 0.5), lo + vec2(0.5, 1.0), lo + vec2(0.0, 0.5));
    float top = 0.0;
    for (int i = 0; i < 4; ++i) {
        float d = max(distance(vec3(mids[i].x, plane_y, mids[i].y), eye), 1e-3);
        top = max(top, focal_px / d / edge_px);
    }
    return top;
}

// Points the tessellator makes at most (fractional-odd spacing rounds up to the next odd n).
uint vertex_bound(float top) {
    float n = 2.0 * ceil((clamp(top, 1.0, max_level) - 1.0) / 2.0) + 1.0;
    return uint(n + 2.0) * uint(n + 2.0);
}

// Whether patch ``k`` (in draw order) is drawn, tessellated (near) or as two triangles (far),
// and the tessellated vertices it may make.
void choose(uint k, bool flat_plane, bool keep_all, out uint near, out uint far, out uint cost) {
    vec2 lo = patches[k].lo + origin;
    near = 0u;
    far = 0u;
    cost = 0u;
    if (patch_visible(lo, keep_all)) {
        float top = top_edge_level(lo);
        far = (flat_plane || top < FAR_MARGIN) ? 1u : 0u;
        near = 1u - far;
        cost = near * vertex_bound(top);
    }
}

// Each invocation takes a run of consecutive patches: it counts them, one scan gives every run
// its place, then it writes them (llvmpipe pays for every barrier, so there is one scan, not
// one a tile).
void cull_patches(bool flat_plane, bool keep_all) {
    uint t = gl_LocalInvocationIndex;
    uint per = (pc.patch_count + GROUP - 1u) / GROUP;
    uint k0 = min(t * per, pc.patch_count), k1 = min(k0 + per, pc.patch_count);
    uint near, far, cost;
    uint scratch = 7u * pc.patch_count;
    uvec4 sum = uvec4(0u);
    for (uint k = k0; k < k1; ++k) {
        choose(k, flat_plane, keep_all, near, far, cost);
        sum += uvec4(near, far, cost, 0u);
        indices[scratch + k] = cost | (far << 30u) | (near << 31u);  // cost < 2^30
    }
    uvec4 total;
    uvec4 before = exclusive_scan(sum, total);
    uint slot = before.x, far_slot = before.y, e = before.z;
    uint open_draw = 0u, pending = 0u;
    for (uint k = k0; k < k1; ++k) {
        uint choice = indices[scratch + k];  // this invocation's own write: no barrier needed
        near = choice >> 31u;
        far = (choice >> 30u) & 1u;
        cost = choice & 0x3fffffffu;
        if (near == 1u) {
            indices[slot] = patches[k].id;
            uint d = e / pc.budget;
            if (d != open_draw && pending > 0u) {
                atomicAdd(commands[open_draw].index_count, pending);
                pending = 0u;
            }
            open_draw = d;
            pending += 1u;
            if (slot == 0u) commands[0].instance_count = 1u;
            // this patch's vertices cross a draw boundary: the next patch starts a draw
            uint d_next = (e + cost) / pc.budget;
            if (d_next > d && d_next < pc.near_max) {
                commands[d_next].first_index = slot + 1u;
                commands[d_next].instance_count = 1u;
            }
            slot += 1u;
            e += cost;
        }
        if (far == 1u) {
            uint at = pc.patch_count + 6u * far_slot;
            uvec4 c = patches[k].corners;
            indices[at] = c.x;
            indices[at + 1u] = c.y;
            indices[at + 2u] = c.z;
            indices[at + 3u] = c.x;
            indices[at + 4u] = c.z;
            indices[at + 5u] = c.w;
            far_slot += 1u;
        }
    }
    if (pending > 0u) atomicAdd(commands[open_draw].index_count, pending);
    if (t == 0u) {
        counts[0] = (total.z + pc.budget - 1u) / pc.budget;
        counts[1] = total.y > 0u ? 1u : 0u;
        commands[pc.near_max] = Command(6u * total.y, 1u, pc.patch_count, 0, 0u);
    }
}

uint variant(uint level) {
    vec2 d = (frame.rings[level - 1u].xy - frame.rings[level].xy) / frame.rings[level].z;
    return uint(round(2.0 * d.y + d.x));
}

bool block_visible(Block b, uint level, bool keep_all) {
    vec4 ring = frame.rings[level];
    vec2 lo = b.box.xy * ring.z + ring.xy, hi = b.box.zw * ring.z + ring.xy;
    float g = SLACK;
    vec2 e = eye.xz;
    float across = distance(clamp(e, lo - ring.z, hi), e);
    if (across > fade_end + g) return false;
    if (keep_all) return true;
    float top = plane_y + rise;
    float dy = max(max(plane_y - bound - eye.y, eye.y - top), 0.0);
    // wholly in fog from here (the thinnest haze on the way is that towards the top), seen from
    // above (below the horizon, where the sky is the fog colour), and below the background
    // clouds' bottoms (any drawn sea hides them), with slack (fogged_test in
    // vkclouds/scene/layouts.py)
    vec2 farthest = max(abs(e - (lo - ring.z - g)), abs(hi + g - e));
    bool fogged = length(vec2(across, dy)) * haze(vec3(0.0, top, 0.0)) >= frame.fog_cull * 1.001 + SLACK;
    bool below_background = (top - eye.y) / max(length(farthest), 1e-6) < frame.fog_cull_slope - 1e-4;
    if (fogged && below_background && eye.y >= top + SLACK) return false;
    return box_visible(vec3(lo.x - ring.z - g, plane_y - bound - g, lo.y - ring.z - g), vec3(hi.x + g, top + g, hi.y + g));
}

// Ring item ``i``: block i % block_max of level 1 + i / block_max (false past its variant's blocks).
bool item_visible(uint i, bool keep_all) {
    uint level = 1u + i / pc.block_max, b = i % pc.block_max;
    uint v = variant(level);
    return b < variant_count[v] && block_visible(blocks[variant_first[v] + b], level, keep_all);
}

// The rings' blocks, levels below ``split`` into the first ring region, the
// others into the second; a run of consecutive drawn blocks of one ring is one draw. Each
// invocation takes consecutive items, as cull_patches does.
void cull_rings(uint levels, uint split, bool keep_all) {
    uint t = gl_LocalInvocationIndex;
    uint items = levels > 1u ? (levels - 1u) * pc.block_max : 0u;
    uint per = (items + GROUP - 1u) / GROUP;
    uint i0 = min(t * per, items), i1 = min(i0 + per, items);
    bool before_first = i0 > 0u && i0 < items && i0 % pc.block_max != 0u && item_visible(i0 - 1u, keep_all);
    bool prev = before_first;
    uvec4 starts = uvec4(0u);
    for (uint i = i0; i < i1; ++i) {
        bool vis = item_visible(i, keep_all);
        bool start = vis && (i % pc.block_max == 0u || !prev);
        uint level = 1u + i / pc.block_max;
        starts += start ? (level < split ? uvec4(1u, 0u, 0u, 0u) : uvec4(0u, 1u, 0u, 0u)) : uvec4(0u);
        prev = vis;
    }
    uvec4 total;
    uvec4 before = exclusive_scan(starts, total);
    // the run an item belongs to: the last one started at or before it
    uint run_a = before.x + pc.near_max, run_b = before.y + pc.near_max + pc.ring_max;
    uint open_run = 0u, pending = 0u;
    prev = before_first;
    for (uint i = i0; i < i1; ++i) {
        bool vis = item_visible(i, keep_all);
        uint level = 1u + i / pc.block_max;
        if (vis) {
            bool start = i % pc.block_max == 0u || !prev;
            bool first_region = level < split;
            if (start) {
                if (first_region) run_a += 1u; else run_b += 1u;
            }
            uint run = first_region ? run_a : run_b;  // a command index: region start + run - 1 + 1
            Block blk = blocks[variant_first[variant(level)] + i % pc.block_max];
            if (run != open_run && pending > 0u) {
                atomicAdd(commands[open_run].index_count, pending);
                pending = 0u;
            }
            open_run = run;
            pending += blk.count;
            if (start) {  // the count is the run's blocks' sum (zeroed above, only ever added to)
                commands[run].instance_count = 1u;
                commands[run].first_index = blk.first;
                commands[run].first_instance = level;
            }
        }
        prev = vis;
    }
    if (pending > 0u) atomicAdd(commands[open_run].index_count, pending);
    if (t == 0u) {
        counts[2] = total.x;
        counts[3] = total.y;
    }
}

void main() {
    uint t = gl_LocalInvocationIndex;
    planes = frame.frustum;
    eye = frame.camera_pos;
    origin = frame.plane_origin;
    plane_y = frame.plane_height;
    bound = frame.displacement_bound;
    rise = bound - frame.fields.w;  // (the formations only sink)
    fade_end = frame.fade_end;
    focal_px = frame.focal_px;
    edge_px = frame.edge_px;
    max_level = frame.max_level;
    bool flat_plane = (pc.flags & FLAT) != 0u, keep_all = (pc.flags & KEEP_ALL) != 0u;
    // every slot zeroed first: a device without drawIndirectCount draws them all
    uint slots = pc.near_max + 1u + 2u * pc.ring_max;
    for (uint c = t; c < slots; c += GROUP) commands[c] = Command(0u, 0u, 0u, 0, 0u);
    memoryBarrierBuffer();
    barrier();
    cull_patches(flat_plane, keep_all);
    uint levels = flat_plane ? 1u : uint(frame.level_count);
    // every ring is lit alike now (per pixel, glsl/include/sea.glsl): all go to the first ring
    // region and the second stays empty
    uint split = max(levels, 1u);
    cull_rings(levels, split, keep_all);
}

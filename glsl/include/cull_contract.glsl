// Generated from vkclouds/scene/contracts.py by tools/compile_shaders.py: edit it there.
#ifndef VKCLOUDS_CULL_CONTRACT_GLSL
#define VKCLOUDS_CULL_CONTRACT_GLSL

// a patch of the 1 m level, nearest the level's centre first (vkclouds/scene/plane.py: patch_table)
struct Patch {
    vec2 lo;            // min corner, level-local metres
    uint id;            // its control point in the tessellated pipeline's vertex buffer
    uint pad;
    uvec4 corners;      // its corners in the far pipeline's lattice
};

// a block of a ring's cells, culled as one (vkclouds/scene/plane.py: block_table)
struct Block {
    vec4 box;           // min i, j and max i, j of its cells, in the ring's own cells
    uint first;         // its first index in the ring's index list
    uint count;         // its indices
    uint pad0;
    uint pad1;
};

// VkDrawIndexedIndirectCommand
struct Command {
    uint index_count;
    uint instance_count;
    uint first_index;
    int vertex_offset;
    uint first_instance;
};

// the culling pass's push constants
struct CullPush {
    uint patch_count;   // patches of the 1 m level
    uint flags;         // FLAT: every kept patch as triangles, no rings (the benchmark's baseline); KEEP_ALL: no culling
    uint near_max;      // tessellated draw slots
    uint ring_max;      // slots of each ring region
    uint budget;        // a tessellated draw ends once its vertex bound passes this
    uint block_max;     // blocks of the largest hole variant
};

const uint FLAT = 1u;  // CullPush.flags: the flat baseline

const uint KEEP_ALL = 2u;  // CullPush.flags: no frustum or fog culling

const float FAR_MARGIN = 0.9;  // a patch whose edges' largest tessellation level is below this is drawn as two triangles

const uint COUNTS = 4u;  // the Draws buffer's counts, before its commands

#define GROUP_ID 3  // the culling pass's workgroup size: 256 on a GPU, 32 on a CPU device

#define PATCHES_BINDING 2  // the 1 m level's patches (Patch)

#define BLOCKS_BINDING 3  // the rings' blocks (Block)

#define DRAWS_BINDING 4  // the counts and indirect commands the culling pass writes

#define INDICES_BINDING 5  // the culled index lists (and the pass's scratch)

#endif

// Generated from vkclouds/scene/contracts.py by tools/compile_shaders.py: edit it there.
#ifndef VKCLOUDS_NOISE_CONTRACT_GLSL
#define VKCLOUDS_NOISE_CONTRACT_GLSL

// the noise generator's push constants (vkclouds/worley/volume.py)
struct NoisePush {
    ivec4 origin;       // xyz: voxel offset of the generated domain (tiling tests); w: size N
    ivec4 cells;        // cell count (period) per channel
    uvec4 key[4];       // per-channel hash key (from the seed), xyz used
};

#define SUBSAMPLES_ID 3  // sub-samples per axis (ids 0..2: the workgroup size)

#define CHANNELS_ID 4  // 1..4

#define MAPPING_ID 5  // 0: cos(d), 1: 1 - d

#define INVERT_ID 6  // 1 - value

#define NOISE_OUT_BINDING 0  // the volume the generator writes (a storage image)

#endif

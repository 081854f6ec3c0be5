// Generated from vkclouds/scene/contracts.py by tools/compile_shaders.py: edit it there.
#ifndef VKCLOUDS_FMA_CONTRACT_GLSL
#define VKCLOUDS_FMA_CONTRACT_GLSL

// the FMA benchmark's push constants
struct FmaPush {
    float a;            // x <- fma(x, a, b)
    float b;
};

#define SINK_BINDING 0  // where the FMA chains' sums go (so none is dead code)

#endif

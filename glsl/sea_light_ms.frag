#version 450
// The deferred path's light pass over a multisampled surface buffer (glsl/include/sea_light.glsl).
#extension GL_GOOGLE_include_directive : require
#define TAPS_MAY_SKIP  // a fragment stage: the aperiodic lookup taps only the hexagons it needs (glsl/include/tiles.glsl)
#define SURFACE_MS
#include "frame.glsl"
#include "sea_light.glsl"

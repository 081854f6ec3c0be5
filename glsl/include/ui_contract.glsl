// Generated from vkclouds/scene/contracts.py by tools/compile_shaders.py: edit it there.
#ifndef VKCLOUDS_UI_CONTRACT_GLSL
#define VKCLOUDS_UI_CONTRACT_GLSL

#define SRGB_TARGET_ID 0  // the panel draws into an sRGB image: ImGui's colours are decoded first (glsl/ui.frag)

// the panel's push constants (vkclouds/renderer/ui.py)
struct UiPush {
    vec2 scale;         // ImGui's pixels to clip space: 2 / the display size
    vec2 offset;        // then this (-1, -1)
};

#define SOURCE_BINDING 0  // the picture a screen pass reads: the panel's atlas, the scene's linear frame, an AOV's values

#define LUT_BINDING 1  // the display pass's 3D LUT (an OpenColorIO view, baked)

#endif

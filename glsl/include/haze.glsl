// The haze between the camera and a point: the fog's density thins with height above the cloud
// plane. Shared by the fog (fog.glsl) and the culling pass (glsl/cull.comp); needs frame.glsl.
#ifndef VKCLOUDS_HAZE_GLSL
#define VKCLOUDS_HAZE_GLSL

// Mean haze density between the camera and ``p``, relative to the plane height's: the density is
// exp(-(y - plane_height) / falloff), integrated along the segment in closed form.
float haze(vec3 p) {
    // no early return and no branch: glslang makes an early return a one-trip loop, and llvmpipe
    // (Mesa 22.3) leaks native memory on every draw of a vertex-stage shader with control flow it
    // does not flatten (tests/test_memory.py)
    float falloff = max(frame.fog_falloff, 1e-6);
    float y0 = clamp((frame.camera_pos.y - frame.plane_height) / falloff, -20.0, 80.0);
    float y1 = clamp((p.y - frame.plane_height) / falloff, -20.0, 80.0);
    float dy = y1 - y0;
    float e0 = exp(-y0);
    float flat_ray = float(abs(dy) < 1e-3);
    float mean = mix((e0 - exp(-y1)) / mix(dy, 1.0, flat_ray), e0 * (1.0 - 0.5 * dy), flat_ray);
    return mix(1.0, mean, float(frame.fog_falloff > 0.0));
}

#endif

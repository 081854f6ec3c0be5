// Render passes for compositors (AOVs: vkclouds/renderer/clouds.py, vkclouds/renderer/scene.py): the same
// pipelines, specialised to write one quantity instead of the beauty, into a float target.
// AOV 1: linear depth in metres along the camera's axis (+inf where nothing is); 2: the
// geometric world normal, the triangle's own side (not turned towards the camera for a back
// face); 3: the mask, sea in r, background clouds in g, objects in b (the sky is what is left).
#ifndef VKCLOUDS_AOV_GLSL
#define VKCLOUDS_AOV_GLSL

layout(constant_id = AOV_ID) const int AOV = 0;  // (its values AOV_DEPTH, AOV_NORMAL, AOV_MASK: glsl/include/cloud_contract.glsl)

vec3 camera_forward() {
    vec4 a = frame.inv_view_proj * vec4(0.0, 0.0, 0.0, 1.0);
    vec4 b = frame.inv_view_proj * vec4(0.0, 0.0, 1.0, 1.0);
    return normalize(b.xyz / b.w - a.xyz / a.w);
}

// The triangle's normal at the drawn point ``p`` turned towards the camera (screen-space
// derivatives: the face, not the interpolated shading normal).
vec3 facing_normal(vec3 p) {
    vec3 n = normalize(cross(dFdx(p), dFdy(p)));
    return dot(n, frame.camera_pos - p) < 0.0 ? -n : n;
}

// What an AOV pass writes for a surface at ``p`` with geometric normal ``n`` and mask ``mask``.
vec4 aov_value(vec3 p, vec3 n, vec4 mask) {
    if (AOV == AOV_DEPTH) return vec4(dot(p - frame.camera_pos, camera_forward()), 0.0, 0.0, 1.0);
    if (AOV == AOV_NORMAL) return vec4(n, 1.0);
    return mask;
}

// ... for the sky: no surface
vec4 aov_nothing() {
    return AOV == AOV_DEPTH ? vec4(uintBitsToFloat(0x7f800000u), 0.0, 0.0, 1.0) : vec4(0.0);
}

#endif

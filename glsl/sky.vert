#version 450
// Full-screen triangle at the far plane (depth 1): drawn after the world, where nothing is.
// The view ray is interpolated from the corners: inv_view_proj * (ndc, 1, 1) minus the camera
// times its w is linear in ndc, so the fragment shader only normalises it (on llvmpipe the
// per-pixel matrix product and division cost as much as the rest of the sky).
#extension GL_GOOGLE_include_directive : require
#include "frame.glsl"

layout(location = 0) out vec3 ray;

void main() {
    vec2 p = vec2(float((gl_VertexIndex << 1) & 2), float(gl_VertexIndex & 2)) * 2.0 - 1.0;
    vec4 far_point = frame.inv_view_proj * vec4(p, 1.0, 1.0);
    ray = far_point.xyz - frame.camera_pos * far_point.w;
    gl_Position = vec4(p, 1.0, 1.0);
}
